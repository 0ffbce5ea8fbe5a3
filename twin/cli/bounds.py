"""``twin bounds``: the closed-form bounds of the thesis (``twin.bounds``) as a table / JSON.

    twin bounds beta-cautious [--beta 0.1 --gamma 0.1 --sigma-deg 15 --sigma0-m 100
                               --r0-m 220 --t-m-s 120 --speed-mps 1 --json FILE]
    twin bounds local-search  [--r-m 100 --speed-mps 2 --eps-s 0 --json FILE]

Defaults are Table 5.1 / section 5.5 (beta-cautious) and section 8.2.3 (local search).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from .. import bounds as B


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bounds",
        help="closed-form bounds of the thesis (beta-cautious, local search)",
        description="Closed-form bounds of the thesis: chapter 5 (beta-cautious) and section 8.2 (local search).",
    )
    sub = p.add_subparsers(dest="bounds_command", metavar="KIND")
    p.set_defaults(func=run, bounds_command=None)

    t = B.TABLE_5_1
    bc = sub.add_parser(
        "beta-cautious",
        help="Lemma 5.3, Theorems 5.1/5.2/5.4, constants N, C_dist, C3 and ratios (Eq 5.15/5.19)",
        description="Bounds of chapter 5; defaults are Table 5.1 (section 5.5).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    bc.add_argument("--beta", type=float, default=t["beta"], help="risk parameter beta (Lemma 5.1)")
    bc.add_argument("--gamma", type=float, default=t["gamma"], help="requested std reduction gamma (Lemma 5.3)")
    g = bc.add_mutually_exclusive_group()
    g.add_argument("--sigma-deg", type=float, default=math.degrees(t["sigma_rad"]), help="bearing noise sigma_s (deg)")
    g.add_argument("--sigma-rad", type=float, default=None, help="bearing noise sigma_s (rad; overrides --sigma-deg)")
    bc.add_argument("--sigma0-m", type=float, default=t["sigma0_m"], help="prior std sigma_0, larger axis (m)")
    bc.add_argument("--r0-m", type=float, default=t["r0_m"], help="range start -> prior mean, hat r_0 (m)")
    bc.add_argument("--r-star-m", type=float, default=None, help="range start -> true target r* (m; default hat r_0)")
    bc.add_argument("--d01-m", type=float, default=None, help="distance start -> first measurement D(s0,s1) (m; default hat r_0)")
    bc.add_argument("--t-m-s", type=float, default=t["t_m_s"], help="time per measurement t_m (s)")
    bc.add_argument("--speed-mps", type=float, default=t["speed_mps"], help="robot speed (m/s)")
    bc.add_argument("--json", metavar="FILE", default=None, help="write every constant and bound to FILE")
    bc.set_defaults(func=run)

    d = B.LOCAL_SEARCH_DEFAULTS
    ls = sub.add_parser(
        "local-search",
        help="worst and expected local-search costs (Eq 8.1-8.3)",
        description="Local-search costs of section 8.2; defaults are the section 8.2.3 example.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ls.add_argument("--r-m", type=float, default=d["r_m"], help="sensing radius r (m)")
    ls.add_argument("--speed-mps", type=float, default=d["speed_mps"], help="robot speed v (m/s)")
    ls.add_argument("--eps-s", type=float, default=d["eps_s"], help="turn-around time epsilon per path (s)")
    ls.add_argument("--json", metavar="FILE", default=None, help="write the costs to FILE")
    ls.set_defaults(func=run)


def _write_json(path: str | None, data: dict) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(data, indent=2) + "\n")
        print(f"wrote {path}")


def _beta_cautious(args) -> int:
    sigma = args.sigma_rad if args.sigma_rad is not None else math.radians(args.sigma_deg)
    b = B.beta_cautious_bounds(
        beta=args.beta,
        gamma=args.gamma,
        sigma_rad=sigma,
        sigma0_m=args.sigma0_m,
        r0_m=args.r0_m,
        t_m_s=args.t_m_s,
        speed_mps=args.speed_mps,
        r_star_m=args.r_star_m,
        d_s0_s1_m=args.d01_m,
    )
    rows = [
        ("inputs", None, None),
        ("beta", f"{b.beta:g}", "risk (Lemma 5.1)"),
        ("gamma", f"{b.gamma:g}", "std reduction (Lemma 5.3)"),
        ("sigma_s", f"{b.sigma_rad:.6g} rad ({math.degrees(b.sigma_rad):.4g} deg)", "bearing noise"),
        ("sigma_0", f"{b.sigma0_m:g} m", "prior std (larger axis)"),
        ("hat r_0", f"{b.r0_m:g} m", "start -> prior mean"),
        ("r*", f"{b.r_star_m:g} m", "start -> true target (Thm 5.2)"),
        ("D(s0,s1)", f"{b.d_s0_s1_m:g} m", "start -> first measurement (Thm 5.1)"),
        ("t_m", f"{b.t_m_s:g} s", "time per measurement"),
        ("v", f"{b.speed_mps:g} m/s", "speed"),
        ("constants", None, None),
        ("sigma_beta", f"{b.sigma_beta_rad:.6g} rad", "Eq 5.2"),
        ("N", f"{b.N}", f"measurements, Lemma 5.3 (real value {b.N_continuous:.4f})"),
        ("r_1", f"{b.r1_m:.2f} m", "first measurement range, Eq 5.7"),
        ("C_dist", f"{b.C_dist:.6g}", f"Thm 5.1 (printed Eq 5.9 form: {b.C_dist_eq5_9_printed:.6g})"),
        ("C3", f"{b.C3:.6g} 1/m", "Thm 5.2"),
        ("k_opt", f"{b.k_opt:.4g}", "Eq 5.14"),
        ("bounds", None, None),
        ("T_upper", f"{b.T_upper_s:.1f} s", f"Thm 5.1: {b.T_measure_s:.0f} s measuring + {b.D_upper_m:.1f} m / v"),
        ("T_lower_offline", f"{b.T_lower_offline_s:.1f} s", "Thm 5.2"),
        ("T_lower_online", f"{b.T_lower_online_s:.1f} s", "Thm 5.4 (Eq 5.17)"),
        ("C (Eq 5.15)", f"{b.C_eq5_15:.4f}", "expected vs offline optimum (Thm 5.3)"),
        ("C (Eq 5.19)", f"{b.C_eq5_19:.4f}", "worst case vs online optimum (Thm 5.5)"),
    ]
    _print_rows("beta-cautious bounds (thesis chapter 5)", rows)
    if not b.assumptions_hold:
        print("note: hat r_0 <= C3 sigma_0^2, outside the assumptions of Theorems 5.3 and 5.5")
    _write_json(args.json, b.to_json_dict())
    return 0


def _local_search(args) -> int:
    tab = B.local_search_table(args.r_m, args.speed_mps, args.eps_s)
    rows = [
        ("inputs", None, None),
        ("r", f"{args.r_m:g} m", "sensing radius"),
        ("v", f"{args.speed_mps:g} m/s", "speed"),
        ("epsilon", f"{args.eps_s:g} s", "turn-around per path"),
        ("costs (worst / expected)", None, None),
    ]
    notes = {
        "single": "Eq 8.2 / mean of Eq 8.1",
        "four-path": "Eq 8.3 (aggregation) / one target",
        "twelve-path": "derived (aggregation) / one target",
    }
    for s in B.LOCAL_SEARCH_STRATEGIES:
        k = s.replace("-", "_")
        w, e = tab[f"T_{k}_worst_s"], tab[f"T_{k}_expected_s"]
        rows.append((s, f"{w:.1f} s ({w / 60:.1f} min) / {e:.1f} s", notes[s]))
    _print_rows("local-search costs (thesis section 8.2)", rows)
    _write_json(args.json, tab)
    return 0


def _print_rows(title: str, rows) -> None:
    w0 = max(len(r[0]) for r in rows if r[1] is not None)
    w1 = max(len(r[1]) for r in rows if r[1] is not None)
    print(title)
    for name, val, note in rows:
        if val is None:
            print(f"-- {name}")
        else:
            print(f"  {name:<{w0}}  {val:<{w1}}  {note}")


def run(args) -> int:
    try:
        if args.bounds_command == "beta-cautious":
            return _beta_cautious(args)
        if args.bounds_command == "local-search":
            return _local_search(args)
    except ValueError as exc:
        print(f"twin bounds: error: {exc}", file=sys.stderr)
        return 2
    print("twin bounds: choose beta-cautious or local-search", file=sys.stderr)
    return 2

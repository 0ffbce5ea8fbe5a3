"""Are localized fixes consistent with their covariance, and do the Theorem 5.1 labels hold?

Runs scenarios over seeds (in-process, a process pool) and prints, per scenario:

* tags localized (mean per run and share of all tags), median and 90th-percentile error;
* NEES = e' P^-1 e of every localized fix against chi-square(2): share above 5.99
  (5 % expected) and 13.8 (0.1 % expected), mean (2 expected);
* wrong-half bearings: share of accepted localization bearings whose used half points
  more than 90 deg away from the true tag (from the true sensor position), and share of
  localized tags with at least one;
* beta-cautious runs within their Theorem 5.1 bound, and how many runs over it give no
  ``why_over``.

A figure, not a pass/fail test (the acceptance targets are in issue 12)::

    nice python benchmarks/bench_consistency.py [--seeds 20] [--first 1] [--workers 2]
        [--json OUT.json] [SCENARIO ...]        (default: scenarios/default.yaml winter.yaml)

The truth comes from the summary (``true_xy_at_estimate_m``, falling back to
``true_xy_m``); NEES is recomputed from the summary's estimate and covariance, so the
script also measures code without the ``nees`` field.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHI2_2_95 = 5.991464547107979
CHI2_2_999 = 13.815510557964274


class _Bearings:
    """Telemetry sink keeping only the localization bearings (for the wrong-half rate)."""

    def __init__(self) -> None:
        self.rows: list[dict] = []
        self.true_xy: dict[str, list] = {}  # robot -> its latest true position (pose records)

    def write(self, rec: dict) -> None:
        kind = rec.get("kind")
        if kind == "pose" and rec.get("true_xy_m") is not None:
            self.true_xy[rec["robot"]] = rec["true_xy_m"]
        elif kind == "bearing" and rec.get("ok") and rec.get("used_rad") is not None:
            # the robot holds still while it takes a bearing: its last true pose is where it was
            true = rec.get("true_sensor_xy_m") or self.true_xy.get(rec["robot"])
            self.rows.append({"tag": rec["tag"], "used_rad": rec["used_rad"], "true_sensor_xy_m": true,
                              "t_s": rec["t_s"]})

    def close(self) -> None:
        pass


def one_run(job: tuple[str, int]) -> dict:
    from twin import world
    from twin.record.telemetry import Telemetry
    from twin.scenario import load_scenario

    path, seed = job
    sc = load_scenario(path, seed=seed)
    sink = _Bearings()
    s = world.run(sc, telemetry=Telemetry([sink]))
    wrong: dict[str, int] = {}
    n_used = n_wrong = 0
    fish = {name: t for name, t in s["tags"].items()}
    for b in sink.rows:
        t = fish.get(b["tag"])
        if t is None or b["true_sensor_xy_m"] is None:
            continue
        txy = t.get("true_xy_at_estimate_m") or t["true_xy_m"]
        sx, sy = b["true_sensor_xy_m"]
        truth = math.atan2(txy[1] - sy, txy[0] - sx)
        d = (b["used_rad"] - truth + math.pi) % (2 * math.pi) - math.pi
        n_used += 1
        if abs(d) > 0.5 * math.pi:
            n_wrong += 1
            wrong[b["tag"]] = wrong.get(b["tag"], 0) + 1
    fixes = []
    for name, t in s["tags"].items():
        if not t["localized"] or t["estimate_xy_m"] is None:
            continue
        txy = np.asarray(t.get("true_xy_at_estimate_m") or t["true_xy_m"], dtype=float)
        e = np.asarray(t["estimate_xy_m"], dtype=float) - txy
        P = np.asarray(t["cov_m2"], dtype=float)
        nees = float(e @ np.linalg.solve(P, e))
        fixes.append({"tag": name, "nees": nees, "error_m": float(np.hypot(*e)),
                      "sigma_major_m": float(math.sqrt(max(np.linalg.eigvalsh(P)[-1], 0.0))),
                      "wrong_half": wrong.get(name, 0)})
    runs = []
    for rec in s.get("localization", []) or []:
        runs.append({"within": rec.get("within_bound"), "why_over": rec.get("why_over"), "record": rec})
    if not runs:  # code before the ``localization`` record: parse the tag reasons
        for t in s["tags"].values():
            r = t["reason"] or ""
            if "Theorem 5.1 bound" in r:
                runs.append({"within": "(within)" in r, "why_over": None})
    return {"scenario": path, "seed": seed, "n_tags": len(s["tags"]), "localized": s["tags_localized"],
            "fixes": fixes, "bearings_used": n_used, "bearings_wrong_half": n_wrong, "runs": runs}


def report(name: str, rows: list[dict]) -> dict:
    fixes = [f for r in rows for f in r["fixes"]]
    nees = np.array([f["nees"] for f in fixes]) if fixes else np.zeros(0)
    err = np.array([f["error_m"] for f in fixes]) if fixes else np.zeros(0)
    runs = [b for r in rows for b in r["runs"]]
    n_tags = sum(r["n_tags"] for r in rows)
    n_loc = sum(r["localized"] for r in rows)
    used = sum(r["bearings_used"] for r in rows)
    wrong = sum(r["bearings_wrong_half"] for r in rows)
    over = [b for b in runs if b["within"] is False]
    out = {
        "scenario": name, "runs": len(rows), "tags_localized_per_run": n_loc / max(len(rows), 1),
        "localized_share": n_loc / max(n_tags, 1), "fixes": len(fixes),
        "error_median_m": float(np.median(err)) if err.size else None,
        "error_p90_m": float(np.percentile(err, 90)) if err.size else None,
        "error_max_m": float(err.max()) if err.size else None,
        "nees_mean": float(nees.mean()) if nees.size else None,
        "nees_median": float(np.median(nees)) if nees.size else None,
        "nees_above_5_99": float(np.mean(nees > CHI2_2_95)) if nees.size else None,
        "nees_above_13_8": float(np.mean(nees > CHI2_2_999)) if nees.size else None,
        "wrong_half_bearing_share": wrong / used if used else None,
        "tags_with_wrong_half_share": float(np.mean([f["wrong_half"] > 0 for f in fixes])) if fixes else None,
        "beta_cautious_runs": len(runs),
        "within_bound_share": float(np.mean([b["within"] is True for b in runs])) if runs else None,
        "over_without_why": sum(1 for b in over if not b["why_over"]),
    }
    print(f"== {name}: {out['runs']} seeds")
    print(f"  localized        {n_loc}/{n_tags} tags ({100 * out['localized_share']:.1f} %), "
          f"{out['tags_localized_per_run']:.2f} per run")
    if err.size:
        print(f"  error            median {out['error_median_m']:.2f} m, p90 {out['error_p90_m']:.2f} m, "
              f"max {out['error_max_m']:.1f} m")
        print(f"  NEES             mean {out['nees_mean']:.2f}, median {out['nees_median']:.2f}; "
              f"{100 * out['nees_above_5_99']:.1f} % > 5.99 (5 % expected), "
              f"{100 * out['nees_above_13_8']:.1f} % > 13.8 (0.1 % expected)")
    if used:
        print(f"  wrong half       {100 * wrong / used:.1f} % of {used} used bearings; "
              f"{100 * (out['tags_with_wrong_half_share'] or 0):.1f} % of localized tags had one")
    if runs:
        print(f"  Theorem 5.1      {100 * out['within_bound_share']:.1f} % of {len(runs)} runs within; "
              f"{len(over)} over, {out['over_without_why']} of them without a why_over")
    worst = sorted(((f["nees"], r["seed"], f) for r in rows for f in r["fixes"]), key=lambda v: -v[0])[:5]
    for v, seed, f in worst:
        print(f"    worst: seed {seed} {f['tag']}: NEES {v:.1f}, error {f['error_m']:.1f} m, "
              f"1-sigma {f['sigma_major_m']:.2f} m, wrong halves {f['wrong_half']}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=[str(ROOT / "scenarios" / "default.yaml"),
                                                     str(ROOT / "scenarios" / "winter.yaml")])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None, help="write the figures (and every fix) to this file")
    args = ap.parse_args(argv)
    jobs = [(p, s) for p in args.scenarios for s in range(args.first, args.first + args.seeds)]
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_run, jobs))
    figures = [report(Path(p).name, [r for r in rows if r["scenario"] == p]) for p in args.scenarios]
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": figures, "runs": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

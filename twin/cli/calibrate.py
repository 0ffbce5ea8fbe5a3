"""``twin calibrate SCENARIO``: repeat bearings on tags at known positions and report the
bearing error and duration distribution (thesis ch 2, Fig 3.3: zero-mean, roughly
Gaussian, sigma ~ 15 deg; a bearing takes 1-2 min).

Bearings run the real procedure (``twin.bearing.measure_bearing``) against the physics-only
harness of ``twin.calibration``, with the scenario's lake, tags and robot radio chain.
"""

from __future__ import annotations

import sys

from .common import CliError, add_scenario_args, guarded, load_from_args, write_json_atomic


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="bearing error and duration at known tag positions (Fig 3.3)")
    add_scenario_args(p, optional=False)
    p.add_argument("--trials", type=int, default=200, metavar="N", help="bearings to take (default 200)")
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    p.add_argument("--robot", metavar="NAME", help="whose radio chain (default: the first robot)")
    p.add_argument("--min-range", type=float, default=10.0, metavar="M", help="nearest station, m (default 10)")
    p.add_argument("--max-range", type=float, default=60.0, metavar="M", help="farthest station, m (default 60)")
    p.add_argument("--repeats", type=int, default=1, metavar="K", help="bearings per station (default 1)")
    p.set_defaults(func=run)


def format_report(summary: dict, label: str) -> str:
    s = summary
    lines = [f"calibration: {label}: {s['trials']} bearings, {s['setup_tags']} tag(s), "
             f"stations {s['setup']['min_range_m']:g}-{s['setup']['max_range_m']:g} m"]
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(s["failure_reasons"].items(), key=lambda kv: -kv[1]))
    lines.append(f"bearings: {s['ok']} ok, {s['failed']} failed" + (f" ({reasons})" if reasons else ""))
    if s["bearing_error_sigma_deg"] is not None:
        lines.append(f"error: mean {s['bearing_error_mean_deg']:+.1f} deg, sigma {s['bearing_error_sigma_deg']:.1f} deg, "
                     f"|error| 95% {s['bearing_error_abs_p95_deg']:.0f} deg (thesis: zero mean, sigma ~15 deg)")
    n = s["normality"]
    if n is not None:
        verdict = "consistent with a Gaussian" if min(n["dagostino_p"], n["shapiro_p"]) >= 0.01 else "not Gaussian"
        lines.append(f"normality: D'Agostino-Pearson p = {n['dagostino_p']:.2g}, Shapiro-Wilk p = {n['shapiro_p']:.2g}, "
                     f"skew {n['skew']:+.2f}, excess kurtosis {n['excess_kurtosis']:+.2f}: {verdict}")
    else:
        lines.append("normality: too few bearings to test (need 20)")
    d = s["duration_s"]
    if d is not None:
        lines.append(f"duration: min {d['min']:.1f} s, median {d['median']:.1f} s, max {d['max']:.1f} s "
                     f"(thesis: 1-2 min)")
    return "\n".join(lines)


@guarded
def run(args) -> int:
    from twin.calibration import run_calibration, setup_from_scenario

    if args.trials < 1:
        raise CliError("--trials must be at least 1")
    if not 0 < args.min_range <= args.max_range:
        raise CliError("need 0 < --min-range <= --max-range")
    if args.repeats < 1:
        raise CliError("--repeats must be at least 1")
    scenario = load_from_args(args)
    if not scenario.tags:
        raise CliError(f"{args.scenario}: no tags to calibrate on")
    try:
        setup = setup_from_scenario(scenario, args.robot, min_range_m=args.min_range, max_range_m=args.max_range,
                                    repeats=args.repeats)
    except KeyError:
        raise CliError(f"{args.scenario}: no robot named {args.robot!r}") from None
    summary = run_calibration(setup, args.trials).summary()
    summary["scenario"] = str(args.scenario)
    summary["setup_tags"] = len(setup.tags)
    print(format_report(summary, f"{args.scenario} robot {args.robot or scenario.robots[0].name}"))
    if args.json:
        try:
            write_json_atomic(args.json, summary)
        except OSError as exc:
            raise CliError(f"cannot write {args.json}: {exc}") from None
    if summary["ok"] == 0:
        print("calibration: no bearing succeeded", file=sys.stderr)
        return 1
    return 0

"""``twin calibrate SCENARIO``: repeat bearings on tags at known positions and report the
bearing error and duration distribution (thesis ch 2, Fig 3.3: zero-mean, roughly
Gaussian, sigma ~ 15 deg; a bearing takes 1-2 min).

Bearings run the real procedure (``twin.bearing.measure_bearing``) against the physics-only
harness of ``twin.calibration``, with the scenario's lake, tags and robot radio chain, in
two settings: from known (true) positions at stations ``--min-range``..``--max-range``
around the tags (the thesis' calibration), and as the estimator sees it: the scenario's
mission run ``--mission-runs`` times gives the (tag, range) of every bearing it took, and
the harness measures from those, with the pose reported through the robot's GPS and
compass, its error taken against the direction from that pose. The mission's own bearings
are reported beside them.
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
    p.add_argument("--steps", metavar="DEG,...", help="with --dwells: a table of servo step x dwell (known positions)")
    p.add_argument("--dwells", metavar="S,...", help="dwell per angle, s, for the --steps table")
    p.add_argument("--mission-runs", type=int, default=1, metavar="K",
                   help="runs of the scenario's mission whose bearing ranges the estimator view uses "
                        "(default 1; 0: known positions only)")
    p.set_defaults(func=run)


def _ranges(s: dict) -> str:
    r = s["range_m"]
    return f"ranges {r['min']:.0f}-{r['max']:.0f} m (median {r['median']:.0f} m)" if r else ""


def _by_range(s: dict) -> str:
    parts = []
    for b in s["by_range"]:
        hi = "" if b["max_m"] is None else f"{b['max_m']:g}"
        sig = "-" if b["error_sigma_deg"] is None else f"{b['error_sigma_deg']:.0f} deg"
        parts.append(f"{b['min_m']:g}-{hi} m: {b['trials']}, {100 * b['failure_rate']:.0f} % failed, sigma {sig}")
    return "by range: " + "; ".join(parts)


def format_report(summary: dict, label: str) -> str:
    s = summary
    lines = [f"calibration: {label}: {s['trials']} bearings, {s['setup_tags']} tag(s), "
             f"stations {s['setup']['min_range_m']:g}-{s['setup']['max_range_m']:g} m, from known positions"]
    lines += _figures(s)
    v = s.get("estimator_view")
    if v is not None and not v["trials"]:
        lines.append(f"as the estimator sees it: the mission took no bearing in {v['mission_runs']} run(s)")
    elif v is not None:
        m = v["mission"]
        lines.append(f"as the estimator sees it: {v['trials']} bearings at the mission's (tag, range) pairs, "
                     f"{_ranges(v)}, pose from GPS ({v['setup']['gps_sigma_m']:g} m per axis) and compass, "
                     "error against the direction from that pose")
        lines += _figures(v)
        sig = lambda x: "-" if x is None else f"{x:.1f} deg"  # noqa: E731
        lines.append(f"the mission itself ({v['mission_runs']} run(s)): {m['bearings']} bearings, "
                     f"{m['failed']} failed ({100 * (m['failure_rate'] or 0):.0f} %), {_ranges(m)}, "
                     f"{100 * (m['under_10_m'] or 0):.0f} % under 10 m; sigma {sig(m['error_sigma_seen_deg'])} "
                     f"from the reported pose, {sig(m['error_sigma_true_deg'])} from the true position")
    t = s.get("procedure_table")
    if t:
        lines.append("servo step x dwell, same stations (known positions):")
        lines.append(f"  {'step':>6} {'dwell':>6} {'pulses':>6} {'bearing':>8} {'failed':>7} {'sigma':>6} {'|e| 95%':>8}")
        for r in t:
            sig = "-" if r["error_sigma_deg"] is None else f"{r['error_sigma_deg']:.1f}"
            p95 = "-" if r["error_abs_p95_deg"] is None else f"{r['error_abs_p95_deg']:.0f}"
            lines.append(f"  {r['step_deg']:5g}° {r['dwell_s']:5g}s {r['pulses_per_angle']:6.1f} "
                         f"{r['duration_s']:7.0f}s {100 * r['failure_rate']:6.0f}% {sig:>6} {p95:>8}")
    return "\n".join(lines)


def _list(text: str | None, flag: str) -> list[float]:
    try:
        out = [float(x) for x in (text or "").split(",") if x.strip()]
    except ValueError:
        raise CliError(f"{flag}: not a comma-separated list of numbers: {text!r}") from None
    if not out or min(out) <= 0:
        raise CliError(f"{flag}: need positive numbers, got {text!r}")
    return out


def _figures(s: dict) -> list[str]:
    lines = []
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
    lines.append(_by_range(s))
    return ["  " + x for x in lines]


@guarded
def run(args) -> int:
    from twin.calibration import run_calibration, setup_from_scenario

    if args.trials < 1:
        raise CliError("--trials must be at least 1")
    if not 0 < args.min_range <= args.max_range:
        raise CliError("need 0 < --min-range <= --max-range")
    if args.repeats < 1:
        raise CliError("--repeats must be at least 1")
    if args.mission_runs < 0:
        raise CliError("--mission-runs must be at least 0")
    if (args.steps is None) != (args.dwells is None):
        raise CliError("--steps and --dwells go together")
    table = None if args.steps is None else (_list(args.steps, "--steps"), _list(args.dwells, "--dwells"))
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
    if args.mission_runs:
        from dataclasses import replace

        from twin.calibration import mission_figures, mission_stations

        stations, bearings = mission_stations(scenario, args.mission_runs)
        if stations:
            seen = replace(setup_from_scenario(scenario, args.robot, as_seen=True, repeats=args.repeats),
                           stations=stations)
            view = run_calibration(seen, args.trials).summary(seen=True)
            view["setup"].pop("stations")  # the pairs are summarized by range_m and by_range
        else:
            view = {"trials": 0}
        view["mission_runs"] = args.mission_runs
        view["mission"] = mission_figures(bearings)
        summary["estimator_view"] = view
    if table is not None:
        from twin.calibration import procedure_table

        summary["procedure_table"] = procedure_table(setup, *table, trials=args.trials)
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

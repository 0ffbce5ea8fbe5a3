"""The tracker against beta-cautious on the same swimming tags, over seeds.

Runs a tracking scenario (default ``scenarios/whatif/swimming_carp.yaml``: a carp swims
500 m to an aggregation site at 0.12 m/s and stops) once per seed with
``mission.params.mode`` ``track`` (follow it, hand over to beta-cautious when it stops)
and ``beta-cautious`` (beta-cautious from the same prior, as for a still tag), and prints
per mode:

* the final fix (the summary's tag estimate, judged where the tag was when it was made):
  median and 90th-percentile error, NEES against chi-square(2) (mean, 2 expected; share
  above 5.99, 5 % expected), localized share (1-sigma within ``precision_m`` and trusted)
  and the share of those localized fixes more than 3 x ``precision_m`` off;
* every estimate on the way (the summary's ``tracking.estimates``, against the truth at
  its time): median error, mean NEES, share above 5.99, and for the tracker the
  estimate's median age and the share of runs that lost the tag.

A figure, not a pass/fail test::

    nice python benchmarks/bench_tracking.py [--seeds 10] [--first 1] [--workers 2] [--json OUT] [SCENARIO]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CHI2_2_95 = 5.991464547107979
MODES = ("track", "beta-cautious")


def run_one(job):
    from twin import world
    from twin.scenario import load_scenario

    path, seed, mode = job
    s = world.run(load_scenario(path, overrides=[("mission.params.mode", mode)], seed=seed))
    tag = s["tracking"]["tag"]
    t = s["tags"][tag]
    return {"seed": seed, "mode": mode, "error_m": t["error_m"], "nees": t["nees"], "localized": t["localized"],
            "status": s["tracking"]["status"], "estimates": s["tracking"]["estimates"],
            "wall_s": s["wall_time_s"]}


def _row(runs, precision_m):
    err = np.array([r["error_m"] for r in runs if r["error_m"] is not None])
    nees = np.array([r["nees"] for r in runs if r["nees"] is not None])
    loc = [r for r in runs if r["localized"]]
    way = [e for r in runs for e in r["estimates"]]
    wn = np.array([e["nees"] for e in way if e.get("nees") is not None])
    we = np.array([e["error_m"] for e in way])
    age = [e["age_s"] for e in way if e.get("age_s") is not None]
    return {"runs": len(runs), "median_error_m": float(np.median(err)) if err.size else None,
            "p90_error_m": float(np.percentile(err, 90)) if err.size else None,
            "mean_nees": float(nees.mean()) if nees.size else None,
            "share_nees_above_5_99": float(np.mean(nees > CHI2_2_95)) if nees.size else None,
            "localized_share": len(loc) / len(runs),
            "localized_off_by_3x_precision": (sum(r["error_m"] > 3 * precision_m for r in loc) / len(loc)) if loc else None,
            "lost_share": float(np.mean([r["status"].startswith("lost") for r in runs])),
            "estimates": len(way), "way_median_error_m": float(np.median(we)) if we.size else None,
            "way_mean_nees": float(wn.mean()) if wn.size else None,
            "way_share_nees_above_5_99": float(np.mean(wn > CHI2_2_95)) if wn.size else None,
            "way_median_age_s": float(np.median(age)) if age else None}


def main(argv=None) -> int:
    from twin.scenario import load_scenario
    from twin.studies.pool import map_jobs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "whatif" / "swimming_carp.yaml"))
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    precision = load_scenario(a.scenario).mission.precision_m
    jobs = [(a.scenario, seed, mode) for seed in range(a.first, a.first + a.seeds) for mode in MODES]
    runs = map_jobs(run_one, jobs, a.workers)
    table = {mode: _row([r for r in runs if r["mode"] == mode], precision) for mode in MODES}
    print(f"{a.scenario}: seeds {a.first}-{a.first + a.seeds - 1}, precision {precision:g} m")
    fmt = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
    print(f"{'mode':14} {'final err':>9} {'p90':>6} {'NEES':>6} {'>5.99':>6} {'localized':>9} {'loc >3x':>7} "
          f"{'lost':>5} | {'way err':>7} {'NEES':>6} {'>5.99':>6} {'age':>5} {'n':>5}")
    for mode, r in table.items():
        print(f"{mode:14} {fmt(r['median_error_m'], '8.1f')}m {fmt(r['p90_error_m'], '5.1f')}m "
              f"{fmt(r['mean_nees'], '6.2f')} {fmt(r['share_nees_above_5_99'], '6.0%')} "
              f"{r['localized_share']:9.0%} {fmt(r['localized_off_by_3x_precision'], '7.0%')} {r['lost_share']:5.0%} | "
              f"{fmt(r['way_median_error_m'], '6.1f')}m {fmt(r['way_mean_nees'], '6.2f')} "
              f"{fmt(r['way_share_nees_above_5_99'], '6.0%')} {fmt(r['way_median_age_s'], '4.0f')}s {r['estimates']:5d}")
    for r in runs:
        if r["mode"] == "track" and not r["status"].startswith("handed over"):
            print(f"  track seed {r['seed']}: {r['status']}")
    if a.json:
        Path(a.json).write_text(json.dumps({"table": table, "runs": [{k: v for k, v in r.items() if k != "estimates"}
                                                                     for r in runs]}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

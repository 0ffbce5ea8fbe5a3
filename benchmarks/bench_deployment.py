"""A full six-hour deployment of the executive with 20 tags: wall time and simulated-to-wall ratio.

The default lake and its 15 tags plus 5 more lone tags, one boat with a battery large
enough (900 Wh) that the 6-hour duration limit, not the battery, ends the mission:
search lanes, local searches, beta-cautious bearings and the trip home, all through the
twin's physics. Target: at least 50,000 times real time (as for the world). Prints the
wall and CPU time (``time.process_time``) of the best run, its events per second, the
process's peak resident memory and the load average (other work on the machine slows
the wall time, less the CPU time). A figure, not a pass/fail test.

    python benchmarks/bench_deployment.py [--repeat 3] [--profile]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin import world  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402

EXTRA_TAGS = [  # five more lone fish: 20 tags in all
    {"name": "carp16", "frequency_mhz": 48.083, "position": [300, 50], "depth_m": 1.2},
    {"name": "carp17", "frequency_mhz": 48.224, "position": [1000, 680], "depth_m": 1.0},
    {"name": "carp18", "frequency_mhz": 48.365, "position": [120, 650], "depth_m": 1.5},
    {"name": "carp19", "frequency_mhz": 48.506, "position": [900, 60], "depth_m": 0.8},
    {"name": "carp20", "frequency_mhz": 48.647, "position": [450, 520], "depth_m": 2.0},
]


def scenario():
    from twin.scenario.schema import TagConfig

    s = load_scenario(ROOT / "scenarios" / "default.yaml",
                      overrides=[("robots[0].battery.capacity_wh", 900.0), ("mission.duration_s", 21600.0)])
    for t in EXTRA_TAGS:
        s.tags.append(TagConfig(**t))
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="best of R runs (3)")
    ap.add_argument("--profile", action="store_true", help="print the top of a cProfile of one run")
    args = ap.parse_args()
    best = None
    for _ in range(args.repeat):
        s = scenario()
        t0, c0 = time.perf_counter(), time.process_time()
        summary = world.run(s)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if best is None or wall < best[0]:
            best = (wall, summary, cpu)
    wall, summary, cpu = best
    sim = summary["sim_time_s"]
    r = summary["robots"]["boat1"]
    print(f"deployment: {len(summary['tags'])} tags, {summary['tags_detected']} detected, "
          f"{summary['tags_localized']} localized; {r['distance_m'] / 1000:.1f} km, {r['bearings']} bearings, "
          f"battery {100 * r['battery_soc_end']:.0f}%, home {r['returned_home']}")
    print(f"simulated {sim / 3600:.2f} h in {wall:.3f} s wall (best of {args.repeat}): "
          f"{sim / wall:,.0f} x real time, {summary['events']:,} events ({summary['events'] / wall:,.0f} /s); "
          f"target 50,000 x")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    print(f"CPU {cpu:.3f} s ({sim / cpu:,.0f} x real time on CPU time), peak RSS {peak_mb:.0f} MB, "
          f"load average {os.getloadavg()[0]:.1f}")
    if args.profile:
        import cProfile
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        world.run(scenario())
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(25)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

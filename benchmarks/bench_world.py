"""World benchmark: one robot, 20 tags, 6 simulated hours, no recording.

Prints simulated seconds per wall second, events per second and peak memory.
Target (issue 2): >= 50,000x real time on one core, peak memory < 200 MB.

    python benchmarks/bench_world.py [--repeat N]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc
from pathlib import Path

from shapely.geometry import Point

from twin.scenario import lake_polygon, load_scenario_text
from twin.world import run

ROOT = Path(__file__).resolve().parents[1]


def scenario_text() -> str:
    """The default lake with 20 tags, and the scripted mission (waypoint laps with a
    bearing on every tag heard) for up to 6 hours: the world's cost, not a controller's
    (``bench_deployment.py`` times the executive)."""
    base = (ROOT / "scenarios" / "default.yaml").read_text()
    water = lake_polygon(load_scenario_text(base, "default"))
    tags, k = [], 0
    while len(tags) < 20:  # a grid over the lake, keeping the points on the water
        x, y = -100 + (k % 7) * 200, -20 + (k // 7) * 140
        k += 1
        if water.buffer(-20).contains(Point(x, y)):
            i = len(tags)
            tags.append(f"  - {{name: t{i:02d}, frequency_mhz: {48.0 + 0.1 * i:.3f}, position: [{x}, {y}], depth_m: 1.0}}")
    head, rest = base.split("tags:", 1)
    robots = rest[rest.index("robots:"):]
    robots = robots[: robots.index("mission:")]
    mission = "mission:\n  controller: scripted\n  duration_s: 21600\n  params: {laps: 20}\n"
    return head + "tags:\n" + "\n".join(tags) + "\n" + robots + mission


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    # a pack big enough for the whole 6 hours (the default boat's 380 Wh lasts about 4 h of this)
    scenario = load_scenario_text(scenario_text(), "bench-20-tags", overrides={"battery.capacity_wh": 800})
    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        summary = run(scenario)
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    tracemalloc.start()
    summary = run(scenario)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    sim = summary["sim_time_s"]
    print(f"simulated {sim:.0f} s ({sim / 3600:.2f} h), best wall {best:.3f} s over {args.repeat} runs")
    print(f"speed: {sim / best:,.0f}x real time (target >= 50,000x)")
    print(f"events: {summary['events']:,} ({summary['events'] / best:,.0f} events/s)")
    print(f"bearings: {sum(r['bearings'] for r in summary['robots'].values())}, "
          f"tags localized {summary['tags_localized']}/{len(summary['tags'])}")
    print(f"peak traced Python memory during a run: {peak / 2**20:.1f} MB; "
          f"process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB (target < 200 MB)")


if __name__ == "__main__":
    main()

"""Figures for the pure physics models: microseconds per call (no pass/fail).

    /work/venv/bin/python benchmarks/bench_physics.py
"""

from __future__ import annotations

import math
import time

import numpy as np
from shapely.geometry import Polygon, box

from twin.physics.battery import BOAT_POWER, Battery
from twin.physics.comms import ZIGBEE, Link
from twin.physics.gps import GpsErrorModel
from twin.physics.navigation import WaterMap
from twin.physics.vehicle import BOAT, plan_motion


def _per_call_us(fn, n: int) -> float:
    t = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t) / n * 1e6


def _lake(n_shell: int = 100) -> Polygon:
    """A ~800 m non-convex lake with ``n_shell`` shore vertices and two islands."""
    ang = np.linspace(0, 2 * np.pi, n_shell, endpoint=False)
    r = 400 + 60 * np.sin(3 * ang) + 35 * np.cos(7 * ang)
    pent = [(120 + 70 * math.cos(a), 30 + 55 * math.sin(a))
            for a in np.linspace(0, 2 * np.pi, 5, endpoint=False)]
    return Polygon(np.c_[r * np.cos(ang), r * np.sin(ang)],
                   [box(-150, -60, -60, 40).exterior.coords, pent])


def main() -> None:
    rng = np.random.default_rng(0)
    for n_shell in (60, 100, 300):
        t = time.perf_counter()
        wm = WaterMap(_lake(n_shell))
        build_ms = (time.perf_counter() - t) * 1e3
        minx, miny, maxx, maxy = wm.water.bounds
        p = rng.uniform([minx, miny], [maxx, maxy], (20_000, 2))
        p = p[wm.contains(p)][:2000]
        pairs = list(zip(p[:1000], p[1000:]))
        it = iter(pairs * 3)
        us = _per_call_us(lambda: wm.route(*next(it)), 3000)
        detour = np.mean([len(wm.route(s, g)) > 2 for s, g in pairs])
        print(f"WaterMap({n_shell + 9} vertices, {len(wm.nodes)} nodes, {wm.n_edges} vis edges): "
              f"build {build_ms:.1f} ms, route {us:.1f} us/query ({detour:.0%} detours)")
    print(f"contains (scalar): {_per_call_us(lambda: wm.contains((10.0, 20.0)), 20_000):.2f} us")

    pts = np.cumsum(rng.normal(0, 60, (200, 2)), axis=0)
    print(f"plan_motion (200 waypoints): {_per_call_us(lambda: plan_motion(pts, 0.0, limits=BOAT), 200):.0f} us")
    plan = plan_motion(pts, 0.0, limits=BOAT)
    ts = rng.uniform(0, plan.t_end, 10_000)
    it2 = iter(np.tile(ts, 5))
    print(f"position_at: {_per_call_us(lambda: plan.position_at(next(it2)), 50_000):.2f} us")
    tv = rng.uniform(0, plan.t_end, 1000)
    us = _per_call_us(lambda: plan.positions_at(tv), 2000)
    print(f"positions_at(1000 times): {us:.1f} us ({us / 1000 * 1e3:.0f} ns/time)")
    print(f"speed_integrals: {_per_call_us(lambda: plan.speed_integrals(100.0, 900.0), 5000):.1f} us")

    gps = GpsErrorModel(np.random.default_rng(1))
    clock = iter(np.arange(0, 1e7, 1.0))
    print(f"GPS sample: {_per_call_us(lambda: gps.sample(next(clock)), 100_000):.2f} us")
    hclock = iter(np.arange(0, 1e7, 1.0))
    print(f"heading_error: {_per_call_us(lambda: gps.heading_error(next(hclock)), 100_000):.2f} us")

    bat = Battery(1e9)  # never empties during the loop
    print(f"battery time_to_cutoff + draw: "
          f"{_per_call_us(lambda: bat.draw(BOAT_POWER.hotel_w(), 1.0), 100_000):.2f} us")
    link = Link(ZIGBEE, np.random.default_rng(2))
    lclock = iter(np.arange(0, 1e7, 3.0))
    print(f"link transmit: {_per_call_us(lambda: link.transmit(next(lclock), 400.0, 64), 100_000):.2f} us")


if __name__ == "__main__":
    main()

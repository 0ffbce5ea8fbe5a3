"""Radio chain benchmark: cost of a dwell, a scan and a bearing. Reports figures, no pass/fail.

    python benchmarks/bench_radio.py [--n N]

* dwell at rest: ``twin.physics.radio.listen`` over a 3 s window, one tag in the passband
  among 20 (what a bearing step costs the world, besides its SimPy events);
* dwell moving: the same with a position and antenna angle per pulse (search while driving);
* scan: 20 frequencies x 0.5 s, tags 50-900 m away (most far: the out-of-range shortcut);
* fit: ``twin.bearing.fit_bearing`` on a 24-sample sweep;
* bearing: a whole ``measure_bearing`` in the calibration harness (SimPy included).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from twin.bearing import fit_bearing
from twin.calibration import CalibrationSetup, Harness
from twin.physics.antenna import LoopAntenna
from twin.physics.propagation import Propagation
from twin.physics.radio import TagRadio, listen
from twin.physics.receiver import ReceiverModel


def per_call_us(fn, n: int) -> float:
    fn()
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=5000)
    args = ap.parse_args()
    n = args.n
    prop, ant, rx = Propagation(), LoopAntenna(), ReceiverModel()
    rng = np.random.default_rng(0)
    angles = np.random.default_rng(1).uniform(-math.pi, math.pi, 20)
    dists = np.linspace(50.0, 900.0, 20)
    sources = [(TagRadio.build(48.0 + 0.1 * i, 100 + i, prop), (d * math.cos(a), d * math.sin(a)), 1.0)
               for i, (d, a) in enumerate(zip(dists, angles))]
    here = np.array([0.0, 0.0])
    clock = [0.0]

    def dwell_rest():
        clock[0] += 3.03
        return listen(48.0, clock[0], clock[0] + 3.0, sources, here, 0.7, ant, prop, rx, rng)

    def dwell_moving():
        clock[0] += 3.03
        t0 = clock[0]
        return listen(48.0, t0, t0 + 3.0, sources,
                      lambda t: np.stack([here[0] + (t - t0), here[1] + 0 * t], axis=1),
                      lambda t: 0.7 + 0.1 * (t - t0), ant, prop, rx, rng)

    def scan():
        for i in range(20):
            clock[0] += 0.53
            listen(48.0 + 0.1 * i, clock[0], clock[0] + 0.5, sources, here, 0.7, ant, prop, rx, rng)

    h = Harness(CalibrationSetup(seed=0))
    res = h.bearing(30.0, 0.0, 0.3)
    a = [s.angle_world_rad for s in res.samples]
    r = [s.rssi_dbm for s in res.samples]
    k = [0]

    def bearing():
        k[0] += 1
        ang = 0.37 * k[0]
        h.bearing(30.0 * math.cos(ang), 30.0 * math.sin(ang), ang)

    heard = sum(len(dwell_rest()[0]) for _ in range(100)) / 100
    print(f"dwell at rest (3 s, 20 tags, 1 in band): {per_call_us(dwell_rest, n):7.1f} us  ({heard:.1f} pulses)")
    print(f"dwell moving  (3 s, per-pulse pose):      {per_call_us(dwell_moving, n):7.1f} us")
    print(f"scan (20 frequencies x 0.5 s):            {per_call_us(scan, max(n // 20, 50)):7.1f} us")
    print(f"fit_bearing (24 samples):                 {per_call_us(lambda: fit_bearing(a, r), n):7.1f} us")
    nb = max(n // 50, 20)
    us = per_call_us(bearing, nb)
    print(f"bearing in the harness (24 dwells, SimPy): {us:7.0f} us = {us / 1e3:.2f} ms "
          f"for {res.duration_s:.0f} s simulated ({res.duration_s / (us * 1e-6):,.0f}x real time)")


if __name__ == "__main__":
    main()

"""Offline solver time per call (thesis parameters: 140 m, 15 deg, t_m 120 s, 5 m) and
the multistep study's wall time.  Prints figures; not a test.

    nice python benchmarks/bench_offline.py [--repeat 50] [--trials 20]
"""

from __future__ import annotations

import argparse
import math
import time

from twin.multirobot import offline as O
from twin.studies import multistep as M

THESIS = dict(sigma_rad=math.pi / 12, lambda_d=1 / 25, t_m_s=120.0)
SOLVERS = {
    "6.1 one robot": lambda: O.one_robot((140.0, 0.0), (0.0, 0.0), **THESIS),
    "6.2 two robots": lambda: O.two_robots((140.0, 0.0), (0.0, 0.0), **THESIS),
    "Thm 6.1 four robots": lambda: O.n_robots((140.0, 0.0), (0.0, 0.0), 4, **THESIS),
    "6.3 r_c 10 m": lambda: O.communication_constrained((140.0, 0.0), (0.0, 0.0), 10.0, **THESIS),
    "6.3 r_c 10 m, four robots": lambda: O.communication_constrained((140.0, 0.0), (0.0, 0.0), 10.0, n=4, **THESIS),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--trials", type=int, default=20, help="multistep study trials per gain")
    a = ap.parse_args()
    print(f"{'solver':<28}{'best ms':>9}{'median ms':>11}   (target < 10 ms, floor 50 ms)")
    for name, f in SOLVERS.items():
        f()
        ts = []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        ts.sort()
        print(f"{name:<28}{1e3 * ts[0]:>9.2f}{1e3 * ts[len(ts) // 2]:>11.2f}")
    t0 = time.perf_counter()
    s = M.run(trials=a.trials, out_dir="out/bench-multistep", workers=1, plot=False)
    wall = time.perf_counter() - t0
    calls = sum(v * a.trials for v in s["calls_by_gain"].values())
    print(f"multistep study, {a.trials} trials x {len(s['gains'])} gains, 1 worker: {wall:.1f} s wall, "
          f"{calls:.0f} solver calls ({1e3 * wall / max(calls, 1):.1f} ms per call with the estimator)")


if __name__ == "__main__":
    main()

"""Benchmark of the bearing estimators: microseconds per EKF update, milliseconds per
batch solve of 10, 100 and 1000 bearings, and how the batch cost grows.

    python benchmarks/bench_estimation.py [--repeat R]

Reports figures only (targets for reference: EKF update <= 20 us, batch of 100 <= 2 ms,
growth no worse than linear); it never passes or fails on time.  Runs on one core:
BLAS threads are limited to one and the process is pinned to a single CPU if possible.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from twin.estimation import EKF, MultiHypothesisEKF, bearing, solve_batch  # noqa: E402

SIG = math.radians(15.0)


def _pin_one_core() -> str:
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    except (AttributeError, OSError):
        return "not pinned"


def _problem(rng, n):
    truth = rng.uniform(-100, 100, 2)
    ang = rng.uniform(-math.pi, math.pi, n)
    r = rng.uniform(50, 200, n)
    S = truth + np.c_[r * np.cos(ang), r * np.sin(ang)]
    z = bearing(S, truth) + rng.normal(0, SIG, n)
    return z, S


def bench_ekf(n_updates: int, rounds: int) -> float:
    """Median over rounds of microseconds per EKF.update (bearing, sensor tuple)."""
    rng = np.random.default_rng(1)
    z, S = _problem(rng, n_updates)
    sensors = [tuple(s) for s in S]
    zs = [float(v) for v in z]
    out = []
    for _ in range(rounds):
        ekf = EKF([0.0, 0.0], 100.0**2 * np.eye(2), sigma_rad=SIG, gate_nis=None)
        upd = ekf.update
        t0 = time.perf_counter()
        for zi, si in zip(zs, sensors):
            upd(zi, si)
        out.append((time.perf_counter() - t0) / n_updates * 1e6)
    return statistics.median(out)


def bench_batch(n: int, repeat: int) -> tuple[float, float]:
    """(median ms per solve_batch of n bearings, mean iterations), over `repeat`
    different random problems, cold start (no prior, no start point)."""
    rng = np.random.default_rng(n)
    problems = [_problem(rng, n) for _ in range(repeat)]
    times, iters = [], []
    for z, S in problems:
        t0 = time.perf_counter()
        res = solve_batch(z, S, SIG)
        times.append((time.perf_counter() - t0) * 1e3)
        iters.append(res.iterations)
    return statistics.median(times), statistics.mean(iters)


def bench_mhekf(k: int) -> float:
    """Milliseconds for k ambiguous updates of an MH-EKF keeping all 2^k hypotheses."""
    rng = np.random.default_rng(3)
    z, S = _problem(rng, k)
    mh = MultiHypothesisEKF([0.0, 0.0], 100.0**2 * np.eye(2), sigma_rad=SIG, gate_nis=None,
                            max_hypotheses=None)
    t0 = time.perf_counter()
    for zi, si in zip(z, S):
        mh.update(zi, si, ambiguous=True)
    return (time.perf_counter() - t0) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200, help="problems per batch size")
    args = ap.parse_args()
    print(f"estimation benchmark ({_pin_one_core()}, BLAS threads 1)")
    us = bench_ekf(20000, 7)
    print(f"EKF update:             {us:8.2f} us per update   (target <= 20 us)")
    res = {}
    for n in (10, 100, 1000):
        ms, it = bench_batch(n, args.repeat if n < 1000 else max(args.repeat // 4, 10))
        res[n] = ms
        per = ms * 1e3 / n
        print(f"batch solve, {n:4d} bearings: {ms:8.3f} ms  ({per:6.2f} us/bearing, "
              f"{it:.1f} iterations){'   (target <= 2 ms)' if n == 100 else ''}")
    print(f"growth 10 -> 100:     x{res[100] / res[10]:6.2f} for x10 bearings")
    print(f"growth 100 -> 1000:   x{res[1000] / res[100]:6.2f} for x10 bearings "
          "(<= 10 is at most linear)")
    print(f"MH-EKF, 12 ambiguous bearings (all 4096 hypotheses kept): {bench_mhekf(12):.2f} ms")


if __name__ == "__main__":
    main()

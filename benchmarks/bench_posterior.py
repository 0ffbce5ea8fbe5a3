"""The controllers' fixes on their own: every ``posterior_fix`` of a 20-tag deployment and a
default run, recorded, then replayed (CPU time) with a digest of the results.

The calls are recorded in process (``twin.estimation.posterior_fix`` wrapped while the
two runs go, arguments deep-copied), then replayed ``--repeat`` times; printed: the CPU
seconds (``time.process_time``) per replay of ``consistent_fix`` and ``grid_posterior``
(median, and the best), and a SHA-256 over every result's means, covariances, modes,
kept and rejected bearings and notes. Two trees that give the same world give the same
calls, so the same digest means bit for bit the same fixes. A figure, not a pass/fail
test.

    python benchmarks/bench_posterior.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "benchmarks"))

import twin.estimation as E  # noqa: E402
import twin.estimation.posterior as P  # noqa: E402
from twin import world  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402


def record() -> list:
    """The ``posterior_fix`` calls of the 20-tag deployment and the default run."""
    import bench_deployment

    calls, inner = [], E.posterior_fix

    def keep(*a, **k):
        calls.append(copy.deepcopy((a, k)))
        return inner(*a, **k)

    E.posterior_fix = keep
    try:
        world.run(bench_deployment.scenario())
        world.run(load_scenario(ROOT / "scenarios" / "default.yaml"))
    finally:
        E.posterior_fix = inner
    return calls


def digest(fixes) -> str:
    h = hashlib.sha256()

    def put(*xs):
        for x in xs:
            h.update(np.ascontiguousarray(x, dtype=float).tobytes())

    for pf in fixes:
        cf = pf.consistent
        put(pf.mean_xy_m, pf.cov_m2, pf.posterior.cell_m, cf.kept, cf.rejected,
            [cf.p_value, cf.dof, cf.consistent, cf.resolved], cf.mixture_mean_xy_m, cf.mixture_cov_m2)
        for m in cf.modes:
            r = m.result
            put(m.weight, r.estimate_xy_m, r.cov_m2, r.information, [r.rank, r.iterations, r.cost, r.min_range_m],
                r.residuals_rad, r.sigma_used_rad)
            h.update((r.status + r.message).encode())
        h.update("|".join(cf.notes).encode())
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="replays; the median and best are printed (5)")
    args = ap.parse_args()
    calls = record()
    spent = {"consistent_fix": 0.0, "grid_posterior": 0.0}
    timed = {}
    for name in spent:
        inner = getattr(P, name)

        def clocked(*a, _inner=inner, _name=name, **k):
            c0 = time.process_time()
            try:
                return _inner(*a, **k)
            finally:
                spent[_name] += time.process_time() - c0

        timed[name] = (inner, clocked)
        setattr(P, name, clocked)
    runs: dict[str, list[float]] = {"consistent_fix": [], "grid_posterior": [], "posterior_fix": []}
    try:
        fixes = None
        for _ in range(args.repeat):
            for name in spent:
                spent[name] = 0.0
            c0 = time.process_time()
            fixes = [E.posterior_fix(*a, **k) for a, k in calls]
            runs["posterior_fix"].append(time.process_time() - c0)
            for name, v in spent.items():
                runs[name].append(v)
    finally:
        for name, (inner, _) in timed.items():
            setattr(P, name, inner)
    n = len(calls)
    sizes = sorted({len(a[0]) for a, _ in calls})
    print(f"{n} posterior_fix calls ({sizes[0]}-{sizes[-1]} bearings), replayed {args.repeat} times; CPU s per replay:")
    for name, v in runs.items():
        print(f"  {name:<15} median {statistics.median(v):.4f}, best {min(v):.4f} ({1e3 * statistics.median(v) / n:.2f} ms a call)")
    print(f"  results digest {digest(fixes)[:16]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

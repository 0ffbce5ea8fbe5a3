"""Sweep throughput: N six-hour single-boat runs of the default scenario on 1 and 2 workers.

Prints wall time, runs per second and the scaling efficiency (rate on n workers over n
times the rate on one, best of --repeat interleaved timings), and checks that every
worker count gave the same result table. Also printed: the time per run inside
``world.run`` and the share of worker time spent there; a per-run time that grows with
the worker count means other processes are taking the cores (see the load average).
CPU time, which the load disturbs less: per run inside ``simulate``, all the workers'
CPU per run (start-up included) and the sweep process's own, and the 1,000-run time
these give on n idle cores. A figure, not a pass/fail test.

    python benchmarks/bench_sweep.py [--runs 1000] [--workers 1,2] [--repeat R] [--dask]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin.sweep import DaskBackend, LocalPool, ResultStore, make_plan, run_sweep, without  # noqa: E402
from twin.sweep.runner import simulate  # noqa: E402

TIMED = ("wall_time_s", "cpu_s", "worker_cpu_s", "worker_pid")  # the table less these is compared


def timed_simulate(text: str, file: str, overrides: list, seed: int) -> dict:
    """``simulate``, with the run's CPU time (``cpu_s``) and the worker's CPU time so far
    (``worker_cpu_s``: all it spent since it started, its imports included) in the summary."""
    t0 = time.process_time()
    summary = simulate(text, file, overrides, seed)
    t1 = time.process_time()
    return {**summary, "cpu_s": t1 - t0, "worker_cpu_s": t1, "worker_pid": os.getpid()}


def _spin(_: int) -> float:
    t0, x = time.perf_counter(), 0
    for i in range(10_000_000):
        x += i * i % 7
    return time.perf_counter() - t0


def machine_scaling(n: int) -> float:
    """The machine's own 1 -> n efficiency right now: a pure-Python loop alone, then in
    n processes at once (time per process alone / time per process together)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ctx.Pool(n) as pool:
        pool.map(_spin, range(n))  # warm up the processes
        alone = min(pool.map(_spin, [0], chunksize=1) for _ in range(2))[0]
        together = sum(pool.map(_spin, range(n), chunksize=1)) / n
    return alone / together


def _rows(table):
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in without(table, TIMED).to_pylist()]


def cpu_figures(table) -> tuple[float, float]:
    """CPU seconds per run: inside the runs (simulate), and all the workers spent (their
    start-up imports, loading and flattening included), from the timed columns."""
    runs = table.column("summary.cpu_s").to_pylist()
    last: dict[int, float] = {}
    pids, cpus = (table.column(f"summary.{c}").to_pylist() for c in ("worker_pid", "worker_cpu_s"))
    for pid, cpu in zip(pids, cpus):
        last[pid] = max(cpu, last.get(pid, 0.0))
    return sum(runs) / len(runs), sum(last.values()) / len(runs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (1,2)")
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "default.yaml"))
    ap.add_argument("--dask", action="store_true", help="a Dask LocalCluster instead of the process pool")
    ap.add_argument("--repeat", type=int, default=1, help="best of R timings per worker count (1)")
    ap.add_argument("--progress", action="store_true")
    args = ap.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    # six simulated hours, one boat: the default scenario as it is, duration made explicit
    sets = ["mission.duration_s=21600"]
    plan = make_plan([args.scenario], sets, args.runs)
    print(f"{args.runs} runs of {Path(args.scenario).name} (6 h simulated, one boat) on "
          f"{'Dask LocalCluster' if args.dask else 'local process pool'}; {os.cpu_count()} CPUs")
    top = max(counts)
    if top > 1:
        print(f"  machine: a CPU loop in {top} processes at once runs at {100 * machine_scaling(top):.0f}% of its "
              f"speed alone (the ceiling for the efficiency below; 100% on {top} idle cores)", flush=True)
    results: dict[int, tuple] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeat):  # interleaved, so a busy spell on the machine hits both counts
            for n in counts:
                out = Path(tmp) / f"w{n}-{rep}"
                backend = DaskBackend(workers=n) if args.dask else LocalPool(n)
                load0 = os.getloadavg()[0]
                t0, c0 = time.perf_counter(), time.process_time()
                outcome = run_sweep(plan, out, backend, progress=args.progress, run_fn=timed_simulate)
                wall, parent_cpu = time.perf_counter() - t0, time.process_time() - c0
                table = ResultStore(out).read()
                if outcome.failed:
                    print(f"  {outcome.failed} run(s) failed, e.g. {outcome.failures[0]['error']}")
                walls = table.column("summary.wall_time_s").to_pylist() if "summary.wall_time_s" in table.column_names else []
                inside = sum(x or 0.0 for x in walls)
                busy = inside / (n * wall)
                print(f"  {n} worker(s): {wall:7.1f} s wall, {outcome.ran / wall:6.2f} runs/s (1,000 runs: "
                      f"{1000 / outcome.ran * wall / 60:.1f} min), {outcome.failed} failed; "
                      f"{inside / max(1, outcome.ran):.3f} s per run in world.run, workers {100 * busy:.0f}% in world.run; "
                      f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
                run_cpu, worker_cpu = cpu_figures(table)
                print(f"    CPU per run: {run_cpu:.3f} s in simulate, {worker_cpu:.3f} s of worker CPU in all "
                      f"({100 * run_cpu / worker_cpu:.0f}% in runs), {parent_cpu / outcome.ran:.3f} s in the sweep "
                      f"process; 1,000 runs on {n} idle core(s) at this CPU: {1000 * worker_cpu / n / 60:.1f} min",
                      flush=True)
                if n not in results or wall < results[n][0]:
                    results[n] = (wall, outcome, _rows(table), worker_cpu, worker_cpu * outcome.ran / (n * wall))
    base_wall = results[counts[0]][0] * counts[0]
    for n in counts[1:]:
        eff = base_wall / (results[n][0] * n)
        print(f"  scaling efficiency {counts[0]} -> {n} workers: {100 * eff:.1f}% (best wall times) = "
              f"{100 * results[counts[0]][3] / results[n][3]:.0f}% (a run's CPU on {counts[0]} over on {n} workers: "
              f"the machine's share, as its ceiling) x {100 * results[n][4] / results[counts[0]][4]:.0f}% (workers' "
              f"CPU over workers x wall, {100 * results[n][4]:.0f}% on {n}, {100 * results[counts[0]][4]:.0f}% on "
              f"{counts[0]}: start-up, the tail and other processes on the cores)")
    print("  (the load average shows other processes competing for the cores during a timing)")
    if top > 1:
        print(f"  machine afterwards: {100 * machine_scaling(top):.0f}% of its speed alone in {top} processes")
    same = all(results[n][2] == results[counts[0]][2] for n in counts)
    print(f"  result tables identical across worker counts: {'yes' if same else 'NO'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())

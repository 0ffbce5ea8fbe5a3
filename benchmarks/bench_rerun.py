"""Rerun recording benchmark: run time with and without ``--rerun``, and the .rrd size.

    python benchmarks/bench_rerun.py [--repeat N] [--set PATH=VALUE ...]

For the default scenario as it is (the executive: search, local search, beta-cautious,
home before the battery reserve), and with an 800 Wh battery so the deployment can use
its whole 6-hour duration. In-process figures are the simulation
(``twin.world.run``) plus, with recording, the recorder's conversion and file write at
``close()``; the one-off ``import rerun`` is reported apart, as is a whole ``twin run``
process with and without ``--rerun``. Each figure is wall-clock seconds and, in
brackets, CPU seconds of this process (``time.process_time``; of the child for a whole
process): on a shared, busy machine the CPU figure is the steadier one. Figures only
(targets for reference: ratio <= 1.5, a few MB for a 6-hour deployment); it never passes
or fails.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "scenarios" / "default.yaml"


def _import_rerun_s() -> float:
    code = "import time; t = time.perf_counter(); import rerun; print(time.perf_counter() - t)"
    return float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)


def _process_s(extra: list[str], overrides: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds (user + system) of a whole ``twin run`` process."""
    cmd = [sys.executable, "-m", "twin", "run", str(DEFAULT), "--quiet", *extra]
    for o in overrides:
        cmd += ["--set", o]
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)


class _Clock:
    """Wall and CPU seconds of a block: ``with _Clock() as c: ...; c.wall, c.cpu``."""

    def __enter__(self):
        self.t0, self.c0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall, self.cpu = time.perf_counter() - self.t0, time.process_time() - self.c0


def bench(label: str, overrides: list[str], repeat: int, tmp: Path) -> None:
    from twin.record.rerun_recorder import RerunRecorder
    from twin.record.telemetry import CallbackSink, Telemetry
    from twin.scenario import load_scenario, parse_override
    from twin.world import run

    scenario = load_scenario(DEFAULT, overrides=[parse_override(o) for o in overrides])
    plain, emitting, recorded, closing = [], [], [], []  # (wall, cpu) pairs
    for i in range(repeat):
        with _Clock() as c:
            summary = run(scenario)
        plain.append((c.wall, c.cpu))
        with _Clock() as c:  # the world's share: records built, dropped
            run(scenario, telemetry=Telemetry([CallbackSink(lambda r: None)]))
        emitting.append((c.wall, c.cpu))
        path = tmp / f"{label}-{i}.rrd"
        with _Clock() as c:
            recorder = RerunRecorder(str(path))
            telemetry = Telemetry([recorder])
            run(scenario, telemetry=telemetry)
            with _Clock() as c_close:
                telemetry.close()
        recorded.append((c.wall, c.cpu))
        closing.append((c_close.wall, c_close.cpu))
    size = path.stat().st_size
    n = sum(recorder.counts.values())
    best = lambda xs: (min(w for w, _ in xs), min(u for _, u in xs))  # noqa: E731
    (p_wall, p_cpu), (r_wall, r_cpu) = best(plain), best(recorded)
    fig = lambda xs: "{:8.3f} s [{:.3f} s CPU]".format(*best(xs))  # noqa: E731
    print(f"{label}: {summary['sim_time_s'] / 3600:.2f} simulated h, {n:,} records, "
          f"{sum(r['bearings'] for r in summary['robots'].values())} bearings")
    print(f"  run without --rerun     {fig(plain)} (best of {repeat})")
    print(f"  run emitting telemetry  {fig(emitting)} (to a sink that drops it: the world's share)")
    print(f"  run with --rerun        {fig(recorded)} (recorder close {fig(closing).strip()})")
    print(f"  slowdown                {r_wall / p_wall:8.2f}x wall, {r_cpu / p_cpu:.2f}x CPU (target <= 1.5x)")
    print(f"  .rrd size               {size / 1e6:8.2f} MB")
    (w0, u0), (w1, u1) = _process_s([], overrides), _process_s(["--rerun", str(tmp / f"{label}-cli.rrd")], overrides)
    print(f"  whole `twin run` process {w0:7.3f} s [{u0:.3f} s CPU] without, {w1:.3f} s [{u1:.3f} s CPU] with --rerun "
          f"({w1 / w0:.2f}x wall, {u1 / u0:.2f}x CPU; with `import rerun`)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    args = ap.parse_args()
    print(f"import rerun: {_import_rerun_s():.3f} s (paid once, only with a Rerun flag)")
    import rerun  # noqa: F401  (not counted below)

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if args.overrides:
            bench("custom", args.overrides, args.repeat, tmp)
        else:
            bench("default", [], args.repeat, tmp)
            bench("default, 800 Wh battery", ["battery.capacity_wh=800"], args.repeat, tmp)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()

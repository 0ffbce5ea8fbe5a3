"""Rerun recording benchmark: run time with and without ``--rerun``, and the .rrd size.

    python benchmarks/bench_rerun.py [--repeat N] [--set PATH=VALUE ...]

For the default scenario as it is (the executive: search, local search, beta-cautious,
home before the battery reserve), and with an 800 Wh battery so the deployment can use
its whole 6-hour duration. In-process figures are the simulation
(``twin.world.run``) plus, with recording, the recorder's conversion and file write at
``close()``; the one-off ``import rerun`` is reported apart, as is a whole ``twin run``
process with and without ``--rerun``. Figures only (targets for reference: ratio <= 2,
.rrd < 50 MB for a 6-hour deployment); it never passes or fails.
"""

from __future__ import annotations

import argparse
import os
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


def _process_s(extra: list[str], overrides: list[str]) -> float:
    cmd = [sys.executable, "-m", "twin", "run", str(DEFAULT), "--quiet", *extra]
    for o in overrides:
        cmd += ["--set", o]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT)
    return time.perf_counter() - t0


def bench(label: str, overrides: list[str], repeat: int, tmp: Path) -> None:
    from twin.record.rerun_recorder import RerunRecorder
    from twin.record.telemetry import CallbackSink, Telemetry
    from twin.scenario import load_scenario, parse_override
    from twin.world import run

    scenario = load_scenario(DEFAULT, overrides=[parse_override(o) for o in overrides])
    plain, emitting, recorded, closing = [], [], [], []
    for i in range(repeat):
        t0 = time.perf_counter()
        summary = run(scenario)
        plain.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        run(scenario, telemetry=Telemetry([CallbackSink(lambda r: None)]))  # the world's share: records built, dropped
        emitting.append(time.perf_counter() - t0)
        path = tmp / f"{label}-{i}.rrd"
        t0 = time.perf_counter()
        recorder = RerunRecorder(str(path))
        telemetry = Telemetry([recorder])
        run(scenario, telemetry=telemetry)
        t1 = time.perf_counter()
        telemetry.close()
        t2 = time.perf_counter()
        recorded.append(t2 - t0)
        closing.append(t2 - t1)
    size = path.stat().st_size
    n = sum(recorder.counts.values())
    best_plain, best_rec = min(plain), min(recorded)
    print(f"{label}: {summary['sim_time_s'] / 3600:.2f} simulated h, {n:,} records, "
          f"{sum(r['bearings'] for r in summary['robots'].values())} bearings")
    print(f"  run without --rerun     {best_plain:8.3f} s (best of {repeat})")
    print(f"  run emitting telemetry  {min(emitting):8.3f} s (to a sink that drops it: the world's share)")
    print(f"  run with --rerun        {best_rec:8.3f} s  (recorder close {min(closing):.3f} s)")
    print(f"  slowdown                {best_rec / best_plain:8.2f}x (target <= 2x)")
    print(f"  .rrd size               {size / 1e6:8.2f} MB (target < 50 MB)")
    p0 = _process_s([], overrides)
    p1 = _process_s(["--rerun", str(tmp / f"{label}-cli.rrd")], overrides)
    print(f"  whole `twin run` process {p0:7.3f} s without, {p1:.3f} s with --rerun ({p1 / p0:.2f}x)")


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

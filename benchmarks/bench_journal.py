"""What ``--journal`` costs: the default deployment in process, plain and journaled.

Modes, run in turn (``--repeat`` rounds, best of each): ``plain`` (no sink); ``records``
(a sink that drops records: the world's cost of building them); ``sim`` (``JournalWriter
(fsync=False)``, what ``twin run --journal`` uses: buffered, to the OS with every record a
resume needs); ``group`` (``fsync=True``, hardware and HIL: every record to the OS, fsync
with checkpoints and bearings and at most once a second otherwise); ``fsync-each`` (write,
flush and fsync per record, as the journal did before). Prints wall and CPU seconds and
each mode's ratio to ``plain``. Target: ``sim`` at most 1.2x (goal 1.05x). A figure, not a
pass/fail test; on a busy machine trust the CPU column and the best of several rounds.

    python benchmarks/bench_journal.py [--repeat 3] [--scenario FILE] [--modes plain,sim]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twin import world  # noqa: E402
from twin.record.journal import JournalWriter, dumps  # noqa: E402
from twin.record.telemetry import Telemetry  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402


class _Drop:
    def write(self, record) -> None:
        pass

    def close(self) -> None:
        pass


class _FsyncEach:
    """The journal as it was: one line per record, flushed and fsynced."""

    def __init__(self, path) -> None:
        self._fh = open(path, "a", encoding="utf-8")

    def write(self, record) -> None:
        self._fh.write(dumps(record) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()


SINKS = {
    "plain": lambda path: None,
    "records": lambda path: _Drop(),
    "sim": lambda path: JournalWriter(path, fsync=False),
    "group": lambda path: JournalWriter(path, fsync=True),
    "fsync-each": _FsyncEach,
}


def run_once(scenario_path: Path, mode: str, folder: str) -> tuple[float, float, int, dict]:
    path = os.path.join(folder, f"{mode}.jsonl")
    if os.path.exists(path):
        os.unlink(path)
    scenario = load_scenario(scenario_path)
    sink = SINKS[mode](path)
    telemetry = Telemetry([sink] if sink is not None else [])
    w0, c0 = time.perf_counter(), time.process_time()
    summary = world.run(scenario, telemetry=telemetry)
    telemetry.close()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    size = os.path.getsize(path) if os.path.exists(path) else 0
    return wall, cpu, size, summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="rounds; the best of each mode is reported (3)")
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "default.yaml")
    ap.add_argument("--modes", default=",".join(SINKS), help=f"comma-separated, of {', '.join(SINKS)}")
    ap.add_argument("--dir", default=None, help="where the journals go (default: a temporary folder here)")
    args = ap.parse_args()
    modes = args.modes.split(",")
    if "plain" not in modes:
        modes.insert(0, "plain")
    best: dict[str, tuple[float, float, int]] = {}
    summaries = {}
    if args.dir is not None:
        Path(args.dir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=args.dir or ROOT) as folder:
        for _ in range(args.repeat):
            for mode in modes:
                wall, cpu, size, summary = run_once(args.scenario, mode, folder)
                b = best.get(mode)
                best[mode] = (min(wall, b[0]) if b else wall, min(cpu, b[1]) if b else cpu, size)
                summaries[mode] = {k: v for k, v in summary.items() if k not in ("wall_time_s",)}
    base_wall, base_cpu, _ = best["plain"]
    print(f"{args.scenario.name}: {summaries['plain']['sim_time_s']:.0f} s simulated, best of {args.repeat}")
    print(f"{'mode':<12}{'wall s':>9}{'cpu s':>9}{'x wall':>9}{'x cpu':>8}{'journal':>11}")
    for mode in modes:
        wall, cpu, size = best[mode]
        print(f"{mode:<12}{wall:9.2f}{cpu:9.2f}{wall / base_wall:9.2f}{cpu / base_cpu:8.2f}"
              f"{size / 1e6:9.2f} MB")
    same = all(s == summaries["plain"] for s in summaries.values())
    print("summaries identical across modes" if same else "SUMMARIES DIFFER across modes")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())

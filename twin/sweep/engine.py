"""Run a sweep: plan the (point, run) jobs, skip what is recorded, run the rest in chunks.

The plan is fixed by the scenario files' text, the ``--set`` specs, ``--sample`` and
seeding; it is written to ``DIR/sweep.json``, and ``resume`` refuses a folder whose plan
differs (more ``runs`` is allowed: seeds do not depend on the total).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from twin.scenario.errors import ScenarioError
from twin.scenario.yamltree import load_located, read_yaml_file

from .backends import BackendError, BackendStartError
from .grid import Axis, grid_points, parse_set, sample_points
from .results import ResultStore
from .runner import Job, RunFn, Task, execute, failed_row
from .seeds import run_seed


class SweepError(RuntimeError):
    """A sweep that cannot start (bad plan, folder in use)."""


class Interrupted(KeyboardInterrupt):
    """A signal that stops the sweep as Ctrl-C does (SIGTERM, SIGHUP)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def signals_interrupt(signums=(signal.SIGTERM, signal.SIGHUP)):
    """Within: these signals raise ``Interrupted`` in the main thread, so a sweep killed by
    a CI timeout or a closed login shell cancels its jobs and keeps what finished."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@dataclass
class Plan:
    files: list[str]
    texts: list[str]
    seeds: list[int]  # scenario seed per file
    axes: list[Axis]
    points: list[list[tuple[str, Any]]]  # overrides per point (without the file)
    point_file: list[int]  # file index per point
    runs: int
    seeding: str = "common"
    sample: int | None = None

    @property
    def swept(self) -> list[str]:
        """The swept parameter names (``scenario`` when several files)."""
        names = [a.path for a in self.axes if a.swept]
        return (["scenario"] if len(self.files) > 1 else []) + names

    def jobs(self) -> list[tuple[int, Job]]:
        """``(file index, Job)`` for every point and run, run-major: run 0 of every point
        first, so a sweep stopped early has runs at every point."""
        out = []
        for r in range(self.runs):
            for p, (over, fi) in enumerate(zip(self.points, self.point_file)):
                seed = run_seed(self.seeds[fi], r, over, self.seeding)
                out.append((fi, Job(p, r, seed, tuple(tuple(o) for o in over))))
        return out

    def manifest(self) -> dict[str, Any]:
        return {
            "scenarios": [{"file": f, "sha256": hashlib.sha256(t.encode()).hexdigest()}
                          for f, t in zip(self.files, self.texts)],
            "sets": [{"path": a.path, "values": list(a.values), "low": a.low, "high": a.high} for a in self.axes],
            "sample": self.sample,
            "seeding": self.seeding,
            "runs": self.runs,
            "points": [{"scenario": self.files[fi], "overrides": [[p, v] for p, v in over]}
                       for over, fi in zip(self.points, self.point_file)],
            "swept": self.swept,
        }


def _scenario_seed(text: str, file: str) -> int:
    try:
        tree = load_located(text, file)[0]
    except ScenarioError as exc:
        raise SweepError(exc.one_line()) from None
    seed = tree.get("seed", 0) if isinstance(tree, dict) else 0
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise SweepError(f"{file}: seed must be a non-negative integer")
    return seed


def make_plan(scenarios: list[str], sets: list[str], runs: int, *, sample: int | None = None,
              seeding: str = "common") -> Plan:
    """Read the scenario files and ``--set`` specs into a plan (no scenario is loaded)."""
    if runs < 1:
        raise SweepError("--runs must be at least 1")
    if not scenarios:
        raise SweepError("no scenario file")
    texts = []
    for f in scenarios:
        try:
            texts.append(read_yaml_file(f))
        except ScenarioError as exc:
            raise SweepError(exc.one_line()) from None
    seeds = [_scenario_seed(t, f) for t, f in zip(texts, scenarios)]
    try:
        axes = [parse_set(s) for s in sets]
        if any(a.path == "seed" for a in axes):
            raise SweepError("--set seed=...: run seeds come from the scenario seed and --runs; "
                             "change the seed in the file (or sweep several files) instead")
        base = sample_points(axes, sample, seeds[0]) if sample else grid_points(axes)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    points = [over for _ in scenarios for over in base]
    point_file = [fi for fi in range(len(scenarios)) for _ in base]
    return Plan(list(scenarios), texts, seeds, axes, points, point_file, runs, seeding, sample)


def check_points(plan: Plan, loader: Callable | None = None, limit: int = 200) -> None:
    """Load every point once (up to ``limit``, evenly spread), so a typo in a path or a
    value out of range fails before any run."""
    if loader is None:
        from twin.scenario import load_scenario_text as loader

    n = len(plan.points)
    picks = range(n) if n <= limit else sorted({round(i * (n - 1) / (limit - 1)) for i in range(limit)})
    checked: set[tuple[int, str]] = set()
    for over, fi in ((plan.points[i], plan.point_file[i]) for i in picks):
        key = (fi, json.dumps(over, default=str))
        if key in checked:
            continue
        checked.add(key)
        try:
            loader(plan.texts[fi], plan.files[fi], over)
        except ScenarioError as exc:
            raise SweepError(str(exc)) from None


def _same_plan(old: dict[str, Any], new: dict[str, Any]) -> str | None:
    for key in ("scenarios", "points", "seeding"):
        if json.dumps(old.get(key), sort_keys=True) != json.dumps(new.get(key), sort_keys=True):
            return key
    return None


@dataclass
class SweepOutcome:
    total: int
    skipped: int
    ran: int = 0
    failed: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    signum: int = 0  # the signal that interrupted it (SIGINT for Ctrl-C)
    stopped: str | None = None  # why the backend could not go on (runs left undone)
    failures: list[dict[str, Any]] = field(default_factory=list)


def chunk_sizes(n: int, workers: int, fixed: int | None = None) -> list[int]:
    """Runs per task, guided: a quarter of the remaining runs per worker (at most 10),
    shrinking to single runs at the end so no worker idles on a long last chunk."""
    sizes, left = [], n
    while left > 0:
        k = fixed or max(1, min(10, math.ceil(left / (4 * max(1, workers)))))
        k = min(k, left)
        sizes.append(k)
        left -= k
    return sizes


def run_sweep(plan: Plan, out: str | Path, backend, *, resume: bool = False, retry_failed: bool = False,
              run_fn: RunFn | None = None, chunk: int | None = None, progress: bool = True,
              on_chunk: Callable[[int], None] | None = None) -> SweepOutcome:
    """Run every job of ``plan`` not yet in ``out`` on ``backend``; parts are written as chunks finish."""
    store = ResultStore(out)
    manifest_path = Path(out) / "sweep.json"
    manifest = plan.manifest()
    if manifest_path.exists() or store.parts():
        if not resume:
            raise SweepError(f"{out} already holds a sweep: pass --resume to finish it, or choose another --out")
        if manifest_path.exists():
            diff = _same_plan(json.loads(manifest_path.read_text()), manifest)
            if diff:
                raise SweepError(f"{out} holds a different sweep ({diff} differ): choose another --out")
    made = missing_folders(out)
    done = store.done()
    jobs = plan.jobs()
    todo = [(fi, j) for fi, j in jobs
            if (j.point, j.run) not in done or (retry_failed and done[(j.point, j.run)] != "ok")]
    result = SweepOutcome(total=len(jobs), skipped=len(jobs) - len(todo))

    from tqdm import tqdm

    bar = None
    start = time.perf_counter()
    try:
        with backend:  # a cluster starts here, and only then is its size known
            Path(out).mkdir(parents=True, exist_ok=True)
            manifest_path.write_text(json.dumps(manifest, indent=1, default=str) + "\n")
            tasks: list[Task] = []
            i = 0
            for k in chunk_sizes(len(todo), backend.workers, chunk):
                piece = todo[i : i + k]
                i += k
                for fi in sorted({f for f, _ in piece}):  # a task holds one scenario file
                    mine = tuple(j for f, j in piece if f == fi)
                    tasks.append(Task(plan.files[fi], plan.texts[fi], mine, run_fn))
            bar = tqdm(total=len(todo), unit="run", disable=not progress, file=sys.stderr, dynamic_ncols=True,
                       desc="sweep", postfix="failed 0")
            for n_chunk, (task, rows) in enumerate(backend.map(execute, tasks)):
                if isinstance(rows, BaseException):
                    msg = f"chunk lost: {type(rows).__name__}: {rows}"
                    rows = [failed_row(task.file, j, msg) for j in task.jobs]
                store.write_part(rows)
                bad = [r for r in rows if r["status"] != "ok"]
                result.ran += len(rows)
                result.failed += len(bad)
                result.failures.extend(bad)
                bar.update(len(rows))
                bar.set_postfix_str(f"failed {result.failed}")
                if on_chunk is not None:
                    on_chunk(n_chunk)
    except KeyboardInterrupt as exc:
        result.interrupted = True
        result.signum = getattr(exc, "signum", signal.SIGINT)
    except BackendStartError:
        remove_empty(made)  # nothing ran: leave no folder behind
        raise
    except BackendError as exc:
        result.stopped = str(exc)
    finally:
        if bar is not None:
            bar.close()
        result.wall_s = time.perf_counter() - start
    store.consolidate()
    return result


def missing_folders(path: str | Path | None) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first."""
    out: list[Path] = []
    d = Path(path).absolute() if path else None
    while d is not None and not d.exists():
        out.append(d)
        d = d.parent if d.parent != d else None
    return out


def remove_empty(folders: list[Path]) -> None:
    """Remove these folders (deepest first) while they are empty: what a refused start made."""
    for d in folders:
        try:
            d.rmdir()
        except OSError:
            return

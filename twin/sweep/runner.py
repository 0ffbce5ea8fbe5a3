"""The worker side of a sweep: a chunk of runs in, one result row per run out.

What travels to a worker is plain data: the scenario file's name and text, and per run
its point, index, seed and overrides. The worker loads the scenario itself (cheap), runs
it, and returns flat rows; an exception in a run becomes a ``failed`` row with its
message and traceback, and the chunk goes on.
"""

from __future__ import annotations

import copy
import json
import shlex
import traceback
from dataclasses import dataclass
from typing import Any, Callable

import yaml

from .metrics import outcome
from .results import flatten

# run_fn(text, file, overrides, seed) -> run summary
RunFn = Callable[[str, str, list, int], dict]


@dataclass(frozen=True)
class Job:
    point: int
    run: int
    seed: int
    overrides: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Task:
    file: str
    text: str
    jobs: tuple[Job, ...]
    run_fn: RunFn | None = None  # None: ``simulate``


_LOADED: dict[tuple[str, str, str], Any] = {}  # per worker: a point's scenario, loaded once


def load_point(text: str, file: str, overrides: list, seed: int):
    """``load_scenario_text(text, file, overrides, seed)``, parsing each point once.

    A point's scenario is loaded once per worker and copied with the run's seed; the
    first time, it is checked against a full load with that seed, and a point whose
    loading depends on the seed beyond ``Scenario.seed`` is always loaded in full.
    """
    from twin.scenario import load_scenario_text

    key = (file, text, json.dumps(overrides, default=str))
    cached = _LOADED.get(key)
    if cached is None:
        full = load_scenario_text(text, file, overrides, seed)
        base = load_scenario_text(text, file, overrides)
        same = copy.deepcopy(base)
        same.seed = seed
        if len(_LOADED) > 512:
            _LOADED.clear()
        _LOADED[key] = base if same == full else False
        return full
    if cached is False:
        return load_scenario_text(text, file, overrides, seed)
    scenario = copy.deepcopy(cached)
    scenario.seed = seed
    return scenario


def simulate(text: str, file: str, overrides: list, seed: int) -> dict:
    """Load the scenario with the overrides and seed, and run the world."""
    from twin.world import run

    return run(load_point(text, file, overrides, seed))


def yaml_value(value: Any) -> str:
    """A value as ``--set`` text that reads back as the same value."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10**9).strip()
    return text[: -len("...")].strip() if text.endswith("...") else text


def repro_command(file: str, seed: int, overrides: list | tuple) -> str:
    """The ``twin run`` command that repeats one run."""
    parts = ["twin", "run", file, "--seed", str(seed)]
    for path, value in overrides:
        parts += ["--set", f"{path}={yaml_value(value)}"]
    return shlex.join(parts)


def base_row(file: str, job: Job) -> dict[str, Any]:
    row: dict[str, Any] = {
        "point": job.point,
        "run": job.run,
        "seed": job.seed,
        "scenario": file,
        "overrides": json.dumps([[p, v] for p, v in job.overrides]),
        "repro": repro_command(file, job.seed, job.overrides),
    }
    for path, value in job.overrides:
        row[f"param.{path}"] = value
    return row


def failed_row(file: str, job: Job, error: str, tb: str | None = None) -> dict[str, Any]:
    return {**base_row(file, job), "status": "failed", "error": error, "traceback": tb}


def run_job(task: Task, job: Job) -> dict[str, Any]:
    run_fn = task.run_fn or simulate
    try:
        summary = run_fn(task.text, task.file, [list(o) for o in job.overrides], job.seed)
    except Exception as exc:  # noqa: BLE001 - every failure is a result
        tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)[-6:])
        return failed_row(task.file, job, f"{type(exc).__name__}: {exc}", tb)
    row = {**base_row(task.file, job), "status": "ok", "error": None, "traceback": None}
    row.update({f"metric.{k}": v for k, v in outcome(summary).items()})
    row.update(flatten(summary, "summary."))
    return row


def execute(task: Task) -> list[dict[str, Any]]:
    """Run every job of the chunk; never raises for a run's failure."""
    return [run_job(task, job) for job in task.jobs]

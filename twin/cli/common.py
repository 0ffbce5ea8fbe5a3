"""Helpers shared by subcommands: scenario loading with one-line errors, atomic writes."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from twin.scenario.errors import ScenarioError, one_line

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "default.yaml"


class CliError(Exception):
    """A user-facing failure: printed as one line on stderr, exit code 2."""


def add_scenario_args(parser, optional: bool = True) -> None:
    if optional:
        parser.add_argument("scenario", nargs="?", default=None,
                            help="scenario YAML file (default: scenarios/default.yaml)")
    else:
        parser.add_argument("scenario", help="scenario YAML file")
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE",
                        help="override a scenario field, e.g. robots[0].speed_mps=1.5 (repeatable)")


def load_from_args(args):
    """The scenario named by ``args`` (with --seed and --set), or raise CliError."""
    from twin.scenario import load_scenario, parse_override

    path = args.scenario or DEFAULT_SCENARIO
    try:
        overrides = [parse_override(o, str(path)) for o in args.overrides]
        return load_scenario(path, overrides=overrides, seed=args.seed)
    except ScenarioError as exc:
        raise CliError(exc.one_line()) from None


def add_resume_arg(parser) -> None:
    parser.add_argument("--resume", metavar="JOURNAL", default=None,
                        help="continue the interrupted mission of this journal from its last checkpoint, "
                             "without repeating completed bearings; appends to it")


def resume_from_args(args, scenario, need_truth: bool = True):
    """The ``ResumePoint`` of ``--resume`` (or None); the run then journals to that file
    (whose ``JournalWriter`` cuts off a torn last line). ``need_truth``: the run restores a
    simulated world from the checkpoints (simulation, HIL; not on hardware)."""
    if not getattr(args, "resume", None):
        return None
    from twin.record.resume import ResumeError, load_resume

    if args.journal and Path(args.journal).resolve() != Path(args.resume).resolve():
        raise CliError(f"--resume {args.resume}: a resumed run appends to that journal, not to {args.journal}")
    try:
        point = load_resume(args.resume, scenario, need_truth=need_truth)
    except ResumeError as exc:
        raise CliError(str(exc)) from None
    args.journal = args.resume
    return point


def open_journal(path, fsync: bool):
    """A ``JournalWriter`` appending to ``path`` (``fsync``: group commit, for hardware and
    HIL), or CliError."""
    from twin.record.journal import JournalError, JournalWriter

    try:
        return JournalWriter(path, fsync=fsync)
    except JournalError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"{path}: cannot open the journal: {exc.strerror or exc}") from None


def discard_journal(telemetry) -> None:
    """Put the journal among ``telemetry``'s sinks back as it was opened (a refused resume)."""
    for sink in telemetry.sinks:
        getattr(sink, "discard", lambda: None)()


def write_json_atomic(path: str | os.PathLike, data: Any) -> None:
    """Write JSON to ``path`` via a temporary file and rename: never half-written."""
    from twin.record.journal import _jsonable

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(_jsonable(data), fh, indent=2, allow_nan=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def guarded(fn):
    """Wrap a subcommand: a CliError or an input error (``ScenarioError``) -> one line on
    stderr and exit code 2."""

    def wrapper(args) -> int:
        try:
            return fn(args)
        except (CliError, ScenarioError) as exc:
            print(one_line(exc), file=sys.stderr)
            return 2

    return wrapper

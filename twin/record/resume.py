"""Resuming an interrupted mission from its measurement journal (``--resume JOURNAL``).

A resumable controller emits a ``checkpoint`` record at each step it could restart from
(its own JSON state, plus the world's truth in simulation and HIL); every completed
bearing and estimate is journaled as it happens. ``load_resume`` reads the journal (a
torn last line is ignored), checks it belongs to the scenario and seed, and returns the
records and the last checkpoint. The mission then restarts from that checkpoint: the
controller gets the journaled measurements (``MissionContext.resumed``) and skips the
bearings already taken, and the run appends to the same journal after a ``resume``
record. A controller whose checkpoints are coarser than its bearings (the executive:
lanes and localizations) redoes the work after its last checkpoint, so those bearings
are taken, and journaled, again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from .journal import JournalError, read_journal


class ResumeError(ValueError):
    """The journal cannot be resumed (one line, names the file)."""


@dataclass
class ResumePoint:
    path: str
    records: list[dict[str, Any]]
    run_start: dict[str, Any]
    checkpoint: dict[str, Any] | None  # the last one; None: restart from the beginning
    attempt: int  # this run's attempt number (1 = the original run)
    last_t_s: float
    bearings: list[dict[str, Any]] = field(default_factory=list)  # completed, journal order

    @property
    def t_s(self) -> float | None:
        return None if self.checkpoint is None else float(self.checkpoint["t_s"])

    @property
    def truth(self) -> dict[str, Any] | None:
        return None if self.checkpoint is None else self.checkpoint.get("truth")

    def state(self, robot: str) -> dict[str, Any] | None:
        """The controller state of ``robot``'s last checkpoint (None if it has none)."""
        for rec in reversed(self.records):
            cp = _as_checkpoint(rec)
            if cp is not None and cp.get("robot") == robot:
                return cp.get("state")
        return None

    def record(self) -> dict[str, Any]:
        """Fields of the ``resume`` record."""
        cp = self.checkpoint
        return {"attempt": self.attempt, "from_t_s": self.t_s, "step": None if cp is None else cp.get("step"),
                "bearings": sum(1 for b in self.bearings if b.get("ok")), "last_t_s": self.last_t_s}


def _as_checkpoint(rec: dict[str, Any]) -> dict[str, Any] | None:
    """A ``checkpoint`` record, or a bearing carrying one, as a checkpoint record."""
    if rec["kind"] == "checkpoint":
        return rec
    if rec["kind"] == "bearing" and rec.get("checkpoint"):
        cp = rec["checkpoint"]
        return {"kind": "checkpoint", "t_s": rec["t_s"], "robot": rec.get("robot"), "step": cp["state"].get("step"),
                "state": cp["state"], "truth": cp.get("truth")}
    return None


def cut_torn_tail(path: str | os.PathLike) -> int:
    """Cut a torn last line (a record a crash did not finish) off the journal, so that
    appended records start on a line of their own. Returns the bytes cut."""
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data or data.endswith(b"\n"):
            return 0
        keep = data.rfind(b"\n") + 1
        fh.truncate(keep)
        fh.flush()
        os.fsync(fh.fileno())
        return len(data) - keep


def load_resume(path: str | os.PathLike, scenario=None) -> ResumePoint:
    """The resume point of the journal at ``path`` (``ResumeError`` if there is none)."""
    path = str(path)
    try:
        records = read_journal(path)
    except FileNotFoundError:
        raise ResumeError(f"{path}: no such journal") from None
    except (OSError, JournalError) as exc:
        raise ResumeError(str(exc)) from None
    if not records or records[0]["kind"] != "run_start":
        raise ResumeError(f"{path}: not a run journal (its first record is not run_start)")
    start = records[0]
    if scenario is not None and (start.get("scenario") != scenario.name or start.get("seed") != scenario.seed):
        raise ResumeError(f"{path}: journal of scenario {start.get('scenario')!r} seed {start.get('seed')}, "
                          f"not {scenario.name!r} seed {scenario.seed}")
    ends = [r for r in records if r["kind"] == "run_end"]
    if ends:
        raise ResumeError(f"{path}: the run ended at {ends[-1]['t_s']:.0f} s: nothing to resume")
    cps = [cp for cp in map(_as_checkpoint, records) if cp is not None]
    attempt = 2 + sum(1 for r in records if r["kind"] == "resume")
    return ResumePoint(path, records, start, cps[-1] if cps else None, attempt,
                       max(float(r["t_s"]) for r in records), [r for r in records if r["kind"] == "bearing"])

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

import math
import os
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from .journal import JournalError, JournalReader
from .telemetry import KINDS


class ResumeError(ValueError):
    """The journal cannot be resumed (one line, ``FILE[:LINE]: ...``)."""


@dataclass
class ResumePoint:
    path: str
    records: list[dict[str, Any]]
    run_start: dict[str, Any]
    checkpoint: dict[str, Any] | None  # the last one; None: restart from the beginning
    attempt: int  # this run's attempt number (1 = the original run)
    last_t_s: float
    bearings: list[dict[str, Any]] = field(default_factory=list)  # completed, journal order
    lines: dict[int, int] = field(default_factory=dict)  # id(record) -> its line in the journal

    @property
    def t_s(self) -> float | None:
        return None if self.checkpoint is None else float(self.checkpoint["t_s"])

    @property
    def truth(self) -> dict[str, Any] | None:
        return None if self.checkpoint is None else self.checkpoint.get("truth")

    def _last_checkpoint(self, robot: str) -> tuple[dict[str, Any], int] | None:
        for rec in reversed(self.records):
            cp = _as_checkpoint(rec)
            if cp is not None and cp.get("robot") == robot:
                return cp, self.lines.get(id(rec), 0)
        return None

    def state(self, robot: str) -> dict[str, Any] | None:
        """The controller state of ``robot``'s last checkpoint (None if it has none)."""
        found = self._last_checkpoint(robot)
        return None if found is None else found[0]["state"]

    @contextmanager
    def restoring(self, robot: str):
        """Around a controller's restore of ``state(robot)``: a state it cannot use (a
        missing key, a wrong type or value) is a ``ResumeError`` naming the checkpoint's line."""
        try:
            yield
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            found = self._last_checkpoint(robot)
            line = "" if found is None else f":{found[1]}"
            what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ResumeError(f"{self.path}{line}: checkpoint.state: {what} (not a state this controller "
                              "wrote)") from None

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


# -- what resuming reads of each record (anything else in a record is not used) ------------
def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _xy(v) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(map(_number, v))


_CHECKS = {
    "text": (lambda v: isinstance(v, str), "text"),
    "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "number": (_number, "a finite number"),
    "xy": (_xy, "[x, y] in metres"),
    "cov": (lambda v: isinstance(v, list) and len(v) == 2 and all(map(_xy, v)), "a 2x2 matrix"),
    "dict": (lambda v: isinstance(v, dict), "an object"),
    "watts": (lambda v: isinstance(v, dict) and all(map(_number, v.values())), "loads in W"),
}
_FIELDS = {  # kind -> {field: check}; a trailing '?' allows null
    "run_start": {"scenario": "text", "seed": "int"},
    "checkpoint": {"robot": "text", "step": "int"},
    "bearing": {"robot": "text", "tag": "text", "ok": "bool", "reason": "text?", "sweep_id": "int?", "step": "int?"},
    "sample": {"sweep_id": "int?"},
    "estimate": {"tag": "text", "mean_xy_m": "xy", "cov_m2": "cov", "n_bearings": "int", "method": "text"},
    "detection": {"tag": "text"},
    "log": {"level": "text", "text": "text"},
}
_TRUTH = {"t_s": "number", "xy_m": "xy", "heading_rad": "number", "odometer_m": "number", "moving": "bool",
          "loads_w": "watts", "t_power_s": "number", "battery_j": "number", "battery_empty": "bool",
          "empty_at_s": "number?", "servo_rad": "number?", "tuned_mhz": "number?"}


def _bad_fields(obj: dict, fields: dict[str, str], where: str) -> str | None:
    for name, check in fields.items():
        optional = check.endswith("?")
        ok, what = _CHECKS[check.rstrip("?")]
        v = obj.get(name)
        if not (ok(v) or (optional and v is None)):
            shown = "missing" if name not in obj else f"{v!r}"[:40]
            return f"{where}.{name}: {shown} is not {what}" + (" or null" if optional else "")
    return None


def _bad_checkpoint(cp: dict, where: str, robots: set[str] | None, need_truth: bool) -> str | None:
    state = cp.get("state")
    if not isinstance(state, dict):
        return f"{where}.state: {'missing' if 'state' not in cp else repr(state)[:40]}: a checkpoint needs " \
               "the controller's state"
    why = _bad_fields(state, {"step": "int"}, f"{where}.state")
    if why:
        return why
    truth = cp.get("truth")
    if truth is None:
        return f"{where}.truth: missing: this checkpoint has no world state (a journal from hardware?) to " \
               "restore the simulated world from" if need_truth else None
    if not isinstance(truth, dict):
        return f"{where}.truth: {truth!r:.40} is not an object"
    for name in sorted(robots or truth):
        st = truth.get(name)
        if not isinstance(st, dict):
            return f"{where}.truth.{name}: missing: the world state of robot {name!r}"
        why = _bad_fields(st, _TRUTH, f"{where}.truth.{name}")
        if why:
            return why
    return None


def _bad_record(rec: dict, robots: set[str] | None, need_truth: bool) -> str | None:
    """What in ``rec`` a resume cannot use (``kind.field: problem``), or None."""
    kind = rec["kind"]
    if kind not in KINDS:
        return f"kind: {kind!r:.40} is not a record kind of this twin"
    why = _bad_fields(rec, _FIELDS.get(kind, {}), kind)
    if why:
        return why
    if kind in ("checkpoint", "bearing") and robots is not None and rec["robot"] not in robots:
        return f"{kind}.robot: {rec['robot']!r:.40} is not a robot of the scenario"
    if kind == "checkpoint":
        return _bad_checkpoint(rec, kind, robots, need_truth)
    if kind == "bearing":
        if rec["ok"]:
            why = _bad_fields(rec, {"z_rad": "number", "sensor_xy_m": "xy"}, "bearing")
            if why:
                return why + " (the bearing is ok)"
        if rec.get("checkpoint") is not None:
            if not isinstance(rec["checkpoint"], dict):
                return f"bearing.checkpoint: {rec['checkpoint']!r:.40} is not an object"
            return _bad_checkpoint(rec["checkpoint"], "bearing.checkpoint", robots, need_truth)
    return None


def load_resume(path: str | os.PathLike, scenario=None, need_truth: bool = False) -> ResumePoint:
    """The resume point of the journal at ``path`` (``ResumeError`` if there is none).
    Every record is checked (``JournalReader``: seal, JSON, kind, t_s), then for what a
    resume reads of it; ``need_truth``: checkpoints must carry the world's state
    (simulation, HIL)."""
    path = str(path)
    reader = JournalReader(path)
    robots = None if scenario is None else {r.name for r in scenario.robots}
    records, lines = [], {}
    try:
        for line, rec in reader:
            why = _bad_record(rec, robots, need_truth)
            if why:
                raise ResumeError(f"{path}:{line}: {why}")
            records.append(rec)
            lines[id(rec)] = line
    except FileNotFoundError:
        raise ResumeError(f"{path}: no such journal") from None
    except IsADirectoryError:
        raise ResumeError(f"{path}: a directory, not a journal") from None
    except OSError as exc:
        raise ResumeError(f"{path}: cannot read it: {exc.strerror or exc}") from None
    except JournalError as exc:
        raise ResumeError(str(exc)) from None
    if not records or records[0]["kind"] != "run_start":
        raise ResumeError(f"{path}:{lines[id(records[0])] if records else 1}: not a run journal (its first record "
                          "is not run_start)")
    start = records[0]
    if scenario is not None and (start.get("scenario") != scenario.name or start.get("seed") != scenario.seed):
        raise ResumeError(f"{path}: journal of scenario {start.get('scenario')!r} seed {start.get('seed')}, "
                          f"not {scenario.name!r} seed {scenario.seed}")
    if scenario is not None and start.get("scenario_digest") is not None:
        from .attach import scenario_digest

        if start["scenario_digest"] != scenario_digest(scenario):
            raise ResumeError(f"{path}:{lines[id(start)]}: run_start.scenario_digest: the journal is of another "
                              f"version of scenario {scenario.name!r} (its file or --set differ)")
    others = [r for r in records[1:] if r["kind"] == "run_start"]
    if others:
        raise ResumeError(f"{path}:{lines[id(others[0])]}: a second run_start: the journal holds more than one "
                          "run, resume only a journal of one")
    ends = [r for r in records if r["kind"] == "run_end"]
    if ends:
        raise ResumeError(f"{path}: the run ended at {ends[-1]['t_s']:.0f} s: nothing to resume")
    cps = [cp for cp in map(_as_checkpoint, records) if cp is not None]
    attempt = 2 + sum(1 for r in records if r["kind"] == "resume")
    return ResumePoint(path, records, start, cps[-1] if cps else None, attempt,
                       max(float(r["t_s"]) for r in records), [r for r in records if r["kind"] == "bearing"], lines)

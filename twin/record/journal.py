"""The measurement journal: one JSON record per line, flushed and fsynced per record.

Crash-safe by construction: a record is one ``write`` of one line followed by
``flush`` + ``os.fsync``, so after a crash the file holds every complete record up to
the last one; ``read_journal`` ignores a torn final line and says so.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Iterator

import numpy as np


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def dumps(record: dict[str, Any]) -> str:
    """One record as one compact JSON line (NaN/inf become null)."""
    return json.dumps(_jsonable(record), separators=(",", ":"), allow_nan=False)


class JournalWriter:
    """A telemetry sink appending to ``path``; ``fsync=False`` only for throwaway runs."""

    def __init__(self, path: str | os.PathLike, fsync: bool = True) -> None:
        self.path = Path(path)
        self.fsync = fsync
        self._fh = open(self.path, "a", encoding="utf-8")

    def write(self, record: dict[str, Any]) -> None:
        self._fh.write(dumps(record) + "\n")
        self._fh.flush()
        if self.fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


class JournalError(ValueError):
    pass


def iter_journal(path: str | os.PathLike) -> Iterator[dict[str, Any]]:
    """Records of a journal in order. A torn last line (crash mid-write) is skipped;
    a malformed line elsewhere raises ``JournalError`` naming the file and line."""
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        lines = fh.readlines()
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            if i == len(lines) and not line.endswith("\n"):
                return  # torn final record from a crash: everything before it is intact
            raise JournalError(f"{path}:{i}: not a JSON record ({exc.msg})") from None
        if not isinstance(rec, dict) or "kind" not in rec or "t_s" not in rec:
            raise JournalError(f"{path}:{i}: record lacks 'kind' or 't_s'")
        yield rec


def read_journal(path: str | os.PathLike) -> list[dict[str, Any]]:
    return list(iter_journal(path))

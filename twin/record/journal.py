"""The measurement journal: one JSON record per line, each sealed by a chained CRC-32.

Line format: the record's compact JSON object with one last member, ``"crc"``, eight
lower-case hex digits::

    {"kind":"pose","t_s":5.0,...,"crc":"1c291ca3"}

``crc`` is ``zlib.crc32`` of the line's bytes before ``,"crc":"``, started from the
previous record's ``crc`` (0 for the first line of the file). A changed byte, a record
spliced in, dropped or moved is a mismatch; the line is still plain JSON for other tools.
(A CRC finds damage and mistakes, not forgery: whoever edits a record on purpose can seal
it again.) A record is complete once its newline is written: a last line without one is a
record a crash did not finish (torn) and is ignored; ``JournalWriter`` cuts it off before
it appends.

Journals written before checksums (no ``crc`` on the first line) are *unverified*: ``twin
replay`` reads them and says so; a resume refuses them (``JournalReader(...,
allow_unverified=False)``), since nothing could tell a damaged record from a real one.

Durability (``JournalWriter(fsync=...)``):

- ``fsync=False`` (simulation): records are buffered in the process and handed to the OS
  with every record a resume needs (``DURABLE_KINDS``: checkpoints, bearings, run start and
  end), past 256 KiB, and at close. A killed process (``kill -9``) loses only records after
  the last checkpoint, which a resume redoes anyway (any prefix of the journal resumes to
  the uninterrupted result); a power loss can lose what the OS had not written to disk.
- ``fsync=True`` (hardware, HIL): every record goes to the OS as it is written (a
  ``kill -9`` loses nothing); ``os.fsync`` with every ``DURABLE_KINDS`` record before the run
  goes on, and for the rest at most once per ``interval_s`` (1 s, group commit, from a
  background thread): a power loss loses at most about the last second of other records.
"""

from __future__ import annotations

import json
import math
import os
import re
import threading
import zlib
from pathlib import Path
from typing import Any, Iterator

import numpy as np

import orjson

DURABLE_KINDS = frozenset({"run_start", "resume", "checkpoint", "bearing", "run_end"})
_SEAL = b',"crc":"'
_SUFFIX = len(_SEAL) + 8 + 3  # ,"crc":"xxxxxxxx"}\n
_BUFFER_BYTES = 256 * 1024


class JournalError(ValueError):
    """A journal that cannot be read or appended to (one line, ``FILE[:LINE]: ...``)."""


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


def _numpy_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


_FAST = json.JSONEncoder(separators=(",", ":"), default=_numpy_default, check_circular=False).encode
_STRICT = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
def _encoded_head(record: dict[str, Any]) -> str:
    """``dumps(record)`` without its closing brace, by the encoder."""
    text = _FAST(record)[:-1]  # numpy values by the encoder's hook, in C
    if "NaN" in text or "Infinity" in text:  # a non-finite float somewhere (or the word in a text)
        text = _STRICT(_jsonable(record))[:-1]
    return text


# orjson writes a record 3 to 9x faster than the encoders above, and the
# same bytes (NaN and inf as null; numpy values by the same hook) but for: floats below 1e-4
# or from 1e16 (Python writes 1e-05 and 1e+16, orjson 0.00001 and 1e16; in between both
# write the shortest digits that read back the same float, tests/test_journal_integrity.py
# compares them), DEL and non-ASCII characters (Python escapes them), and what orjson refuses
# (a TypeError: keys that are not text, integers past 64 bits, float subclasses, deep
# nesting). A line showing any of the first kinds (an "e" before a digit or "-", ".0000", a
# byte past 0x7e) is the encoders' instead: a text holding one only costs the slower path.
_EXPONENT = re.compile(rb"e[-1-9]").search


def _head(record: dict[str, Any]) -> bytes:
    """``dumps(record)`` without its closing brace, as bytes (ASCII): orjson's where they
    are the encoders' (above), else the encoder's."""
    try:
        data = orjson.dumps(record, default=_numpy_default)
    except TypeError:  # what orjson refuses (orjson.JSONEncodeError is a TypeError)
        pass
    else:
        if not (127 in data or not data.isascii() or data.find(b".0000") >= 0 or _EXPONENT(data) is not None):
            return data[:-1]
    return _encoded_head(record).encode()


def dumps(record: dict[str, Any]) -> str:
    """One record as one compact JSON line (NaN/inf become null), without its seal."""
    return _head(record).decode() + "}"


def _seal_head(head: bytes, prev_crc: int) -> tuple[bytes, int]:
    crc = zlib.crc32(head, prev_crc)
    return head + b',"crc":"%08x"}\n' % crc, crc


def seal(text: str, prev_crc: int) -> tuple[bytes, int]:
    """The journal line of a record's JSON ``text`` after a record sealed with ``prev_crc``,
    and its own crc."""
    return _seal_head(text[:-1].encode(), prev_crc)


def seal_records(records, prev_crc: int = 0) -> bytes:
    """The journal bytes of ``records`` (a whole journal when ``prev_crc`` is 0)."""
    out = []
    for rec in records:
        line, prev_crc = _seal_head(_head(rec), prev_crc)
        out.append(line)
    return b"".join(out)


def _unseal(line: bytes, prev_crc: int) -> tuple[bytes, int] | None:
    """``(JSON bytes, crc)`` of a sealed line (ending in a newline), or None if unsealed;
    ``crc`` is -1 when the seal does not match."""
    if len(line) <= _SUFFIX or line[-_SUFFIX:-11] != _SEAL or line[-3:] != b'"}\n':
        return None
    head = line[:-_SUFFIX]
    crc = zlib.crc32(head, prev_crc)
    return head + b"}", crc if line[-11:-3] == b"%08x" % crc else -1


def _tail_crc(path: Path) -> int:
    """Cut a torn last line off the journal at ``path``; the crc of its last record (0 if
    it has none). ``JournalError`` if that record has no seal (not a checksummed journal)."""
    with open(path, "rb+") as fh:
        end = fh.seek(0, os.SEEK_END)
        pos, tail = end, b""
        while pos > 0 and tail.rstrip().count(b"\n") < 1:  # until the last complete record is whole
            step = min(pos, 65536)
            pos -= step
            fh.seek(pos)
            tail = fh.read(step) + tail
        if not tail.endswith(b"\n"):  # a record a crash did not finish
            cut = len(tail) - tail.rfind(b"\n") - 1
            fh.truncate(end - cut)
            fh.flush()
            os.fsync(fh.fileno())
            tail = tail[: len(tail) - cut]
    body = tail.rstrip()  # (blank lines are no records)
    if not body:
        return 0
    last = body[body.rfind(b"\n") + 1:] + b"\n"
    hexed = last[-11:-3]
    if _unseal(last, 0) is None or not all(c in b"0123456789abcdef" for c in hexed):
        raise JournalError(f"{path}: its last record has no checksum (not a journal, or one from before "
                           "checksums): journal to a new file")
    return int(hexed, 16)


class JournalWriter:
    """A telemetry sink appending sealed records to ``path``. ``fsync``: group commit for
    hardware and HIL; False buffers for simulation (durability: see the module)."""

    def __init__(self, path: str | os.PathLike, fsync: bool = True, interval_s: float = 1.0) -> None:
        self.path = Path(path)
        self.fsync = fsync
        self.interval_s = interval_s
        self._crc = _tail_crc(self.path) if self.path.exists() and self.path.stat().st_size else 0
        self._fh = open(self.path, "ab", buffering=0)
        self.start_size = self._fh.seek(0, os.SEEK_END)  # for ``discard``
        self._buf: list[bytes] = []
        self._size = 0
        self._lock = threading.Lock()
        self._dirty = False
        self._stop = threading.Event()
        self._syncer = None
        if fsync:
            self._syncer = threading.Thread(target=self._sync_every_interval, name="journal-fsync", daemon=True)
            self._syncer.start()

    def write(self, record: dict[str, Any]) -> None:
        if "crc" in record:
            raise ValueError("a journal record may not have a field named 'crc' (the journal's seal)")
        line, self._crc = _seal_head(_head(record), self._crc)
        durable = record["kind"] in DURABLE_KINDS
        if self.fsync:
            self._write_all(line)
            self._dirty = True
            if durable:
                self._sync()
            return
        self._buf.append(line)
        self._size += len(line)
        if durable or self._size >= _BUFFER_BYTES:
            self._drain()

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[self._fh.write(view):]

    def _drain(self) -> None:
        if self._buf:
            self._write_all(b"".join(self._buf))
            self._buf, self._size = [], 0

    def _sync(self) -> None:
        with self._lock:
            if self._dirty and not self._fh.closed:
                self._dirty = False
                os.fsync(self._fh.fileno())

    def _sync_every_interval(self) -> None:
        while not self._stop.wait(self.interval_s):
            self._sync()

    def _stop_syncer(self) -> None:
        self._stop.set()
        if self._syncer is not None:
            self._syncer.join()

    def close(self) -> None:
        if self._fh.closed:
            return
        self._stop_syncer()
        self._drain()
        self._sync()
        self._fh.close()

    def discard(self) -> None:
        """Undo this writer: the file back as it was opened (a resume refused mid-way)."""
        if self._fh.closed:
            return
        self._stop_syncer()
        self._buf, self._size = [], 0
        self._fh.truncate(self.start_size)
        os.fsync(self._fh.fileno())
        self._fh.close()


def _reject_constant(name: str):
    raise ValueError(f"{name} is not JSON")


class JournalReader:
    """``(line, record)`` of a journal, in order, each checked: its seal, that it is a JSON
    object with a ``kind`` (text) and a finite ``t_s``. Anything else raises
    ``JournalError`` ``FILE:LINE: ...``, but a torn last line, which is skipped (``torn``:
    its bytes). ``verified``: the journal has checksums (known after the first record);
    without them it is read only with ``allow_unverified``."""

    def __init__(self, path: str | os.PathLike, allow_unverified: bool = False) -> None:
        self.path = Path(path)
        self.allow_unverified = allow_unverified
        self.verified: bool | None = None
        self.torn = 0
        self.crc = 0  # the last record's

    def _error(self, line: int, what: str) -> JournalError:
        return JournalError(f"{self.path}:{line}: {what}")

    def __iter__(self) -> Iterator[tuple[int, dict[str, Any]]]:
        with open(self.path, "rb") as fh:
            for i, line in enumerate(fh, start=1):
                if not line.endswith(b"\n"):
                    self.torn = len(line)  # a record a crash did not finish: everything before it is intact
                    return
                if not line.strip():
                    continue
                yield i, self._record(i, line)

    def _record(self, i: int, line: bytes) -> dict[str, Any]:
        sealed = _unseal(line, self.crc)
        if self.verified is None:
            self.verified = sealed is not None
            if not self.verified and not self.allow_unverified:
                raise self._error(i, "the record has no checksum (a journal from before checksums, or not a "
                                     "journal): it can be replayed, not resumed")
        if self.verified:
            if sealed is None:
                raise self._error(i, "the record has no checksum")
            body, crc = sealed
            if crc < 0:
                raise self._error(i, "checksum mismatch: the record was changed or damaged, or one before it "
                                     "is missing")
            self.crc = crc
        else:
            body = line
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise self._error(i, f"not UTF-8 text (byte {exc.start + 1})") from None
        try:
            rec = json.loads(text, parse_constant=_reject_constant)
        except (ValueError, RecursionError) as exc:
            raise self._error(i, f"not a JSON record ({getattr(exc, 'msg', exc)})") from None
        if not isinstance(rec, dict):
            raise self._error(i, "not a JSON object")
        if not isinstance(rec.get("kind"), str):
            raise self._error(i, "kind: missing or not text")
        t = rec.get("t_s")
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise self._error(i, f"{rec['kind']}.t_s: {t!r} is not a finite number of seconds")
        return rec


def iter_journal(path: str | os.PathLike, allow_unverified: bool = False) -> Iterator[dict[str, Any]]:
    """Records of a journal in order (see ``JournalReader``)."""
    for _, rec in JournalReader(path, allow_unverified):
        yield rec


def read_journal(path: str | os.PathLike, allow_unverified: bool = False) -> list[dict[str, Any]]:
    return list(iter_journal(path, allow_unverified))

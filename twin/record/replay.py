"""Replay: a measurement journal (simulation or field) back into a Rerun recording.

The journal holds the same telemetry records a live run emits, so replay is feeding them
to a ``RerunRecorder`` in order. Every record is checked as it is read (``JournalReader``:
its checksum, JSON, kind and time); a journal from before checksums is replayed
unverified (``on_unverified`` is told). A torn last line (crash mid-write) is skipped;
the recording then shows everything up to the crash. The recording id is the run's with
a ``/replay`` suffix, so a replay never merges into the live recording of the same run in
an open viewer. A journal appended to by several runs (the journal opens in append mode)
gives one recording per run: ``OUT.rrd``, ``OUT-2.rrd``, ...
"""

from __future__ import annotations

import os
from pathlib import Path

from .journal import JournalError, JournalReader


def output_path(rerun: str | os.PathLike, index: int) -> str:
    """The file of the ``index``-th run (1-based) of a journal: OUT.rrd, OUT-2.rrd, ..."""
    p = Path(rerun)
    return str(p if index == 1 else p.with_name(f"{p.stem}-{index}{p.suffix}"))


def replay_journal(journal: str | os.PathLike, *, rerun: str | os.PathLike | None = None, spawn: bool = False,
                   connect: str | None = None, recorder=None, on_unverified=None) -> int:
    """Record every record of ``journal``; returns the number of records replayed.
    ``recorder`` (a sink) replaces the recorders built from the other arguments;
    ``on_unverified()`` is called once if the journal has no checksums. A record the
    recorder cannot draw (only possible unverified, or edited) is a ``JournalError``
    naming its line."""
    from .rerun_recorder import RerunRecorder

    def new(index: int):
        if recorder is not None:
            return recorder
        url = connect
        if spawn and index > 1:  # later runs go to the viewer the first one spawned
            url = connect or f"rerun+http://127.0.0.1:{RerunRecorder.DEFAULT_PORT}/proxy"
        return RerunRecorder(None if rerun is None else output_path(rerun, index), spawn=spawn and index == 1,
                             connect=url, id_suffix="/replay" + ("" if index == 1 else f"/{index}"),
                             flush_interval_s=float("inf"))

    n, runs, current = 0, 0, None
    reader = JournalReader(journal, allow_unverified=True)
    try:
        for line, record in reader:
            if n == 0 and not reader.verified and on_unverified is not None:
                on_unverified()
            if current is None or (record["kind"] == "run_start" and n > 0 and recorder is None):
                if current is not None:
                    current.close()
                runs += 1
                current = new(runs)
            try:
                current.write(record)
            except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
                what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc).splitlines()[0][:200]
                raise JournalError(f"{journal}:{line}: {record['kind']} record: cannot be replayed ({what})") from None
            n += 1
    finally:
        if current is not None:
            current.close()
    return n

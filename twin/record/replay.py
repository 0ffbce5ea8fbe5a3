"""Replay: a measurement journal (simulation or field) back into a Rerun recording.

The journal holds the same telemetry records a live run emits, so replay is feeding them
to a ``RerunRecorder`` in order. A torn last line (crash mid-write) is skipped by
``read_journal``; the recording then shows everything up to the crash. The recording id
is the run's with a ``/replay`` suffix, so a replay never merges into the live recording
of the same run in an open viewer.
"""

from __future__ import annotations

import os

from .journal import iter_journal


def replay_journal(journal: str | os.PathLike, *, rerun: str | os.PathLike | None = None, spawn: bool = False,
                   connect: str | None = None, recorder=None) -> int:
    """Record every record of ``journal``; returns the number of records replayed."""
    if recorder is None:
        from .rerun_recorder import RerunRecorder

        recorder = RerunRecorder(None if rerun is None else str(rerun), spawn=spawn, connect=connect,
                                 id_suffix="/replay", flush_interval_s=float("inf"))
    n = 0
    try:
        for record in iter_journal(journal):
            recorder.write(record)
            n += 1
    finally:
        recorder.close()
    return n

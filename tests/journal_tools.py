"""Helpers for the resume tests: run ``twin`` in-process, write (cut) journals."""

from __future__ import annotations

import pytest

from twin.cli import main
from twin.record.journal import seal_records


def cli(*argv) -> int:
    """Exit code of ``twin ARGV...`` run in this process."""
    with pytest.raises(SystemExit) as end:
        main([str(a) for a in argv])
    return end.value.code


def write_journal(path, records, torn: bool = False) -> None:
    """A journal of ``records`` (checksummed as ``JournalWriter`` writes them); ``torn``
    adds a half-written last line, as a crash leaves."""
    with open(path, "wb") as fh:
        fh.write(seal_records(records))
        if torn:
            fh.write(b'{"kind":"sample","t_s":12')

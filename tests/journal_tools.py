"""Helpers for the resume tests: run ``twin`` in-process, write (cut) journals."""

from __future__ import annotations

import pytest

from twin.cli import main
from twin.record.journal import dumps


def cli(*argv) -> int:
    """Exit code of ``twin ARGV...`` run in this process."""
    with pytest.raises(SystemExit) as end:
        main([str(a) for a in argv])
    return end.value.code


def write_journal(path, records, torn: bool = False) -> None:
    """A journal of ``records``; ``torn`` adds a half-written last line, as a crash leaves."""
    with open(path, "w") as fh:
        for r in records:
            fh.write(dumps(r) + "\n")
        if torn:
            fh.write('{"kind":"sample","t_s":12')

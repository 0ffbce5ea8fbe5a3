"""``twin replay JOURNAL``: turn a measurement journal into a Rerun recording."""

from __future__ import annotations

import sys
from pathlib import Path

from twin.record.attach import add_arguments, wants_recording

from .common import CliError, guarded


def register(sub) -> None:
    p = sub.add_parser("replay", help="turn a measurement journal (simulation or field) into a Rerun recording")
    p.add_argument("journal", help="journal file written by `twin run --journal` or on the robot")
    add_arguments(p)
    p.set_defaults(func=run)


@guarded
def run(args) -> int:
    from twin.record.journal import JournalError
    from twin.record.replay import replay_journal

    journal = Path(args.journal)
    if not journal.is_file():
        raise CliError(f"{journal}: no such journal")
    out = args.rerun
    if not wants_recording(args):
        out = str(journal.with_suffix(".rrd"))
    try:
        n = replay_journal(journal, rerun=out, spawn=args.spawn, connect=args.connect,
                           on_unverified=lambda: print(f"{journal}: no record checksums (a journal from before "
                                                       "them): replayed unverified", file=sys.stderr))
    except JournalError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f"cannot write the recording: {exc}") from None
    if n == 0:
        raise CliError(f"{journal}: no records to replay")
    print(f"replayed {n} records" + (f" into {out}" if out else ""))
    return 0

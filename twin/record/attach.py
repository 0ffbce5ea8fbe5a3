"""Recording flags of ``twin run`` and ``twin replay``: ``--rerun FILE.rrd``, ``--spawn``,
``--connect URL``. Rerun is imported only when one of them is given, so a run without
them pays nothing for it.
"""

from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"


def add_arguments(parser) -> None:
    g = parser.add_argument_group("Rerun recording")
    g.add_argument("--rerun", metavar="FILE.rrd", help="write a Rerun recording of the run")
    g.add_argument("--spawn", action="store_true", help="open a Rerun viewer and stream the run to it")
    g.add_argument("--connect", metavar="URL", default=None,
                   help=f"stream the run to a running Rerun viewer, e.g. {DEFAULT_URL}")


def wants_recording(args) -> bool:
    return bool(getattr(args, "rerun", None) or getattr(args, "spawn", False) or getattr(args, "connect", None))


def scenario_digest(scenario: Any) -> str:
    """A short digest of the scenario's content (after --set and --seed), so what-if
    variants of one scenario get distinct recording ids."""
    try:
        data = dataclasses.asdict(scenario)
        data.pop("source", None)
        text = repr(data)
    except TypeError:
        text = repr(scenario)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def make_sink(args, scenario: Any = None):
    """The ``RerunRecorder`` the flags ask for, or None. Signature of ``twin.cli.run``'s
    sink factories."""
    if not wants_recording(args):
        return None
    from .rerun_recorder import RerunRecorder, recording_id_for

    rid = None
    if scenario is not None:
        rid = recording_id_for(getattr(scenario, "name", "run"), getattr(scenario, "seed", None), scenario_digest(scenario))
    return RerunRecorder(args.rerun, spawn=bool(args.spawn), connect=args.connect, recording_id=rid)


def attach_recording(telemetry, args, scenario: Any = None):
    """Add the recorder the flags ask for to ``telemetry``; returns it (or None)."""
    sink = make_sink(args, scenario)
    if sink is not None:
        telemetry.add(sink)
    return sink

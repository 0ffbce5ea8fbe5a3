"""``twin validate FILE...``: check scenario files without running them."""

from __future__ import annotations

import sys

from .common import CliError, load_from_args


def register(sub) -> None:
    p = sub.add_parser("validate", help="check a scenario file without running it")
    p.add_argument("scenario", nargs="+", help="scenario YAML file(s)")
    p.set_defaults(func=run)


def run(args) -> int:
    status = 0
    for path in args.scenario:
        ns = type("A", (), {"scenario": path, "overrides": [], "seed": None})
        try:
            s = load_from_args(ns)
        except CliError as exc:
            print(exc, file=sys.stderr)
            status = 2
            continue
        print(f"{path}: ok: {s.name}: {len(s.tags)} tags, {len(s.robots)} robot(s), "
              f"controller {s.mission.controller}, seed {s.seed}")
    return status

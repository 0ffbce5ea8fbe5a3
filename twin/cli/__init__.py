"""The ``twin`` command: one subcommand per module in ``SUBCOMMANDS``.

Each module has ``register(subparsers)``, which adds its parser and sets ``func`` to a
callable taking the parsed arguments and returning the exit code.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

INTERNAL_ERROR = 70  # sysexits' EX_SOFTWARE: input errors are 2, a bug of ours is this

SUBCOMMANDS = [
    "twin.cli.run",
    "twin.cli.validate",
    "twin.cli.calibrate",
    "twin.cli.locate",
    "twin.cli.bounds",
    "twin.cli.study",
    "twin.cli.pursuit",
    "twin.cli.sweep",
    "twin.cli.replay",
    "twin.cli.hil",
    "twin.cli.rig",
    "twin.cli.iq",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="twin",
        description="Field-trial simulator and digital twin for robots that localize radio-tagged fish.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> None:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        sys.exit(2)
    try:
        code = args.func(args)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `twin run | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 0
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        code = 130
    except Exception as exc:  # noqa: BLE001 - the last resort: one line, never a traceback
        if os.environ.get("TWIN_DEBUG"):
            raise
        from twin.scenario.errors import one_line

        print(one_line(f"twin {args.command}: internal error: {type(exc).__name__}: {exc} "
                       "(a bug in twin: please report it; TWIN_DEBUG=1 shows the traceback)"), file=sys.stderr)
        code = INTERNAL_ERROR
    sys.exit(code)

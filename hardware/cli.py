"""``twin run SCENARIO --hardware RIG.yaml``: the flag, and the run on real devices."""

from __future__ import annotations


def add_arguments(parser) -> None:
    parser.add_argument("--hardware", metavar="RIG.yaml", default=None,
                        help="run the mission on the real devices of this rig file, in wall-clock time")


def run_on_hardware(args, scenario, telemetry, resume=None) -> dict:
    """Load the rig and run (``resume``: a ``ResumePoint``); errors become one-line ``CliError``s."""
    from twin.cli.common import CliError
    from twin.record.resume import ResumeError

    from .rig import RigError, load_rig
    from .runtime import HardwareError, run_hardware

    try:
        rig = load_rig(args.hardware)
        return run_hardware(scenario, rig, telemetry=telemetry, until_s=args.until, resume=resume)
    except RigError as exc:
        raise CliError(exc.one_line()) from None
    except ResumeError:  # a checkpoint state the controller cannot use: twin run says so
        raise
    except (HardwareError, OSError, ValueError) as exc:
        raise CliError(f"{args.hardware}: {exc}") from None

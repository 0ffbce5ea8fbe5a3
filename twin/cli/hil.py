"""``twin hil SCENARIO [RIG.yaml]``: the real hardware drivers against the twin's wire-level
emulators (MAVLink vehicle, Dynamixel servo, NMEA GPS behind a real gpsd, RSSI stream)."""

from __future__ import annotations

from .common import (CliError, add_resume_arg, add_scenario_args, discard_journal, guarded, load_from_args,
                     open_journal, resume_from_args, write_json_atomic)


def register(sub) -> None:
    p = sub.add_parser("hil", help="run a scenario through the real hardware drivers against the emulators")
    add_scenario_args(p, optional=False)
    p.add_argument("rig", nargs="?", default=None, help="rig YAML (default: hardware/rigs/emulators.yaml)")
    p.add_argument("--time-factor", type=float, default=1.0, metavar="F",
                   help="wall seconds per simulated second (0.02 runs 50 times faster); default 1")
    p.add_argument("--vehicle", choices=("emulator", "sitl"), default="emulator",
                   help="the autopilot: the twin's MAVLink emulator (default) or ArduPilot's Rover SITL "
                        "(../shared/sitl/ardurover or $TWIN_SITL_DIR; runs at 1/F times real time)")
    p.add_argument("--until", type=float, default=None, metavar="T", help="stop at mission time T seconds")
    p.add_argument("--summary", metavar="FILE.json", help="write the run summary as JSON")
    p.add_argument("--journal", metavar="FILE",
                   help="append every record to a crash-safe, checksummed journal (JSON lines, fsynced)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_resume_arg(p)
    p.set_defaults(func=run)


@guarded
def run(args) -> int:
    from hardware.rig import RigError, load_rig
    from hardware.runtime import HardwareError
    from hardware.signing import ProvisionError
    from twin.emulators.hil import run_hil
    from twin.record.resume import ResumeError
    from twin.record.summary import format_summary
    from twin.record.telemetry import Telemetry

    if args.time_factor <= 0:
        raise CliError(f"--time-factor must be positive, not {args.time_factor:g}")
    if args.vehicle == "sitl":
        from twin.emulators.hil import SITL_MAX_SPEEDUP

        if args.time_factor < 1.0 / SITL_MAX_SPEEDUP:
            raise CliError(f"--time-factor {args.time_factor:g} asks SITL for {1 / args.time_factor:g} times real "
                           f"time; it keeps up with at most {SITL_MAX_SPEEDUP:g} (--time-factor "
                           f"{1 / SITL_MAX_SPEEDUP:.3g})")
        if args.resume:
            raise CliError("--resume does not work with --vehicle sitl (SITL starts at home)")
    scenario = load_from_args(args)
    resume = resume_from_args(args, scenario)
    try:
        rig = load_rig(args.rig) if args.rig else None
    except RigError as exc:
        raise CliError(exc.one_line()) from None
    telemetry = Telemetry()
    if args.journal:  # as on the boat: group commit
        telemetry.add(open_journal(args.journal, fsync=True))
    try:
        summary = run_hil(scenario, rig, factor=args.time_factor, telemetry=telemetry, until_s=args.until,
                          resume=resume, vehicle=args.vehicle)
    except ResumeError as exc:  # a checkpoint state the controller cannot use: the journal as it was
        discard_journal(telemetry)
        raise CliError(str(exc)) from None
    except (HardwareError, RigError, ProvisionError, FileNotFoundError, ValueError) as exc:
        raise CliError(f"hil: {exc}") from None
    finally:
        telemetry.close()
    if args.summary:
        write_json_atomic(args.summary, summary)
    if not args.quiet:
        print(format_summary(summary))
        if summary.get("aborted"):
            print(f"aborted: {summary['aborted']}")
    return 1 if summary.get("aborted") else 0

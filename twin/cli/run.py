"""``twin run [SCENARIO]``: run a mission in simulation and print its summary."""

from __future__ import annotations


from .common import (CliError, add_resume_arg, add_scenario_args, discard_journal, guarded, load_from_args,
                     open_journal, resume_from_args, write_json_atomic)


def register(sub) -> None:
    p = sub.add_parser("run", help="run a scenario's mission and print the summary")
    add_scenario_args(p)
    p.add_argument("--until", type=float, default=None, metavar="T", help="stop at simulated time T seconds")
    p.add_argument("--summary", metavar="FILE.json", help="write the run summary as JSON")
    p.add_argument("--journal", metavar="FILE",
                   help="append every record to a crash-safe, checksummed journal (JSON lines)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_resume_arg(p)
    # recording and hardware flags are added by their modules
    for extend in _EXTENSIONS:
        extend(p)
    p.set_defaults(func=run)


_EXTENSIONS: list = []  # functions adding flags to the run parser
_SINK_FACTORIES: list = []  # functions (args, scenario) -> telemetry sink or None

from twin.record import attach as _rerun  # noqa: E402  --rerun/--spawn/--connect; imports rerun only when used

_EXTENSIONS.append(_rerun.add_arguments)
_SINK_FACTORIES.append(_rerun.make_sink)

from hardware import cli as _hardware  # noqa: E402  --hardware RIG.yaml

_EXTENSIONS.append(_hardware.add_arguments)


@guarded
def run(args) -> int:
    from twin.record.summary import format_summary
    from twin.record.telemetry import Telemetry

    from twin.record.resume import ResumeError

    scenario = load_from_args(args)
    hardware = bool(getattr(args, "hardware", None))
    resume = resume_from_args(args, scenario, need_truth=not hardware)
    telemetry = Telemetry()
    try:
        if args.journal:
            telemetry.add(open_journal(args.journal, fsync=hardware))
        for factory in _SINK_FACTORIES:
            sink = factory(args, scenario)
            if sink is not None:
                telemetry.add(sink)
    except OSError as exc:
        telemetry.close()
        raise CliError(f"cannot open output: {exc}") from None
    try:
        if hardware:
            from hardware.cli import run_on_hardware

            summary = run_on_hardware(args, scenario, telemetry, resume)
        else:
            from twin.world import run as run_world

            try:
                summary = run_world(scenario, telemetry=telemetry, until_s=args.until, resume=resume)
            except ResumeError:
                raise
            except ValueError as exc:
                if resume is None:
                    raise
                raise CliError(f"--resume {args.resume}: {exc}") from None
    except ResumeError as exc:  # a checkpoint state the controller cannot use: the journal as it was
        discard_journal(telemetry)
        raise CliError(str(exc)) from None
    finally:
        telemetry.close()
    if args.summary:
        write_json_atomic(args.summary, summary)
    if not args.quiet:
        print(format_summary(summary))
    return 0

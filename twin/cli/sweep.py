"""``twin sweep SCENARIO... --set PATH=SPEC --runs N --out DIR``: seeded Monte Carlo what-ifs."""

from __future__ import annotations

import sys
from pathlib import Path

from .common import CliError, guarded

CONFIRM_RUNS = 10_000  # a plan this large asks first (--yes): at ~1 run/s on a laptop, hours of work
MAX_RUNS = 10_000_000  # refused outright: the plan's job list alone would not fit in memory


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="seeded Monte Carlo runs over a grid or sample of scenario fields",
        description="Run --runs seeded repetitions at every point of a grid (or sample) over scenario "
                    "fields, write one Parquet row per run to DIR, print a table per point and plot it. "
                    "Several scenario files are one more swept parameter ('scenario').")
    p.add_argument("scenario", nargs="+", help="scenario YAML file(s)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="PATH=SPEC",
                   help="a:b:step (inclusive), v1,v2,... (YAML values), a:b (range, --sample only) "
                        "or one value; repeatable, e.g. battery.capacity_wh=200:600:50")
    p.add_argument("--runs", type=int, default=10, help="seeded runs per point (default 10)")
    p.add_argument("--out", required=True, metavar="DIR", help="results folder")
    p.add_argument("--sample", type=int, metavar="N", help="N Latin-hypercube points instead of the grid")
    p.add_argument("--seeding", choices=["common", "independent"], default="common",
                   help="common: run r has the same seed at every point (default); independent: per point")
    p.add_argument("--resume", action="store_true", help="run only what DIR does not hold yet")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run failed runs again too")
    p.add_argument("--yes", action="store_true",
                   help=f"run a plan of more than {CONFIRM_RUNS:,} runs without asking")
    g = p.add_argument_group("where to run (default: a local process pool)")
    g.add_argument("--workers", type=int, metavar="N", help="worker processes (default: one per CPU)")
    g.add_argument("--dask", action="store_true", help="a Dask LocalCluster of --workers processes")
    g.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786")
    g.add_argument("--slurm", action="store_true", help="a SLURM cluster through dask-jobqueue")
    g.add_argument("--slurm-queue", metavar="PARTITION")
    g.add_argument("--slurm-account", metavar="ACCOUNT")
    g.add_argument("--slurm-cores", type=int, metavar="N",
                   help="cores (= workers) per job (default 4, fewer if the partition's nodes have fewer)")
    g.add_argument("--slurm-memory", default="4GB", metavar="MEM", help="memory per job (4GB)")
    g.add_argument("--slurm-walltime", default="01:00:00", metavar="HH:MM:SS")
    g.add_argument("--slurm-jobs", type=int, default=1, metavar="N", help="batch jobs to submit (1)")
    g.add_argument("--slurm-extra", action="append", default=[], metavar="DIRECTIVE",
                   help="another #SBATCH directive, e.g. --slurm-extra=--qos=short (repeatable)")
    g.add_argument("--slurm-host", metavar="HOST", help="address the scheduler binds to (reachable from nodes)")
    g.add_argument("--slurm-interface", metavar="IFACE", help="network interface for scheduler and workers")
    g.add_argument("--slurm-python", metavar="PATH",
                   help="the workers' python as the nodes see it (default: this one; a venv on a shared filesystem)")
    g.add_argument("--slurm-retries", type=int, default=3, metavar="N",
                   help="lost jobs (walltime, node failure) replaced in all, if a chunk finished meanwhile (3)")
    g.add_argument("--slurm-poll", type=float, default=5.0, metavar="S", help="seconds between squeue checks (5)")
    g.add_argument("--slurm-print-script", action="store_true",
                   help="print the script of the first job as it would be submitted, and exit")
    o = p.add_argument_group("output")
    o.add_argument("--chunk", type=int, metavar="K", help="runs per task (default: automatic)")
    o.add_argument("--confidence", type=float, default=0.95, help="interval level (0.95)")
    o.add_argument("--no-plots", action="store_true")
    o.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def _slurm_options(args):
    from twin.sweep import SlurmOptions

    if args.slurm_cores is not None and args.slurm_cores < 1:
        raise CliError("--slurm-cores must be at least 1")
    if args.slurm_jobs < 1:
        raise CliError("--slurm-jobs must be at least 1")
    if args.slurm_poll <= 0:
        raise CliError("--slurm-poll must be positive")
    return SlurmOptions(queue=args.slurm_queue, account=args.slurm_account, cores=args.slurm_cores,
                        memory=args.slurm_memory, walltime=args.slurm_walltime, jobs=args.slurm_jobs,
                        host=args.slurm_host, interface=args.slurm_interface, extra=args.slurm_extra,
                        python=args.slurm_python or sys.executable, retries=max(0, args.slurm_retries),
                        poll_s=args.slurm_poll, log_directory=str(Path(args.out).absolute() / "slurm"))


def _confirm_size(n_points: int, runs: int, yes: bool) -> None:
    """A plan of more than ``CONFIRM_RUNS`` runs needs --yes (or a 'y' on a terminal);
    more than ``MAX_RUNS`` is refused."""
    total = n_points * runs
    size = f"{n_points:,} point(s) x {runs:,} run(s) = {total:,} runs"
    if total > MAX_RUNS:
        raise CliError(f"sweep: {size}, over the limit of {MAX_RUNS:,}")
    if total <= CONFIRM_RUNS or yes:
        return
    if sys.stdin.isatty() and sys.stderr.isatty():
        print(f"sweep: {size}: run them all? [y/N] ", end="", file=sys.stderr, flush=True)
        if sys.stdin.readline().strip().lower() in ("y", "yes"):
            return
    raise CliError(f"sweep: {size}, more than {CONFIRM_RUNS:,}: pass --yes to run them")


def _backend(args):
    from twin.sweep import DaskBackend, LocalPool

    chosen = sum(bool(x) for x in (args.dask, args.scheduler, args.slurm))
    if chosen > 1:
        raise CliError("give at most one of --dask, --scheduler and --slurm")
    if args.slurm:
        opts = _slurm_options(args)
        cores = opts.cores or "up to 4"
        return DaskBackend(slurm=opts), f"SLURM ({args.slurm_jobs} job(s) x {cores} workers)"
    if args.scheduler:
        return DaskBackend(address=args.scheduler), f"Dask scheduler {args.scheduler}"
    if args.dask:
        b = DaskBackend(workers=args.workers)
        return b, f"Dask LocalCluster ({b.workers} workers)"
    b = LocalPool(args.workers)
    return b, f"local pool ({b.workers} workers)"


@guarded
def run(args) -> int:
    from twin.sweep import BackendStartError, ResultStore, SweepError, check_points, make_plan, run_sweep
    from twin.sweep.engine import signals_interrupt
    from twin.sweep.plots import make_plots
    from twin.sweep.report import format_table, point_table, write_csv

    if not 0 < args.confidence < 1:
        raise CliError("--confidence must be between 0 and 1")
    if args.slurm_print_script:
        from twin.sweep import slurm_job_script

        try:
            print(slurm_job_script(_slurm_options(args)))
        except BackendStartError as exc:
            raise CliError(str(exc)) from None
        return 0
    try:
        plan = make_plan(args.scenario, args.sets, args.runs, sample=args.sample, seeding=args.seeding)
        _confirm_size(len(plan.points), plan.runs, args.yes)
        check_points(plan)
    except SweepError as exc:
        raise CliError(str(exc)) from None
    backend, where = _backend(args)
    n_points = len(plan.points)
    print(f"sweep: {n_points} point(s) x {plan.runs} run(s) = {n_points * plan.runs} runs on {where}; "
          f"swept: {', '.join(plan.swept) or 'nothing'}", file=sys.stderr)
    _, first = plan.jobs()[0]
    from twin.sweep.runner import repro_command

    print(f"run 0 of point 0 alone: {repro_command(plan.files[plan.point_file[0]], first.seed, first.overrides)}",
          file=sys.stderr)
    try:
        with signals_interrupt():
            outcome = run_sweep(plan, args.out, backend, resume=args.resume, retry_failed=args.retry_failed,
                                chunk=args.chunk, progress=not args.no_progress)
    except (SweepError, BackendStartError) as exc:
        raise CliError(str(exc)) from None
    if outcome.skipped:
        print(f"resumed: {outcome.skipped} run(s) already recorded", file=sys.stderr)
    store = ResultStore(args.out)
    table = store.read()
    if table is not None:
        points = point_table(table, args.confidence)
        print(format_table(points, plan.swept, args.confidence))
        write_csv(points, Path(args.out) / "summary.csv")
        if not args.no_plots:
            paths = make_plots(table, plan.swept, Path(args.out) / "plots", args.confidence)
            print(f"{len(paths)} plot(s) in {Path(args.out) / 'plots'}", file=sys.stderr)
    rate = outcome.ran / outcome.wall_s if outcome.wall_s > 0 else 0.0
    print(f"{outcome.ran} run(s) in {outcome.wall_s:.1f} s ({rate:.2f} runs/s), {outcome.failed} failed; "
          f"results in {store.table_path}", file=sys.stderr)
    for row in outcome.failures[:5]:
        print(f"failed: point {row['point']} run {row['run']}: {row['error']}\n  repeat: {row['repro']}",
              file=sys.stderr)
    if outcome.stopped:
        print(f"stopped: {outcome.stopped}", file=sys.stderr)
        print("what finished is kept: finish with the same command and --resume", file=sys.stderr)
        return 3
    if outcome.interrupted:
        print("interrupted: finish with the same command and --resume", file=sys.stderr)
        return 128 + outcome.signum
    return 1 if outcome.failed else 0

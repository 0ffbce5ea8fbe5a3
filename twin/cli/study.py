"""``twin study NAME [--trials N] [--out DIR] [--seed S] [--workers W] [--physics]``, and
``twin study consistency [--seeds N] [--scenario FILE] [--estimators LIST] [--set PATH=VALUE]``.

Runs a study of ``twin.studies.STUDIES`` and writes ``DIR/NAME.csv``, ``.png`` and
``.json``.  Without ``--physics`` a study runs in the thesis' abstract setting (pure
geometry); ``--physics`` needs the simulated world. ``consistency`` always runs the
simulated world, over seeds of a scenario file.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time

from ..studies import STUDIES
from .common import DEFAULT_SCENARIO, CliError, guarded, load_from_args


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "study",
        help="run a simulation study (e.g. beta-cautious) and write CSV/PNG/JSON",
        description="Run a simulation study and write DIR/NAME.csv, .png and .json.",
    )
    p.add_argument("name", choices=sorted(STUDIES), metavar="NAME", help=f"one of: {', '.join(sorted(STUDIES))}")
    p.add_argument("--trials", type=int, default=None,
                   help="trials per configuration (default 1000; placesensors 200; multistep 100; offline is deterministic)")
    p.add_argument("--out", default="out", metavar="DIR", help="output directory (default ./out)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed (default 0; consistency: the scenario's seed, from which run seeds derive)")
    p.add_argument("--seeds", type=int, default=None, metavar="N", help="consistency: seeds per estimator (default 20)")
    p.add_argument("--scenario", default=None, metavar="FILE",
                   help="consistency: scenario file (default scenarios/default.yaml)")
    p.add_argument("--estimators", default=None, metavar="LIST",
                   help="consistency: comma-separated estimators (default ekf,batch,mhekf,gsf)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE",
                   help="consistency: override a scenario field (repeatable)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default min(2, cpus))")
    p.add_argument("--physics", action="store_true", help="run in the simulated world instead of the abstract setting")
    p.set_defaults(func=run)


def _world_available() -> bool:
    return importlib.util.find_spec("twin.world") is not None


@guarded
def _run_consistency(args) -> int:
    mod = importlib.import_module(STUDIES["consistency"])
    from twin.scenario import parse_override

    if args.trials is not None or args.physics:
        raise CliError("twin study consistency: use --seeds N (it always runs the simulated world)")
    seeds = 20 if args.seeds is None else args.seeds
    if seeds < 1:
        raise CliError("twin study consistency: --seeds must be >= 1")
    names = tuple(mod.ESTIMATORS if args.estimators is None else [e.strip() for e in args.estimators.split(",")])
    bad = [e for e in names if e not in mod.ESTIMATORS]
    if bad or not names:
        raise CliError(f"twin study consistency: --estimators: unknown {', '.join(bad) or '(none given)'} "
                       f"(one of {', '.join(mod.ESTIMATORS)})")
    load_from_args(args)  # bad input: one line, exit 2, before any run
    path = args.scenario or str(DEFAULT_SCENARIO)
    overrides = [parse_override(o) for o in args.overrides]
    t0 = time.perf_counter()
    summary = mod.run(seeds=seeds, out_dir=args.out, scenario=path, estimators=names, overrides=overrides,
                      base_seed=args.seed, workers=args.workers)
    print(mod.report(summary))
    print(f"wrote {args.out}/{mod.NAME}.csv, -bearings.csv, -runs.csv, .png, .json in "
          f"{time.perf_counter() - t0:.1f} s wall time")
    return 0 if not any(s["runs_failed"] for s in summary["estimators"].values()) else 1


def run(args) -> int:
    mod = importlib.import_module(STUDIES[args.name])
    if args.name == "consistency":
        return _run_consistency(args)
    if args.seeds is not None or args.scenario is not None or args.estimators is not None or args.overrides:
        print(f"twin study {args.name}: --seeds, --scenario, --estimators and --set are for the consistency study",
              file=sys.stderr)
        return 2
    args.trials = getattr(mod, "DEFAULT_TRIALS", 1000) if args.trials is None else args.trials
    args.seed = 0 if args.seed is None else args.seed
    if args.physics:
        if not _world_available() or not hasattr(mod, "run_physics"):
            print(
                f"twin study {args.name} --physics: the physics setting needs the simulated world "
                "(twin.sim.world and a physics runner for this study), which is not available yet; "
                "run without --physics for the thesis' abstract setting.",
                file=sys.stderr,
            )
            return 2
        runner = mod.run_physics
    else:
        runner = mod.run
    if args.trials < 1:
        print("twin study: --trials must be >= 1", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    summary = runner(trials=args.trials, out_dir=args.out, seed=args.seed, workers=args.workers)
    print(mod.report(summary))
    print(f"wrote {args.out}/{args.name}.csv, .png, .json in {time.perf_counter() - t0:.1f} s wall time")
    return 0

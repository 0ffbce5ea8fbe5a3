"""``twin study NAME [--trials N] [--out DIR] [--seed S] [--workers W] [--physics]``.

Runs a study of ``twin.studies.STUDIES`` and writes ``DIR/NAME.csv``, ``.png`` and
``.json``.  Without ``--physics`` a study runs in the thesis' abstract setting (pure
geometry); ``--physics`` needs the simulated world.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import time

from ..studies import STUDIES


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "study",
        help="run a simulation study (e.g. beta-cautious) and write CSV/PNG/JSON",
        description="Run a simulation study and write DIR/NAME.csv, .png and .json.",
    )
    p.add_argument("name", choices=sorted(STUDIES), metavar="NAME", help=f"one of: {', '.join(sorted(STUDIES))}")
    p.add_argument("--trials", type=int, default=1000, help="trials per configuration (default 1000)")
    p.add_argument("--out", default="out", metavar="DIR", help="output directory (default ./out)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default min(2, cpus))")
    p.add_argument("--physics", action="store_true", help="run in the simulated world instead of the abstract setting")
    p.set_defaults(func=run)


def _world_available() -> bool:
    return importlib.util.find_spec("twin.world") is not None


def run(args) -> int:
    mod = importlib.import_module(STUDIES[args.name])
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

"""Monte Carlo sweeps: seeded runs over a grid or sample of scenario fields.

``make_plan`` -> ``run_sweep`` on a backend (``LocalPool`` or ``DaskBackend``) ->
``ResultStore(out).read()`` -> ``report.point_table`` / ``plots.make_plots``.
"""

from .backends import BackendError, BackendStartError, DaskBackend, LocalPool
from .engine import Plan, SweepError, SweepOutcome, check_points, make_plan, run_sweep
from .results import ResultStore, without
from .seeds import run_seed
from .slurm import SlurmError, SlurmOptions, SlurmSubmitError, slurm_job_script

__all__ = [
    "BackendError",
    "BackendStartError",
    "DaskBackend",
    "LocalPool",
    "Plan",
    "ResultStore",
    "SlurmError",
    "SlurmOptions",
    "SlurmSubmitError",
    "SweepError",
    "SweepOutcome",
    "check_points",
    "make_plan",
    "run_seed",
    "run_sweep",
    "slurm_job_script",
    "without",
]

"""``twin sweep`` with ``sweep_fake.fake_run`` as the run function, for tests that need the
CLI's exit codes, messages and signal handling but runs of a chosen length:
``python tests/sweep_cli_fake.py SCENARIO --set sleep_s=30 ... --out DIR``.

The workers find ``sweep_fake`` through ``PYTHONPATH`` (this folder is put there; SLURM
jobs inherit the environment of ``sbatch``)."""

import functools
import os
import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [HERE, os.environ.get("PYTHONPATH")]))
sys.path.insert(0, HERE)

import twin.sweep  # noqa: E402
from sweep_fake import fake_run  # noqa: E402
from twin.cli import main  # noqa: E402

twin.sweep.run_sweep = functools.partial(twin.sweep.run_sweep, run_fn=fake_run)
twin.sweep.check_points = lambda plan: None  # the fake run's overrides (sleep_s) are no scenario fields

if __name__ == "__main__":
    main(["sweep", *sys.argv[1:]])

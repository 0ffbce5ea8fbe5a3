"""Running a study's jobs: in worker processes that die with the study, or in-process."""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Sequence

from twin.lifeline import pool_worker_init


def map_jobs(fn: Callable, jobs: Sequence, workers: int) -> list:
    """``[fn(j) for j in jobs]``, in order; on ``workers`` processes when more than one
    (each exits when the study's process does: ``twin.lifeline.pool_worker_init``)."""
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers, initializer=pool_worker_init, initargs=(os.getpid(),)) as ex:
            return list(ex.map(fn, jobs))
    return [fn(j) for j in jobs]

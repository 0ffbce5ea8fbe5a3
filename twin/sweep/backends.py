"""Where the chunks run: a local process pool (default) or a Dask cluster.

A backend is a context manager with ``workers`` (a size hint for chunking) and
``map(fn, tasks)``, yielding ``(task, result_or_exception)`` as chunks finish. An
exception there means the chunk itself was lost (a worker died); a run's own error is
part of its result. Runs are seeded, so results are the same whatever the backend.

- ``LocalPool(n)``: ``concurrent.futures.ProcessPoolExecutor`` (forkserver), nothing to
  set up. A chunk whose worker dies is retried twice in a new pool, then reported lost.
- ``DaskBackend(workers=n)``: a ``LocalCluster`` of n one-thread worker processes, each
  importing ``WARM_MODULES`` as it starts (Dask's worker ``preload``);
  ``DaskBackend(address=...)``: an existing scheduler; ``DaskBackend(slurm=SlurmOptions)``:
  a ``dask_jobqueue.SLURMCluster`` of ``jobs`` batch jobs, watched by ``slurm.SlurmWatch``
  (``map`` raises ``BackendError`` when no job can finish the sweep). A local scheduler
  binds to ``host`` (127.0.0.1).

``workers`` is the real worker count once the backend is entered (a cluster's size is
known only then). Leaving the backend cancels what is still queued or running.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Iterator

from twin.lifeline import pool_worker_init

# one BLAS/OpenMP thread per worker process: workers are the parallelism
SINGLE_THREAD_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}


# Dask nanny settings of every Dask worker (LocalCluster or SLURM), as
# ``distributed.nanny.pre-spawn-environ``: without Dask's MALLOC_TRIM_THRESHOLD_ (set, it
# turns off glibc's adaptive mmap threshold, so every numpy temporary over 128 KiB is
# mapped and faulted in afresh, and a run took about 15 % more CPU; a run holds about
# 100 MB, which trimming would not shrink)
NANNY_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": None}

# what a worker imports before its first run: the sweep's worker side and what a run imports
WARM_MODULES = ("twin.sweep.runner", "twin.warm")


def _mp_context():
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    if "forkserver" in methods:
        ctx.set_forkserver_preload(["twin.sweep.forkserver_init", *WARM_MODULES])
    return ctx


class LocalPool:
    """A pool of ``workers`` local processes (default: one per CPU)."""

    retries = 2

    def __init__(self, workers: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> "LocalPool":
        return self

    def __exit__(self, *exc: Any) -> None:
        self._close(cancel=exc[0] is not None)

    def _close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=cancel)
            self._pool = None

    def _new_pool(self) -> ProcessPoolExecutor:
        for k, v in SINGLE_THREAD_ENV.items():
            os.environ.setdefault(k, v)
        # each worker dies with the forkserver that forked it, which exits with us: nothing outlives a kill -9
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=_mp_context(), initializer=pool_worker_init,
                                   initargs=(os.getpid(),))

    def map(self, fn: Callable, tasks: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        pending = [(t, 0) for t in tasks]
        while pending:
            self._pool = self._pool or self._new_pool()
            futures = {self._pool.submit(fn, t): (t, tries) for t, tries in pending}
            pending = []
            broken = False
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for fut in done:
                    task, tries = futures.pop(fut)
                    try:
                        yield task, fut.result()
                    except BrokenProcessPool as exc:
                        broken = True
                        if tries < self.retries:
                            pending.append((task, tries + 1))
                        else:
                            yield task, RuntimeError(f"worker process died ({exc})")
                    except Exception as exc:  # noqa: BLE001 - reported as a lost chunk
                        yield task, exc
            if broken:
                self._close()


class BackendError(RuntimeError):
    """The backend cannot go on (its cluster lost the sweep): what finished is kept."""


class BackendStartError(BackendError):
    """The backend cannot start as asked: nothing was run."""


class DaskBackend:
    """Chunks on a Dask cluster: local, at ``address``, or on SLURM."""

    def __init__(self, workers: int | None = None, address: str | None = None,
                 slurm: SlurmOptions | None = None, host: str = "127.0.0.1") -> None:
        if sum(x is not None for x in (address, slurm)) > 1:
            raise ValueError("give at most one of address and slurm")
        self.address, self.slurm, self.host = address, slurm, host
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.cluster = None
        self.client = None
        self.watch = None  # SlurmWatch on SLURM

    def __enter__(self) -> "DaskBackend":
        from .engine import missing_folders, remove_empty

        made = missing_folders(self.slurm.log_directory if self.slurm else None)
        try:
            self._start()
        except BaseException:
            self.__exit__(*sys.exc_info())
            remove_empty(made)
            raise
        return self

    def _start(self) -> None:
        import dask
        from distributed import Client, LocalCluster

        if self.address:
            self.client = Client(self.address)
            n = sum(self.client.nthreads().values())
            self.workers = max(1, n)
        elif self.slurm:
            from .slurm import SlurmWatch, check_partition, make_cluster

            self.slurm = check_partition(self.slurm)
            self.cluster = make_cluster(self.slurm)
            self.watch = SlurmWatch(self.cluster, self.slurm)
            self.cluster.scale(jobs=self.slurm.jobs)
            self.watch.submitted(self.slurm.jobs)
            self.client = Client(self.cluster)
            self.workers = self.slurm.jobs * self.slurm.cores
        else:
            # each worker imports what a run needs as it starts (``twin.warm``, as the local
            # pool's forkserver does), not inside its first run; its nanny reads NANNY_ENVIRON
            # as it is made
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in NANNY_ENVIRON.items()}):
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            host=self.host, dashboard_address=None, preload=list(WARM_MODULES))
            self.client = Client(self.cluster)

    def __exit__(self, *exc: Any) -> None:
        if self.watch is not None:
            self.watch.cancel()  # first, so that no job stays queued even if closing the cluster fails
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def map(self, fn: Callable, tasks: Iterable[Any]) -> Iterator[tuple[Any, Any]]:
        from distributed import as_completed

        tasks = list(tasks)
        futures = self.client.map(fn, tasks, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        # results are gathered in the background: a result lost with its worker is waited
        # for there, while the watch here still sees whether any job can compute it again
        pending = as_completed(futures, with_results=True, raise_errors=False)
        done = 0
        try:
            while not pending.is_empty():
                if not pending.has_ready():
                    if self.watch is not None:
                        self.watch.check(done)  # raises when no job can finish the sweep
                    with pending.thread_condition:
                        pending.thread_condition.wait(timeout=0.2)
                    continue
                fut, result = next(pending)
                task = tasks[index[fut.key]]
                if fut.status == "error":
                    yield task, fut.exception()
                else:
                    yield task, result
                fut.release()
                done += 1
        finally:
            for f in futures:
                f.cancel()

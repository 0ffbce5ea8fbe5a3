"""SLURM through dask-jobqueue, watched so that a sweep never waits on a dead cluster.

``make_cluster`` builds a ``dask_jobqueue.SLURMCluster`` after ``check_partition`` has
fitted the job to the partition (``sinfo``); ``SlurmWatch`` asks ``squeue`` (and
``scontrol``/``sacct`` for ended jobs) every ``poll_s`` seconds and raises ``SlurmError``
for a job that ``sbatch`` refused, that can never start, or that ended while runs remain,
naming the job, its state and the last line of its log. A job lost after some chunk
finished is replaced (``retries`` times at most); one lost before is not (the same cause
would end its replacement too).

We use dask-jobqueue for the job script and the scheduler (the same script a lab's other
Dask tools submit), and only the SLURM client commands for the state of the jobs.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .backends import NANNY_ENVIRON, SINGLE_THREAD_ENV, BackendError, BackendStartError
from .engine import missing_folders, remove_empty

JOB_NAME = "twin-sweep"
DEFAULT_CORES = 4  # workers per job unless the partition's nodes have fewer CPUs

# pending reasons (squeue %r) that no wait clears: the job asks for what the partition,
# account or QOS never gives
NEVER_STARTS = {"PartitionConfig", "PartitionNodeLimit", "PartitionTimeLimit", "BadConstraints",
                "InvalidAccount", "InvalidQOS", "DependencyNeverSatisfied", "AccountNotAllowed"}
_PER_JOB_LIMIT = re.compile(r"^(QOS|Assoc)(Max|Min)\w*PerJob")
ENDED = {"COMPLETED", "FAILED", "CANCELLED", "TIMEOUT", "NODE_FAIL", "PREEMPTED", "OUT_OF_MEMORY",
         "BOOT_FAIL", "DEADLINE", "REVOKED", "SPECIAL_EXIT", "GONE"}
NOT_REPLACED = {"CANCELLED"}  # someone meant it


class SlurmError(BackendError):
    """The cluster stopped the sweep: a job that cannot start, or one lost with runs left."""


class SlurmSubmitError(BackendStartError):
    """The job cannot be submitted as asked (``sinfo``, ``sbatch``): nothing was run."""


@dataclass
class SlurmOptions:
    """``dask_jobqueue.SLURMCluster`` settings: one worker process per core."""

    queue: str | None = None  # partition; None: the cluster's default
    account: str | None = None
    cores: int | None = None  # None: DEFAULT_CORES or fewer if the partition's nodes have fewer
    memory: str = "4GB"  # per job
    walltime: str = "01:00:00"
    jobs: int = 1
    host: str | None = None  # scheduler address; None: dask-jobqueue's choice (the default route's)
    interface: str | None = None
    extra: list[str] = field(default_factory=list)  # more #SBATCH directives
    local_directory: str | None = None
    python: str = sys.executable  # the worker's python, as the nodes see it
    log_directory: str | None = None  # job logs (JOB_NAME-ID.out/.err); the sweep uses DIR/slurm
    retries: int = 3  # lost jobs replaced in all (only after a chunk finished while they lived)
    poll_s: float = 5.0  # seconds between squeue calls

    def cluster_kwargs(self) -> dict[str, Any]:
        cores = self.cores or DEFAULT_CORES
        kw: dict[str, Any] = dict(
            cores=cores,
            processes=cores,
            memory=self.memory,
            walltime=self.walltime,
            queue=self.queue,
            account=self.account,
            job_extra_directives=list(self.extra),
            python=self.python,
            # the nodes' nannies read NANNY_ENVIRON from Dask's environment-variable config
            # (a dict literal, merged into Dask's defaults)
            job_script_prologue=[f"export {k}={v}" for k, v in SINGLE_THREAD_ENV.items()]
            + [f'export DASK_DISTRIBUTED__NANNY__PRE_SPAWN_ENVIRON="{NANNY_ENVIRON!r}"'],
            job_name=JOB_NAME,
            name=JOB_NAME,
            log_directory=self.log_directory,
            # no dashboard; its HTTP server on a free port (not 8787 on every interface)
            scheduler_options={"dashboard": False, "dashboard_address": f"{self.host or ''}:0",
                               **({"host": self.host} if self.host else {})},
        )
        if self.local_directory:
            kw["local_directory"] = self.local_directory
        if self.interface:
            kw["interface"] = self.interface
        return kw


def _command(argv: list[str], timeout_s: float = 60) -> subprocess.CompletedProcess:
    if shutil.which(argv[0]) is None:
        raise SlurmSubmitError(f"--slurm: {argv[0]} not found: run the sweep where the SLURM client commands "
                               "(sbatch, squeue, sinfo) work, e.g. on the cluster's login node")
    try:
        return subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return subprocess.CompletedProcess(argv, 124, "", f"{argv[0]}: no answer within {timeout_s:.0f} s")


def _last_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


def _job_megabytes(memory: str) -> int:
    """``--mem`` in MB as dask-jobqueue writes it (rounded up to whole K, M or G)."""
    from dask.utils import parse_bytes

    text = jobqueue_slurm().slurm_format_bytes_ceil(parse_bytes(memory))
    return -(-int(text[:-1]) * {"K": 1, "M": 2**10, "G": 2**20}[text[-1]] // 2**10)


def check_partition(options: SlurmOptions) -> SlurmOptions:
    """``options`` with ``cores`` set, checked against the partition's nodes (``sinfo``):
    cores and memory per job no more than its largest node has."""
    from dataclasses import replace

    proc = _command(["sinfo", "-h", "-N", "-o", "%P|%c|%m"])
    if proc.returncode:
        raise SlurmSubmitError(f"--slurm: sinfo failed: {_last_line(proc.stderr)}")
    nodes: dict[str, list[tuple[int, int]]] = {}
    default = None
    for line in proc.stdout.splitlines():
        part, cpus, mem = line.strip().split("|")
        if part.endswith("*"):
            part = default = part[:-1]
        nodes.setdefault(part, []).append((int(cpus.rstrip("+")), int(mem.rstrip("+")) if mem.rstrip("+").isdigit() else 0))
    known = ", ".join(sorted(nodes)) or "none"
    part = options.queue or default
    if part is None:
        raise SlurmSubmitError(f"--slurm: the cluster has no default partition: choose one with --slurm-queue "
                               f"(sinfo lists: {known})")
    if part not in nodes:
        raise SlurmSubmitError(f"--slurm-queue {part}: no such partition (sinfo lists: {known})")
    max_cpus = max(c for c, _ in nodes[part])
    max_mem = max(m for _, m in nodes[part])
    cores = options.cores or min(DEFAULT_CORES, max_cpus)
    if cores > max_cpus:
        raise SlurmSubmitError(f"--slurm-cores {cores}: the nodes of partition {part} have at most {max_cpus} CPUs")
    if max_mem and _job_megabytes(options.memory) > max_mem:
        raise SlurmSubmitError(f"--slurm-memory {options.memory} (--mem={_job_megabytes(options.memory)}M): the "
                               f"nodes of partition {part} have at most {max_mem} MB")
    return replace(options, cores=cores)


def jobqueue_slurm():
    """``dask_jobqueue.slurm``, imported without its ``SIGINT`` handler: importing
    ``dask_jobqueue.runner`` sets Ctrl-C to ``sys.exit()``, which would skip our cleanup and exit 0."""
    previous = signal.getsignal(signal.SIGINT)
    import dask_jobqueue.slurm

    if previous is not None and signal.getsignal(signal.SIGINT) is not previous:
        signal.signal(signal.SIGINT, previous)
    return dask_jobqueue.slurm


def make_cluster(options: SlurmOptions):
    """A ``SLURMCluster`` with its scheduler running (no job submitted until it is scaled)."""
    SLURMJob = jobqueue_slurm().SLURMJob
    from distributed.core import Status

    class WatchedJob(SLURMJob):
        """A job that records ``sbatch``'s refusal instead of raising it in a background task."""

        submit_error: str | None = None

        async def start(self):
            try:
                await super().start()
            except RuntimeError as exc:
                self.submit_error = _sbatch_refusal(str(exc))
                self.status = Status.running

        async def close(self):
            await super().close()
            self.status = Status.closed

    return jobqueue_slurm().SLURMCluster(job_cls=WatchedJob, **options.cluster_kwargs())


def _sbatch_refusal(text: str) -> str:
    """sbatch's own error line from dask-jobqueue's RuntimeError text."""
    lines = [l.strip() for l in text.split("stderr:", 1)[-1].splitlines() if l.strip()]
    errors = [l for l in lines if "error" in l.lower()]
    return (errors or lines or [text.strip()])[-1]


def job_script(cluster) -> str:
    """The script of the cluster's next job, exactly as it will be submitted."""
    (name,) = cluster.new_worker_spec()
    job = cluster.job_cls(cluster.scheduler.address, name=name, **cluster._job_kwargs)
    return job.job_script()


@dataclass
class JobState:
    state: str  # SLURM job state, or GONE when no command knows the job any more
    reason: str = ""
    exit_code: str = ""


def job_states(ids: list[str]) -> dict[str, JobState] | None:
    """The state of each job: ``squeue`` for queued, running and recently ended ones,
    ``scontrol`` or ``sacct`` for older ones (``GONE`` when none of them knows it).
    None when ``squeue`` does not answer (the controller busy or restarting): ask again later."""
    proc = _command(["squeue", "-h", "-t", "all", "-u", str(os.getuid()), "-o", "%i|%T|%r"], 30)
    if proc.returncode:
        return None
    states: dict[str, JobState] = {}
    for line in proc.stdout.splitlines():
        jid, state, reason = (line.strip().split("|") + ["", ""])[:3]
        if jid in ids:
            states[jid] = JobState(state.split()[0], "" if reason == "None" else reason)
    for jid in ids:
        if jid not in states or states[jid].state in ENDED:
            states[jid] = _ended_state(jid, states.get(jid))
    return states


def _ended_state(jid: str, seen: JobState | None) -> JobState:
    proc = _command(["scontrol", "-o", "show", "job", jid], 30)
    if proc.returncode == 0 and "JobState=" in proc.stdout:
        fields = dict(f.split("=", 1) for f in proc.stdout.split() if "=" in f)
        reason = fields.get("Reason", "")
        return JobState(fields["JobState"], "" if reason == "None" else reason, fields.get("ExitCode", ""))
    if shutil.which("sacct"):
        proc = _command(["sacct", "-n", "-P", "-X", "-j", jid, "-o", "State,ExitCode,Reason"], 30)
        rows = [r.split("|") for r in proc.stdout.splitlines() if r.strip()] if proc.returncode == 0 else []
        if rows:
            state, code, reason = (rows[-1] + ["", ""])[:3]
            return JobState(state.split()[0], "" if reason == "None" else reason, code)
    return seen or JobState("GONE")


_TELLING = re.compile(r"error|\*\*\*|exception|killed|not found|no such file|denied", re.IGNORECASE)


def log_tail(log_directory: str | None, jid: str) -> str:
    """``PATH: LINE``, the job log's last line that tells an error (else its last line), or ''."""
    if not log_directory:
        return ""
    for suffix in (".err", ".out"):
        path = Path(log_directory) / f"{JOB_NAME}-{jid}{suffix}"
        try:
            lines = [l.strip() for l in path.read_text(errors="replace").splitlines() if l.strip()]
        except OSError:
            continue
        slurmstepd = [l for l in lines if "***" in l]  # "*** JOB 5 ... CANCELLED ... DUE TO TIME LIMIT ***"
        telling = [l for l in lines if _TELLING.search(l)]
        if lines:
            return f"{path}: {(slurmstepd or telling or lines)[-1]}"
    return ""


def describe(jid: str, st: JobState, verdict: str, log_directory: str | None) -> str:
    """One line: the job, its state (reason, exit code), what that means, its log's last line."""
    details = ", ".join(x for x in (st.reason, f"exit code {st.exit_code}" if st.exit_code not in ("", "0:0") else "")
                        if x)
    tail = log_tail(log_directory, jid)
    return (f"SLURM job {jid} {st.state}" + (f" ({details})" if details else "") + f" {verdict}"
            + (f"; its log ends {tail}" if tail else ""))


class SlurmWatch:
    """Checks the cluster's jobs; ``check(done)`` raises ``SlurmError`` when the sweep
    cannot go on (``done``: chunks finished so far)."""

    def __init__(self, cluster, options: SlurmOptions, notify: Callable[[str], None] | None = None) -> None:
        self.cluster, self.options = cluster, options
        self.notify = notify or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.jobs: dict[str, tuple[str, int]] = {}  # job id -> (spec name, chunks done when it started)
        self.ended: set[str] = set()
        self.replaced = 0
        self.last = -float("inf")
        self.pending_said: dict[str, str] = {}
        self.squeue_failed = 0.0  # since when squeue has not answered (0: it answers)

    def job_ids(self) -> list[str]:
        """Every job this sweep submitted (ended ones too)."""
        return list(self.jobs)

    def submitted(self, expect: int, timeout_s: float = 60.0) -> list[str]:
        """Wait until ``sbatch`` answered for ``expect`` new jobs; raise ``SlurmSubmitError``
        if it refused. The new jobs' ids."""
        deadline = time.monotonic() + timeout_s
        before = set(self.jobs)
        while True:
            self._learn(0)
            new = [j for j in self.jobs if j not in before]
            if len(new) >= expect:
                logs = self.options.log_directory
                self.notify(f"SLURM job(s) {', '.join(new)} submitted ({self.options.cores} workers each)"
                            + (f"; logs in {logs}" if logs else ""))
                return new
            if time.monotonic() > deadline:
                raise SlurmSubmitError(f"--slurm: sbatch gave no job id within {timeout_s:.0f} s")
            time.sleep(0.1)

    def _learn(self, done: int) -> None:
        for name, job in list(self.cluster.workers.items()):
            error = getattr(job, "submit_error", None)
            if error:
                raise SlurmSubmitError(f"--slurm: sbatch refused the job: {error}")
            jid = getattr(job, "job_id", None)
            if jid and jid not in self.jobs:
                self.jobs[jid] = (name, done)

    def check(self, done: int) -> None:
        now = time.monotonic()
        if now - self.last < self.options.poll_s:
            return
        self.last = now
        try:
            self._learn(done)
        except SlurmSubmitError as exc:
            raise SlurmError(str(exc)) from None
        live = [j for j in self.jobs if j not in self.ended]
        if not live:
            raise SlurmError("no SLURM job of this sweep is queued or running, with runs left")
        states = job_states(live)
        if states is None:  # the controller busy or failing over: bounded, then an error
            self.squeue_failed = self.squeue_failed or now
            if now - self.squeue_failed > CONTROLLER_WAIT_S:
                raise SlurmError(f"squeue has not answered for {CONTROLLER_WAIT_S:.0f} s: is slurmctld down?")
            if self.squeue_failed == now:
                self.notify("waiting: squeue does not answer; asking again")
            return
        self.squeue_failed = 0.0
        for jid, st in states.items():
            if st.state == "PENDING":
                if st.reason in NEVER_STARTS or _PER_JOB_LIMIT.match(st.reason):
                    raise SlurmError(describe(jid, st, "can never start: ask for less (--slurm-cores, --slurm-memory, "
                                                       "--slurm-walltime, --slurm-extra) or another --slurm-queue",
                                              None))
                if st.reason and self.pending_said.get(jid) != st.reason:
                    self.pending_said[jid] = st.reason
                    self.notify(f"waiting: SLURM job {jid} is pending ({st.reason or 'queued'})")
            elif st.state in ENDED:
                self._lost(jid, st, done)

    def _lost(self, jid: str, st: JobState, done: int) -> None:
        self.ended.add(jid)
        name, done_at_start = self.jobs[jid]
        log = self.options.log_directory
        if st.state in NOT_REPLACED:
            raise SlurmError(describe(jid, st, "with runs left", log))
        if done <= done_at_start:
            raise SlurmError(describe(jid, st, "before any chunk finished on it", log))
        if self.replaced >= self.options.retries:
            raise SlurmError(describe(jid, st, f"with runs left, {self.replaced} job(s) replaced already "
                                               "(--slurm-retries)", log))
        self.replaced += 1
        self.notify(describe(jid, st, f"with runs left: submitting a replacement ({self.replaced} of at most "
                                      f"{self.options.retries})", log))
        # a new name: the lost job's workers may still be known to the scheduler under theirs
        self.cluster.worker_spec.pop(name, None)
        self.cluster.worker_spec[f"{name}-r{self.replaced}"] = self.cluster.new_spec
        self.cluster.scale(jobs=self.options.jobs)  # submits it (and closes the lost one)
        try:
            for new in self.submitted(1):
                self.jobs[new] = (self.jobs[new][0], done)
        except SlurmSubmitError as exc:
            raise SlurmError(str(exc)) from None

    def cancel(self) -> None:
        """``scancel`` every job of ours that may still be queued or running."""
        live = [j for j in self.jobs if j not in self.ended]
        if live and shutil.which("scancel"):
            subprocess.run(["scancel", *live], capture_output=True, timeout=60)


def slurm_job_script(options: SlurmOptions) -> str:
    """The script the first job of a sweep with these options would be: cores fitted to
    the partition (``sinfo``), the scheduler's host as in a run (its port is chosen per run)."""
    options = check_partition(options)
    made = missing_folders(options.log_directory)
    cluster = make_cluster(options)
    try:
        return job_script(cluster)
    finally:
        cluster.close()
        remove_empty(made)


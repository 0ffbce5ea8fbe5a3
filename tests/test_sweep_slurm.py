"""Sweeps on a real single-node SLURM cluster (``slurm_cluster.SlurmCluster``: Debian's
slurm-wlm and munge, started by this module as root): the rows equal the local pool's,
and every way a cluster can lose a sweep ends in a clear error, with no job left queued.

The cases that end by themselves (a walltime expiry, a worker python that does not exist,
a job that can never start, a ``scancel``, Ctrl-C, SIGTERM) run at once as ``twin sweep``
processes (``sweep_cli_fake.py``: the CLI with ``sweep_fake.fake_run``), started when the
module starts; each test waits for its own. A bound on each is derived from SLURM's own
timings plus a generous allowance for a loaded machine: a hang would exceed any bound.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import slurm_cluster
from sweep_fake import fake_run
from test_sweep_backends import DEFAULT, TINY, _malloc_trim_threshold, canon
from test_sweep_cli import twin
from twin.sweep import DaskBackend, LocalPool, ResultStore, SlurmOptions, make_plan, run_sweep
from twin.sweep.slurm import job_script, make_cluster

HERE = Path(__file__).resolve().parent
POLL_S = 1.0  # --slurm-poll of the cases
STARTUP_S = 120.0  # allowance for a job to start and its workers to import, on a busy 2-core machine
TIMELIMIT_CHECK_S = 30  # slurmctld checks time limits every 30 s (PERIODIC_TIMEOUT)
FAKE_SETS = ["battery.capacity_wh=100,200"]
FAKE_RUNS = 4


@pytest.fixture(scope="module")
def slurm(tmp_path_factory):
    """A running private SLURM cluster; ``SLURM_CONF`` points at it meanwhile."""
    reason = slurm_cluster.why_not()
    cluster = None
    if reason is None:
        try:
            cluster = slurm_cluster.SlurmCluster(tmp_path_factory.mktemp("slurm")).start()
        except RuntimeError as exc:
            reason = f"the SLURM test cluster did not start: {exc}"
    if reason:
        if os.environ.get("TWIN_REQUIRE_SLURM"):
            pytest.fail(reason)  # CI installs SLURM: never skip there
        pytest.skip(reason)
    saved = {k: os.environ.get(k) for k in ("SLURM_CONF", "PYTHONPATH")}
    os.environ["SLURM_CONF"] = str(cluster.conf)
    os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(HERE), saved["PYTHONPATH"]]))
    try:
        yield cluster
        assert cluster.queue() == [], "a test left a job queued"
    finally:
        cluster.stop()
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)


class Case:
    """``twin sweep --slurm`` with the fake run in a process; ``action`` (a thread) may
    signal it or cancel its job once a first chunk is recorded."""

    def __init__(self, cluster, out: Path, *args, sleep_s: float = 1.0, action=None) -> None:
        self.cluster, self.out = cluster, out
        self.argv = [sys.executable, str(HERE / "sweep_cli_fake.py"), TINY, *sum((["--set", s] for s in FAKE_SETS), []),
                     "--set", f"sleep_s={sleep_s}", "--runs", str(FAKE_RUNS), "--out", str(out), "--slurm",
                     "--slurm-host", "127.0.0.1", "--slurm-poll", str(POLL_S), "--slurm-cores", "1",
                     "--chunk", "1", "--no-progress", "--no-plots", *args]
        self.start = time.monotonic()
        self.proc = self.popen(self.argv)
        self.err = ""
        if action is not None:
            threading.Thread(target=action, args=(self,), daemon=True).start()

    def popen(self, argv):
        return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "SLURM_CONF": str(self.cluster.conf)},
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))

    def result(self, bound_s: float) -> tuple[int, str, float]:
        """Exit code, stderr and seconds taken; fails if it took more than ``bound_s``."""
        try:
            _, self.err = self.proc.communicate(timeout=max(1.0, bound_s - (time.monotonic() - self.start)))
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
            pytest.fail(f"still running after {bound_s:.0f} s (a hang):\n{err}")
        return self.proc.returncode, self.err, time.monotonic() - self.start

    def job_ids(self) -> list[str]:
        return [j for m in re.finditer(r"SLURM job\(s\) ([\d, ]+) submitted", self.err) for j in m[1].split(", ")]

    def wait_first_chunk(self, timeout_s: float = 2 * STARTUP_S) -> bool:
        store = ResultStore(self.out)
        deadline = time.monotonic() + timeout_s
        while not store.done():
            if time.monotonic() > deadline or self.proc.poll() is not None:
                return False
            time.sleep(0.2)
        return True


def _signal(signum):
    def act(case: Case) -> None:
        if case.wait_first_chunk():
            case.proc.send_signal(signum)
    return act


def running_job(case: Case) -> str | None:
    for line in case.cluster.run("scontrol", "-o", "show", "job").splitlines():
        if f"StdOut={case.out}/slurm/" in line and "JobState=RUNNING" in line:  # this case's job
            return line.split()[0].split("=")[1]
    return None


def _scancel(case: Case) -> None:
    if case.wait_first_chunk() and (jid := running_job(case)):
        case.cluster.run("scancel", jid)


def _crash(case: Case) -> None:
    """Kill every process of the job, as a node that fails would."""
    if case.wait_first_chunk() and (jid := running_job(case)):
        marks = [f"SLURM_JOB_ID={jid}\0".encode(), f"SLURM_CONF={case.cluster.conf}\0".encode()]  # ours only
        for proc in Path("/proc").iterdir():
            try:
                if proc.name.isdigit() and all(m in (proc / "environ").read_bytes() for m in marks):
                    os.kill(int(proc.name), signal.SIGKILL)
            except OSError:
                pass  # gone meanwhile


@pytest.fixture(scope="module")
def cases(slurm, tmp_path_factory):
    root = tmp_path_factory.mktemp("cases")
    started = {
        "walltime": Case(slurm, root / "walltime", "--slurm-walltime", "00:01:00", sleep_s=600),
        "scancel": Case(slurm, root / "scancel", action=_scancel),
        "crash": Case(slurm, root / "crash", action=_crash),
        "sigint": Case(slurm, root / "sigint", sleep_s=3, action=_signal(signal.SIGINT)),
        "sigterm": Case(slurm, root / "sigterm", sleep_s=3, action=_signal(signal.SIGTERM)),
    }
    yield started
    for case in started.values():  # those whose test did not run (-k): SIGTERM cancels their jobs
        if case.proc.poll() is None:
            case.proc.terminate()
            try:
                case.proc.communicate(timeout=STARTUP_S)
            except subprocess.TimeoutExpired:
                case.proc.kill()
                case.proc.communicate()


def assert_no_job_left(cluster, case: Case, timeout_s: float = 30) -> None:
    ids = case.job_ids()
    assert ids, case.err
    deadline = time.monotonic() + timeout_s
    while set(ids) & set(cluster.queue()) and time.monotonic() < deadline:
        time.sleep(0.5)  # a cancelled job is COMPLETING for a moment
    assert not set(ids) & set(cluster.queue()), f"job(s) {ids} still queued"


def one_error(err: str) -> str:
    stopped = [l for l in err.splitlines() if l.startswith("stopped: ")]
    assert len(stopped) == 1, err
    return stopped[0]


def test_slurm_rows_equal_the_local_pools_and_the_printed_script_is_the_submitted_one(slurm, cases, tmp_path):
    # (``cases`` only so that they start first and run meanwhile)
    sets = ["battery.capacity_wh=150,500", "mission.duration_s=1800"]
    plan = make_plan([DEFAULT], sets, 2)
    run_sweep(plan, tmp_path / "pool", LocalPool(1), progress=False)
    logs = tmp_path / "slurm" / "slurm"
    opts = SlurmOptions(cores=2, host="127.0.0.1", log_directory=str(logs), poll_s=POLL_S)
    backend = DaskBackend(slurm=opts)
    submitted = {}

    def grab_script(n_chunk):
        if not submitted:
            (jid,) = backend.watch.job_ids()
            submitted[jid] = slurm.run("scontrol", "write", "batch_script", jid, "-")
            submitted["printed"] = job_script(backend.cluster)  # what --slurm-print-script shows
            submitted["malloc"] = set(backend.client.run(_malloc_trim_threshold).values())

    outcome = run_sweep(plan, tmp_path / "slurm", backend, progress=False, on_chunk=grab_script)
    assert outcome.ran == 4 and outcome.stopped is None and backend.workers == 2
    assert canon(ResultStore(tmp_path / "slurm").read()) == canon(ResultStore(tmp_path / "pool").read())
    (jid,) = backend.watch.job_ids()
    assert sorted(p.name for p in logs.iterdir()) == [f"twin-sweep-{jid}.err", f"twin-sweep-{jid}.out"]
    # the next job's script is this job's, but for the worker's name
    assert submitted[jid].replace("twin-sweep-0", "twin-sweep-1") == submitted["printed"]
    assert f"#SBATCH -e {logs}/twin-sweep-%J.err" in submitted[jid].splitlines()
    assert jid not in slurm.queue()
    # the workers keep glibc's adaptive malloc (Dask's nanny would set a trim threshold)
    assert submitted["malloc"] == {None}


def test_slurm_print_script_fits_the_partition(slurm, tmp_path, capsys):
    assert twin("sweep", DEFAULT, "--out", tmp_path / "x", "--slurm", "--slurm-print-script") == 0
    out = capsys.readouterr().out
    assert f"#SBATCH --cpus-per-task={min(4, slurm_cluster.CPUS)}" in out.splitlines()
    assert f"#SBATCH -o {tmp_path / 'x'}/slurm/twin-sweep-%J.out" in out.splitlines()
    from distributed.utils import get_ip

    assert f"tcp://{get_ip()}:" in out  # the host a real run binds to (no --slurm-host), not a made-up one
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("args, message", [
    (["--slurm-cores", slurm_cluster.CPUS + 1], f"the nodes of partition debug have at most {slurm_cluster.CPUS} CPUs"),
    (["--slurm-queue", "lake"], "--slurm-queue lake: no such partition (sinfo lists: debug)"),
    (["--slurm-memory", "64GB"], "the nodes of partition debug have at most 8000 MB"),
    (["--slurm-walltime", "soon"], "sbatch refused the job: sbatch: error: Invalid --time specification"),
])
def test_slurm_refusals_are_one_line_and_exit_2_before_any_run(slurm, tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    assert twin("sweep", DEFAULT, "--runs", 1, "--out", out, "--slurm", "--slurm-host", "127.0.0.1",
                     "--no-progress", *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and not any("Traceback" in l or "exception" in l for l in err), err
    assert not out.exists() and not any("submitted" in l for l in err)


def test_slurm_walltime_expiry_is_a_clear_error(slurm, cases):
    case = cases["walltime"]
    code, err, _ = case.result(60 + TIMELIMIT_CHECK_S + STARTUP_S + 10 * POLL_S)
    line = one_error(err)
    assert code == 3 and "TIMEOUT" in line and "before any chunk finished" in line, err
    assert "DUE TO TIME LIMIT" in line and f"{case.out}/slurm/twin-sweep-" in line
    assert_no_job_left(slurm, case)


@pytest.mark.parametrize("args, message", [
    (["--slurm-python", "/nonexistent/bin/python"], "FAILED (NonZeroExitCode, exit code 127:0) before any chunk "
                                                    "finished on it; its log ends {out}/slurm/twin-sweep-{jid}.err: "),
    ([f"--slurm-extra=--cpus-per-task={slurm_cluster.CPUS + 1}"], "PENDING (PartitionConfig) can never start"),
])
def test_slurm_a_job_that_cannot_work_is_a_clear_error(slurm, tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    code = twin("sweep", DEFAULT, "--runs", 1, "--out", out, "--slurm", "--slurm-host", "127.0.0.1",
                "--slurm-poll", POLL_S, "--no-progress", *args)
    err = capsys.readouterr().err
    (jid,) = re.findall(r"SLURM job\(s\) (\d+) submitted", err)
    line = one_error(err)
    assert code == 3 and message.format(out=out, jid=jid) in line, err
    if "python" in args[0]:
        assert line.endswith("/nonexistent/bin/python: No such file or directory")
    assert (out / "sweep.json").exists() and "--resume" in err
    assert jid not in slurm.queue()


def test_slurm_scancel_midway_then_resume_gives_every_row_once(slurm, cases, tmp_path):
    case = cases["scancel"]
    code, err, _ = case.result(2 * STARTUP_S + 10 * POLL_S)
    line = one_error(err)
    assert code == 3 and "CANCELLED" in line and "with runs left" in line, err
    assert "--resume" in err
    assert_no_job_left(slurm, case)
    kept = len(ResultStore(case.out).done())
    assert 0 < kept < 2 * FAKE_RUNS

    resumed = case.popen(case.argv + ["--resume"])
    _, err2 = resumed.communicate(timeout=2 * STARTUP_S + 2 * FAKE_RUNS * 2)
    assert resumed.returncode == 0, err2
    assert f"resumed: {kept} run(s) already recorded" in err2
    plan = make_plan([TINY], FAKE_SETS + ["sleep_s=1.0"], FAKE_RUNS)
    run_sweep(plan, tmp_path / "pool", LocalPool(2), run_fn=fake_run, progress=False)
    assert canon(ResultStore(case.out).read()) == canon(ResultStore(tmp_path / "pool").read())


def test_slurm_a_job_lost_after_some_chunks_is_replaced_and_the_sweep_completes(slurm, cases):
    case = cases["crash"]
    code, err, _ = case.result(3 * STARTUP_S + 2 * FAKE_RUNS + 10 * POLL_S)
    assert code == 0, err
    (lost, new) = case.job_ids()
    assert re.search(rf"SLURM job {lost} FAILED .*with runs left: submitting a replacement \(1 of at most 3\)", err)
    assert len(ResultStore(case.out).done()) == 2 * FAKE_RUNS
    assert_no_job_left(slurm, case)


@pytest.mark.parametrize("name, code", [("sigint", 130), ("sigterm", 143)])
def test_slurm_a_signal_cancels_the_job_and_keeps_what_finished(slurm, cases, name, code):
    case = cases[name]
    got, err, _ = case.result(2 * STARTUP_S + 10 * POLL_S)
    assert got == code, err
    assert "interrupted: finish with the same command and --resume" in err
    table = ResultStore(case.out).read()
    assert table is not None and (case.out / "results.parquet").exists()
    assert 0 < table.num_rows < 2 * FAKE_RUNS
    assert_no_job_left(slurm, case)

"""Nothing outlives a twin killed with ``kill -9``: sweep workers, study workers, gpsd."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from proc_tools import alive, descendants, kill_all, wait_for, wait_gone

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "data" / "small.yaml"

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def _kill_and_check(proc: subprocess.Popen, want_children: int, what: str) -> None:
    """Wait for ``want_children`` processes under ``proc``, kill it with SIGKILL and check
    they all exit by themselves."""
    tree = wait_for(lambda: (lambda d: d if len(d) >= want_children else None)(descendants(proc.pid)), 90)
    if tree is None:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"{what} never started {want_children} processes: {err[-2000:]}")
    try:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        left = wait_gone(tree, 20)
        assert not left, f"{what}: still running after kill -9 of the parent: {left}"
    finally:
        kill_all([p for p in tree if alive(p)])


def test_sweep_workers_die_with_a_killed_sweep(tmp_path):
    # a forkserver and 2 workers, busy on real runs, when the sweep is killed
    proc = subprocess.Popen(
        [sys.executable, "-m", "twin", "sweep", str(SMALL), "--set", "mission.duration_s=3600,7200",
         "--runs", "20", "--workers", "2", "--out", str(tmp_path / "out"), "--no-progress", "--no-plots"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    _kill_and_check(proc, 3, "twin sweep")


def test_pool_workers_die_with_their_parent():
    # a fork pool (as the studies use) in a child process that is then killed
    code = textwrap.dedent("""
        import os, time
        from concurrent.futures import ProcessPoolExecutor
        from twin.lifeline import pool_worker_init
        with ProcessPoolExecutor(2, initializer=pool_worker_init, initargs=(os.getpid(),)) as ex:
            list(ex.map(time.sleep, [0.01, 0.01]))
            ex.submit(time.sleep, 600)
            ex.submit(time.sleep, 600)
            time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    _kill_and_check(proc, 2, "a process pool")


@pytest.mark.skipif(shutil.which("gpsd") is None, reason="needs Debian's gpsd")
def test_gpsd_dies_with_a_killed_twin():
    code = textwrap.dedent("""
        import os, time
        from twin.emulators.nmea import Gpsd
        master, slave = os.openpty()
        gpsd = Gpsd([os.ttyname(slave)])
        print(gpsd.proc.pid, flush=True)
        time.sleep(600)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert line.strip().isdigit(), "gpsd did not start"
    # supervisor and gpsd itself (which runs as the gpsd user when started as root)
    _kill_and_check(proc, 2, "gpsd under twin")


@pytest.mark.skipif(shutil.which("gpsd") is None, reason="needs Debian's gpsd")
def test_gpsd_close_stops_it():
    from twin.emulators.nmea import Gpsd

    master, slave = os.openpty()
    try:
        gpsd = Gpsd([os.ttyname(slave)])
        tree = [gpsd.proc.pid, *descendants(gpsd.proc.pid)]
        assert len(tree) == 2
        gpsd.close()
        assert wait_gone(tree, 10) == []
    finally:
        os.close(master)
        os.close(slave)

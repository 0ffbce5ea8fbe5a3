"""A sweep killed midway and resumed equals an uninterrupted one; folders are not mixed."""

import os
import signal
import subprocess
import sys
import time

import pytest

from sweep_fake import fake_run
from test_sweep_backends import DEFAULT, TINY, canon
from twin.sweep import LocalPool, ResultStore, SweepError, make_plan, run_sweep

SETS = ["battery.capacity_wh=200,350,500", "robots[0].speed_mps=1.0,1.5", "mission.duration_s=1800"]
RUNS = 5

DRIVER = f"""
import sys
from twin.sweep import LocalPool, make_plan, run_sweep
plan = make_plan([{DEFAULT!r}], {SETS!r}, {RUNS})
run_sweep(plan, sys.argv[1], LocalPool(2), progress=False, chunk=2)
"""


def test_killed_and_resumed_equals_uninterrupted(tmp_path):
    full, killed = tmp_path / "full", tmp_path / "killed"
    plan = make_plan([DEFAULT], SETS, RUNS)
    run_sweep(plan, full, LocalPool(2), progress=False, chunk=4)
    reference = ResultStore(full).read()
    assert reference.num_rows == 6 * RUNS

    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(killed)], start_new_session=True)
    store = ResultStore(killed)
    deadline = time.monotonic() + 600  # a wait for the first parts, generous for a busy machine
    while len(store.parts()) < 4 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = len(store.done())
    assert 0 < kept < 6 * RUNS, "the kill did not land midway"
    (store.parts_dir / "part-000999.tmp").write_bytes(b"half a file")  # what a kill mid-write leaves

    with pytest.raises(SweepError, match="--resume"):
        run_sweep(plan, killed, LocalPool(2), progress=False)
    outcome = run_sweep(plan, killed, LocalPool(2), progress=False, resume=True, chunk=3)
    assert outcome.skipped == kept and outcome.ran == 6 * RUNS - kept
    assert canon(store.read()) == canon(reference)
    assert canon(ResultStore(killed).read()) == canon(ResultStore(full).read())


def test_resume_refuses_another_plan_and_retries_failures_on_request(tmp_path):
    sets = ["battery.capacity_wh=13,300,500", "robots[0].speed_mps=0.8,1.5"]
    plan = make_plan([TINY], sets, 3)
    first = run_sweep(plan, tmp_path, LocalPool(1), run_fn=fake_run, progress=False)
    assert first.failed == 6
    other = make_plan([TINY], ["battery.capacity_wh=300,400"], 3)
    with pytest.raises(SweepError, match="different sweep"):
        run_sweep(other, tmp_path, LocalPool(1), run_fn=fake_run, progress=False, resume=True)
    again = run_sweep(plan, tmp_path, LocalPool(1), run_fn=fake_run, progress=False, resume=True)
    assert again.ran == 0 and again.skipped == 18
    retried = run_sweep(plan, tmp_path, LocalPool(1), run_fn=fake_run, progress=False, resume=True, retry_failed=True)
    assert retried.ran == 6 and retried.failed == 6
    more = run_sweep(make_plan([TINY], sets, 5), tmp_path, LocalPool(1), run_fn=fake_run, progress=False, resume=True)
    assert more.ran == 12  # more runs per point: only the new ones run
    table = ResultStore(tmp_path).read()
    assert table.num_rows == 30 and len(set(zip(table["point"].to_pylist(), table["run"].to_pylist()))) == 30

"""``twin sweep`` end to end on the real world; a row repeats alone with ``twin run``."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from twin.cli import main
from twin.sweep import ResultStore
from twin.sweep.results import flatten

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = str(ROOT / "scenarios" / "default.yaml")


def twin(*argv) -> int:
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    return exc.value.code


def test_a_typo_fails_before_any_run(tmp_path, capsys):
    assert twin("sweep", DEFAULT, "--set", "battery.capacity_whh=1,2", "--runs", 1, "--out", tmp_path / "x") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "capacity_whh" in err[0] and not (tmp_path / "x").exists()


def _norm(v):
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, (list, tuple)):
        return [_norm(x) for x in v]
    return v


def test_sweep_on_the_world_and_repeat_one_run(tmp_path, capsys):
    out = tmp_path / "sweep"
    code = twin("sweep", DEFAULT, "--set", "battery.capacity_wh=300,500", "--set", "mission.duration_s=2400",
                "--runs", 2, "--out", out, "--workers", 2, "--no-progress")
    assert code == 0, capsys.readouterr().err
    text = capsys.readouterr().out
    assert "success [95%]" in text and len(text.strip().splitlines()) == 4
    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == 4 and set(table.column("status").to_pylist()) == {"ok"}
    assert (out / "summary.csv").exists() and (out / "plots" / "effect_battery.capacity_wh.png").exists()

    row = table.to_pylist()[3]
    assert row["param.battery.capacity_wh"] == 500
    summary_json = tmp_path / "one.json"
    assert twin("run", DEFAULT, "--seed", row["seed"], "--set", "battery.capacity_wh=500",
                "--set", "mission.duration_s=2400", "--summary", summary_json, "--quiet") == 0
    alone = flatten(json.loads(summary_json.read_text()), "summary.")
    for key, value in alone.items():
        if not key.endswith("wall_time_s"):
            assert _norm(row[key]) == _norm(value), key
    # and the row's own repro command is that same command
    assert row["repro"].startswith(f"twin run {DEFAULT} --seed {row['seed']} --set battery.capacity_wh=500")


def test_sigterm_on_a_dask_cluster_keeps_what_finished_and_exits_143(tmp_path):
    """SIGTERM (a CI timeout, a closed login shell) stops the sweep as Ctrl-C does."""
    here = Path(__file__).resolve().parent
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, str(here / "sweep_cli_fake.py"), str(here / "data" / "sweep_tiny.yaml"),
                             "--set", "sleep_s=2", "--runs", "6", "--out", str(out), "--dask", "--workers", "1",
                             "--chunk", "1", "--no-progress", "--no-plots"], stderr=subprocess.PIPE, text=True)
    store = ResultStore(out)
    deadline = time.monotonic() + 300  # against a hang only
    while not store.done() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "interrupted: finish with the same command and --resume" in err
    assert 0 < pq.read_table(out / "results.parquet").num_rows < 6

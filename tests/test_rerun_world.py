"""End to end: a simulated run recorded for Rerun, read back and checked against its summary."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rrd_content import component, content, rows
from twin.record.journal import JournalWriter, read_journal
from twin.record.rerun_names import MAX_LABEL
from twin.record.rerun_recorder import RerunRecorder
from twin.record.replay import replay_journal
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.world import run

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parents[1]
RERUN = Path(sys.executable).with_name("rerun")


def recorded_run(scenario, path: Path, journal: Path | None = None, until_s=None):
    sinks = [RerunRecorder(str(path)), ListSink()]
    if journal is not None:
        sinks.append(JournalWriter(journal, fsync=False))
    tel = Telemetry(sinks)
    summary = run(scenario, telemetry=tel, until_s=until_s)
    tel.close()
    return summary, sinks[1].records


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("world")
    summary, records = recorded_run(load_scenario(DATA / "small.yaml"), tmp / "run.rrd", tmp / "run.jsonl")
    return tmp, summary, records, rows(tmp / "run.rrd")


def test_bearing_rays_battery_and_ellipses_match_the_summary(small):
    _, summary, records, rr_rows = small
    robot = summary["robots"]["boat1"]
    rays = component(rr_rows["local/bearings/boat1"], "strips")
    assert len(rays) == robot["bearings"] > 0 and all(len(r) == 2 for r in rays)
    attempts = component(rr_rows["local/robots/boat1/measurements"], "positions")
    assert len(attempts) == robot["bearings"] + robot["failed_bearings"]
    soc = component(rr_rows["plots/battery/soc/boat1"], "scalars")
    assert soc[-1][0] == pytest.approx(robot["battery_soc_end"], abs=1e-12)
    assert soc[0][0] > soc[-1][0]
    with_cov = {n: t for n, t in summary["tags"].items() if t["cov_m2"] is not None}
    assert with_cov
    for tag, t in with_cov.items():
        outline = np.asarray(component(rr_rows[f"local/tags/{tag}/estimate/ellipse"], "strips")[-1][0], dtype=float)
        assert 2 * np.cov(outline[:-1].T, bias=True) == pytest.approx(np.asarray(t["cov_m2"]), rel=1e-4, abs=1e-2)
        assert outline[:-1].mean(0) == pytest.approx(t["estimate_xy_m"], abs=1e-2)
        sigma = component(rr_rows[f"plots/uncertainty/{tag}"], "scalars")[-1][0]
        assert sigma == pytest.approx(t["uncertainty_m"], rel=1e-9)
        n_estimates = sum(r["kind"] == "estimate" and r["tag"] == tag for r in records)
        assert len(component(rr_rows[f"local/tags/{tag}/estimate"], "positions")) == n_estimates
    poses = sum(r["kind"] == "pose" for r in records)
    assert len(component(rr_rows["local/robots/boat1/estimated"], "positions")) == poses > 10
    assert "local/paths/boat1/route" in rr_rows and "log/boat1" in rr_rows
    summary_text = rr_rows["summary"][0]["TextDocument:text"][0]
    assert "small" in summary_text


def test_every_label_of_a_run_is_short(small):
    *_, rr_rows = small
    labels = [t for rs in rr_rows.values() for r in rs for k, v in r.items() if k.endswith(":labels") and v for t in v]
    assert "boat1" in labels and max(map(len, labels)) <= MAX_LABEL, max(labels, key=len)


def test_same_file_and_seed_same_recording(small, tmp_path):
    tmp, *_ = small
    recorded_run(load_scenario(DATA / "small.yaml"), tmp_path / "again.rrd")
    assert content(tmp / "run.rrd") == content(tmp_path / "again.rrd")
    ids = {RrdReader(p).recordings()[0].recording_id for p in (tmp / "run.rrd", tmp_path / "again.rrd")}
    assert len(ids) == 1
    if RERUN.exists():
        cmp = subprocess.run([str(RERUN), "rrd", "compare", "--unordered", str(tmp / "run.rrd"),
                              str(tmp_path / "again.rrd")], capture_output=True, text=True)
        assert cmp.returncode == 0, cmp.stderr[-2000:]
    other = load_scenario(DATA / "small.yaml", seed=8)
    recorded_run(other, tmp_path / "other.rrd")
    assert content(tmp_path / "other.rrd") != content(tmp / "run.rrd")


def test_replay_of_the_run_journal_gives_the_run_recording(small, tmp_path):
    tmp, _, records, _ = small
    assert len(read_journal(tmp / "run.jsonl")) == len(records)
    replay_journal(tmp / "run.jsonl", rerun=tmp_path / "replay.rrd")
    assert content(tmp_path / "replay.rrd") == content(tmp / "run.rrd")


def test_map_view_of_the_default_lake(tmp_path):
    summary, records = recorded_run(load_scenario(ROOT / "scenarios" / "default.yaml"), tmp_path / "d.rrd", until_s=600)
    rr_rows = rows(tmp_path / "d.rrd")
    lake = np.asarray(rr_rows["map/lake"][0]["GeoLineStrings:line_strings"][0])
    assert lake[0] == pytest.approx([44.9931, -93.0577], abs=1e-9)
    start = next(r for r in records if r["kind"] == "pose")
    lat, lon = component(rr_rows["map/robots/boat1"], "positions")[0][0]
    east = (lon + 93.0577) * 111_320 * math.cos(math.radians(44.9931))
    north = (lat - 44.9931) * 111_132
    assert [east, north] == pytest.approx(start["est_xy_m"], abs=1.0)
    assert len(component(rr_rows["map/tags/carp01/truth"], "positions")) == 1  # a fixed tag: one position
    # known positions read as themselves in the local view: true metres, x east, y north
    assert component(rr_rows["local/tags/carp01/truth"], "positions") == [[[905.0, 585.0]]]
    assert component(rr_rows["local/tags/carp14/truth"], "positions") == [[[1130.0, 480.0]]]
    delivered = component(rr_rows["plots/comms/delivered"], "scalars")
    lost = component(rr_rows.get("plots/comms/lost", []), "scalars")
    assert summary["messages"]["sent"] > 0
    assert (delivered[-1][0] if delivered else 0) == summary["messages"]["delivered"]
    assert (lost[-1][0] if lost else 0) == summary["messages"]["dropped"]


def test_twin_run_cli_writes_recording_and_journal(tmp_path):
    out = subprocess.run([sys.executable, "-m", "twin", "run", str(DATA / "small.yaml"), "--quiet", "--until", "600",
                          "--rerun", str(tmp_path / "cli.rrd"), "--journal", str(tmp_path / "cli.jsonl")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    journal = read_journal(tmp_path / "cli.jsonl")
    assert journal[0]["kind"] == "run_start" and journal[-1]["kind"] == "run_end"
    assert len(component(rows(tmp_path / "cli.rrd")["local/robots/boat1/estimated"], "positions")) == sum(
        r["kind"] == "pose" for r in journal)


def test_a_moving_tag_is_drawn_at_every_motion_step(tmp_path):
    scenario = load_scenario(ROOT / "scenarios" / "default.yaml")
    step_s = next(t for t in scenario.tags if t.name == "carp13").motion.step_s
    summary, records = recorded_run(scenario, tmp_path / "d.rrd", until_s=1200)
    rr_rows = rows(tmp_path / "d.rrd")
    moves = [r for r in records if r["kind"] == "tag"]
    assert {r["tag"] for r in moves} == {"carp13"}  # the only moving tag
    last_tick = max(r["t_s"] for r in records if r["kind"] == "pose")
    assert [r["t_s"] for r in moves] == [k * step_s for k in range(1, int(last_tick // step_s) + 1)]
    for entity in ("local/tags/carp13/truth", "map/tags/carp13/truth"):
        truth = component(rr_rows[entity], "positions")
        assert len(truth) == 1 + len(moves) > 10  # the start, then every motion step
    truth = np.asarray([p[0] for p in component(rr_rows["local/tags/carp13/truth"], "positions")])
    assert truth[0] == pytest.approx([330.0, 300.0])
    assert truth[1:] == pytest.approx(np.asarray([r["true_xy_m"] for r in moves]), abs=1e-3)
    assert np.ptp(truth, axis=0).max() > 1.0  # it did move
    end = np.asarray(summary["tags"]["carp13"]["true_xy_end_m"])  # the fish's position at the end
    assert np.hypot(*(truth[-1] - end)) <= 0.03 * 4 * step_s  # within a step's walk
    track = component(rr_rows["local/tags/carp13/truth/track"], "strips")
    assert len(track) == len(moves) and track[-1][0][1] == pytest.approx(truth[-1], abs=1e-3)

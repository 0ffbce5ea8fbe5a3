"""The Rerun recording of a run, read back with the SDK, against synthetic telemetry."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rrd_content import component, content, rows
from synthetic_telemetry import synthetic_run
from twin.record.journal import JournalWriter, dumps
from twin.record.rerun_estimates import ellipse_outline
from twin.record.rerun_names import MAX_LABEL
from twin.record.rerun_recorder import RerunRecorder, recording_id_for
from twin.record.replay import replay_journal

RERUN = Path(sys.executable).with_name("rerun")


def record(records, path, **kw) -> Path:
    rec = RerunRecorder(str(path), **kw)
    for r in records:
        rec.write(r)
    rec.close()
    return Path(path)


@pytest.fixture(scope="module")
def run_records():
    return synthetic_run(1800.0, seed=3)


@pytest.fixture(scope="module")
def recorded(run_records, tmp_path_factory):
    path = record(run_records, tmp_path_factory.mktemp("rrd") / "run.rrd")
    return path, rows(path), run_records[-1]["summary"]


def test_one_recording_with_a_deterministic_id_and_a_blueprint(recorded):
    path, _, _ = recorded
    reader = RrdReader(path)
    (store,) = reader.recordings()
    assert store.application_id == "twin"
    assert store.recording_id == recording_id_for("synthetic", 3)
    assert recording_id_for("synthetic", 3) != recording_id_for("synthetic", 4)
    assert len(reader.blueprints()) == 1


def test_as_many_bearing_rays_as_bearings_and_the_used_one_wide(recorded, run_records):
    _, rr_rows, summary = recorded
    strips = component(rr_rows["local/bearings/boat1"], "strips")
    radii = component(rr_rows["local/bearings/boat1"], "radii")
    assert len(strips) == summary["robots"]["boat1"]["bearings"] > 5
    good = [r for r in run_records if r["kind"] == "bearing" and r["ok"]]
    for rays, widths, b in zip(strips, radii, good):
        assert len(rays) == 2  # z and z + pi
        (x0, y0), (x1, y1) = rays[0]
        assert (x0, y0) == pytest.approx(b["sensor_xy_m"], abs=1e-3)
        assert math.atan2(y1 - y0, x1 - x0) == pytest.approx(math.remainder(b["z_rad"], 2 * math.pi), abs=1e-5)
        (u0, v0), (u1, v1) = rays[1]
        assert math.cos(math.atan2(v1 - v0, u1 - u0) - b["z_rad"]) == pytest.approx(-1.0, abs=1e-9)
        used_twin = abs(math.remainder(b["used_rad"] - b["z_twin_rad"], 2 * math.pi)) < 1e-9
        wide, thin = (widths[1], widths[0]) if used_twin else (widths[0], widths[1])
        assert abs(wide) > abs(thin)  # ui-point radii are negative: compare sizes
    # every attempt, good or failed, is a measurement location
    assert len(component(rr_rows["local/robots/boat1/measurements"], "positions")) == sum(
        r["kind"] == "bearing" for r in run_records)


def test_battery_series_ends_at_the_summary_state_of_charge(recorded):
    _, rr_rows, summary = recorded
    soc = component(rr_rows["plots/battery/soc/boat1"], "scalars")
    assert len(soc) >= 180
    assert soc[-1][0] == pytest.approx(summary["robots"]["boat1"]["battery_soc_end"])
    assert all(a[0] >= b[0] for a, b in zip(soc, soc[1:]))
    assert len(component(rr_rows["plots/battery/voltage_v/boat1"], "scalars")) == 180


def test_estimate_ellipses_match_the_summary_covariances(recorded):
    _, rr_rows, summary = recorded
    for tag, t in summary["tags"].items():
        outline = np.asarray(component(rr_rows[f"local/tags/{tag}/estimate/ellipse"], "strips")[-1][0])
        pts = outline[:-1]  # closed outline: the last point repeats the first
        assert pts.mean(0) == pytest.approx(t["estimate_xy_m"], abs=1e-3)
        # points evenly spaced in angle on the 1-sigma ellipse: their covariance is cov / 2
        cov = 2 * np.cov(pts.T, bias=True)
        assert cov == pytest.approx(np.asarray(t["cov_m2"]), rel=1e-4, abs=1e-3)
        sigma = component(rr_rows[f"plots/uncertainty/{tag}"], "scalars")[-1][0]
        assert sigma == pytest.approx(math.sqrt(np.linalg.eigvalsh(t["cov_m2"])[-1]))
        mean = component(rr_rows[f"local/tags/{tag}/estimate"], "positions")[-1][0]
        assert mean == pytest.approx(t["estimate_xy_m"], abs=1e-3)


def test_ellipse_outline_is_rotated_along_the_covariance():
    cov = np.array([[9.0, 4.0], [4.0, 4.0]])
    out = ellipse_outline([1.0, 2.0], cov, n=400)
    d = out[:-1] - [1.0, 2.0]
    # every point on the 1-sigma ellipse has Mahalanobis distance 1
    assert np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d) == pytest.approx(np.ones(400))
    w, v = np.linalg.eigh(cov)
    far = d[np.argmax(np.hypot(*d.T))]
    assert abs(far @ v[:, 1]) / np.linalg.norm(far) == pytest.approx(1.0, abs=1e-3)


def test_map_view_in_lat_lon_about_the_origin(recorded):
    _, rr_rows, _ = recorded
    ll = np.asarray(rr_rows["map/lake"][0]["GeoLineStrings:line_strings"][0])
    assert ll[0] == pytest.approx([44.99, -93.05], abs=1e-9)  # local (0, 0) is the origin
    assert ll[:, 0].max() - 44.99 == pytest.approx(300 / 111_132, rel=0.01)  # 300 m north
    track = component(rr_rows["map/robots/boat1/track"], "line_strings")
    assert len(track) > 100
    assert "map/tags/a/truth" in rr_rows and "map/tags/a/estimate/ellipse" in rr_rows


def test_local_view_content(recorded, run_records):
    _, rr_rows, _ = recorded
    n_poses = sum(r["kind"] == "pose" for r in run_records)
    for name in ("true", "estimated"):
        assert len(component(rr_rows[f"local/robots/boat1/{name}"], "positions")) == n_poses
    gps = component(rr_rows["local/robots/boat1/gps_error"], "strips")
    pose = next(r for r in run_records if r["kind"] == "pose")
    assert np.asarray(gps[0][0]) == pytest.approx(np.array([pose["true_xy_m"], pose["est_xy_m"]]), abs=1e-3)
    # true metres: no transform flips or scales the data (north up is the view's setup)
    assert not any(k.startswith("Transform3D") for rows_ in rr_rows.values() for r in rows_ for k in r)
    assert component(rr_rows["local/tags/a/truth"], "positions") == [[[300.0, 150.0]]]
    assert component(rr_rows["local/robots/boat1/home"] + [dict(r, static=False) for r in rr_rows["local/robots/boat1/home"]],
                     "positions")[0] == [[20.0, 20.0]]
    for entity in ("local/lake", "local/lake/islands", "local/tags/a/truth", "local/robots/boat1/home",
                   "local/paths/boat1/lanes", "local/circles/boat1/a/local_search", "local/robots/boat1/plan",
                   "local/robots/boat1/plan/next", "local/detections/boat1", "local/robots/boat1/track/true"):
        assert entity in rr_rows, entity
    # the link is drawn while up and empty while down
    link = component(rr_rows["local/comms/boat1-base"], "strips")
    assert any(s == [] for s in link) and sum(len(s) == 1 for s in link) > 100


def test_sweep_plots_rssi_against_servo_angle(recorded, run_records):
    _, rr_rows, _ = recorded
    first = [r for r in run_records if r["kind"] == "sample" and r["sweep_id"] == 1]
    heard = np.array([(math.degrees(r["servo_rad"]), r["rssi_dbm"]) for r in first if r["rssi_dbm"] is not None])
    samples = component(rr_rows["sweep/boat1/samples"], "positions")
    assert np.asarray(samples[0]) == pytest.approx(heard, abs=1e-3)  # (servo deg, dBm), true values
    bearings = [r for r in run_records if r["kind"] == "bearing"]
    assert len(samples) == len(bearings)  # one sweep a bearing attempt
    # the fit: a curve over the sweep's servo range, through the samples (cos 2 theta + noise)
    fit = np.asarray(component(rr_rows["sweep/boat1/fit"], "strips")[0][0])
    assert fit[0, 0] == pytest.approx(heard[0, 0]) and fit[-1, 0] == pytest.approx(heard[-1, 0])
    assert np.interp(heard[:, 0], fit[:, 0], fit[:, 1]) == pytest.approx(heard[:, 1], abs=4.0)
    # both candidates at the servo angles of z and z + pi; the chosen peak on the used one
    b = bearings[0]
    assert b["ok"]
    offset = first[0]["bearing_world_rad"] - first[0]["servo_rad"]
    lines = component(rr_rows["sweep/boat1/candidates"], "strips")[0]
    labels = component(rr_rows["sweep/boat1/candidates"], "labels")[0]
    servo = [math.degrees(r["servo_rad"]) for r in first]
    assert len(lines) == 2 and sorted(labels) == ["z", "z+pi"]
    for ((s0, _), (s1, _)), text in zip(lines, labels):
        assert s0 == s1 and min(servo) <= s0 <= max(servo)  # a vertical line inside the sweep
        z = b["z_rad"] if text == "z" else b["z_twin_rad"]
        assert math.cos(math.radians(s0) + offset - z) == pytest.approx(1.0)  # at that bearing's servo angle
    peak = component(rr_rows["sweep/boat1/peak"], "positions")[0][0]
    used = math.degrees(b["used_rad"] - offset)
    assert math.cos(math.radians(peak[0] - used)) == pytest.approx(1.0)
    assert heard[:, 1].min() < peak[1] < heard[:, 1].max() + 3
    rssi = component(rr_rows["plots/rssi/boat1"], "scalars")
    assert len(rssi) == sum(r["kind"] == "sample" and r["rssi_dbm"] is not None for r in run_records)


def test_messages_and_log(recorded, run_records):
    _, rr_rows, _ = recorded
    msgs = [r for r in run_records if r["kind"] == "message"]
    delivered = component(rr_rows["plots/comms/delivered"], "scalars")
    lost = component(rr_rows["plots/comms/lost"], "scalars")
    assert delivered[-1][0] == sum(m["delivered"] for m in msgs)
    assert lost[-1][0] == sum(not m["delivered"] for m in msgs)
    texts = component(rr_rows["log/boat1"], "text")
    levels = component(rr_rows["log/boat1"], "level")
    assert any("return home" in t[0] for t in texts)
    assert any("bearing on" in t[0] and "failed" in t[0] and lv[0] == "WARN" for t, lv in zip(texts, levels))
    assert any("heard" in t[0] for t in texts) and any("next (" in t[0] for t in texts)
    run_log = [t[0] for t in component(rr_rows["log/run"], "text")]
    assert any("link boat1-base down" in t for t in run_log)
    summary = rr_rows["summary"][0]["TextDocument:text"][0]
    assert "synthetic" in summary and "boat1" in summary


def test_same_records_same_content(run_records, tmp_path):
    a = record(run_records, tmp_path / "a.rrd")
    b = record(run_records, tmp_path / "b.rrd", max_pending=1000)  # other batching, same rows
    assert content(a) == content(b)
    c = record(synthetic_run(1800.0, seed=4), tmp_path / "c.rrd")
    assert content(a) != content(c)
    if RERUN.exists():
        twin = record(run_records, tmp_path / "a2.rrd")
        assert subprocess.run([str(RERUN), "rrd", "compare", "--unordered", str(a), str(twin)],
                              capture_output=True).returncode == 0


def test_wall_clock_timeline_only_on_hardware_records(tmp_path):
    records = synthetic_run(300.0, wall_time0=1.7e9)
    path = record(records, tmp_path / "hw.rrd")
    temporal = [ch for ch in RrdReader(path).stream() if not ch.is_static]
    assert temporal and all(set(ch.timeline_names) == {"sim_time", "wall_time"} for ch in temporal)
    est = rows(path)["local/robots/boat1/estimated"]
    row = next(r for r in est if not r["static"])
    assert row["wall_time"] - row["sim_time"] == pytest.approx(1.7e9, abs=1e-3)
    sim = record(synthetic_run(300.0), tmp_path / "sim.rrd")
    assert all(ch.timeline_names in (["sim_time"], []) for ch in RrdReader(sim).stream())
    # wall-clock data aside, the two recordings hold the same content
    assert content(path) == content(sim)


def test_parallel_runs_never_mix(tmp_path):
    one, two = synthetic_run(300.0, seed=1), synthetic_run(300.0, seed=2, two_robots=True)
    ra, rb = RerunRecorder(str(tmp_path / "1.rrd"), max_pending=50), RerunRecorder(str(tmp_path / "2.rrd"), max_pending=70)
    for i in range(max(len(one), len(two))):  # interleaved, as two runs in two threads
        if i < len(one):
            ra.write(one[i])
        if i < len(two):
            rb.write(two[i])
    ra.close()
    rb.close()
    assert content(tmp_path / "1.rrd") == content(record(one, tmp_path / "1b.rrd"))
    assert "local/robots/boat2/estimated" not in rows(tmp_path / "1.rrd")
    assert "local/robots/boat2/estimated" in rows(tmp_path / "2.rrd")
    ids = {RrdReader(tmp_path / f).recordings()[0].recording_id for f in ("1.rrd", "2.rrd")}
    assert len(ids) == 2


def test_replay_of_a_journal_is_the_recording_of_the_run(run_records, tmp_path):
    journal = tmp_path / "run.jsonl"
    sink = JournalWriter(journal, fsync=False)
    for r in run_records:
        sink.write(r)
    sink.close()
    n = replay_journal(journal, rerun=tmp_path / "replay.rrd")
    assert n == len(run_records)
    live = record(run_records, tmp_path / "live.rrd")
    assert content(tmp_path / "replay.rrd") == content(live)
    store = RrdReader(tmp_path / "replay.rrd").recordings()[0]
    assert store.recording_id == recording_id_for("synthetic", 3, "/replay")
    # a crash mid-write: the torn record is skipped, everything before it is replayed
    torn = tmp_path / "torn.jsonl"
    torn.write_text(journal.read_text() + dumps(run_records[5])[:20])
    assert replay_journal(torn, rerun=tmp_path / "torn.rrd") == len(run_records)


def test_streaming_batches_give_the_same_content(tmp_path):
    records = synthetic_run(400.0)
    streamed = record(records, tmp_path / "s.rrd", flush_interval_s=0.0)  # a batch per record
    assert content(streamed) == content(record(records, tmp_path / "b.rrd"))


def test_twin_replay_cli(run_records, tmp_path, capsys):
    from twin.cli import build_parser

    journal = tmp_path / "field.jsonl"
    journal.write_text("".join(dumps(r) + "\n" for r in run_records[:400]))
    args = build_parser().parse_args(["replay", str(journal)])
    assert args.func(args) == 0
    assert (tmp_path / "field.rrd").exists()
    assert "replayed 400 records" in capsys.readouterr().out
    args = build_parser().parse_args(["replay", str(tmp_path / "missing.jsonl"), "--rerun", str(tmp_path / "x.rrd")])
    assert args.func(args) == 2


def test_no_rerun_flag_no_rerun_import():
    code = ("import sys; from twin.cli import build_parser; a = build_parser().parse_args(['run']);"
            "from twin.record.attach import make_sink; assert make_sink(a) is None; print('rerun' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=Path(__file__).parents[1])
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


@pytest.mark.skipif(not RERUN.exists(), reason="no rerun executable")
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_connect_streams_the_same_content_to_a_viewer_server(tmp_path):
    import socket
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    saved = tmp_path / "viewer.rrd"
    # its own process group: `rerun` is a wrapper that starts the real server as a child
    server = subprocess.Popen([str(RERUN), "--save", str(saved), "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 20
        while True:  # wait for the server to listen
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "rerun --save did not start"
                time.sleep(0.1)
        records = synthetic_run(600.0)
        rec = RerunRecorder(connect=f"rerun+http://127.0.0.1:{port}/proxy", flush_interval_s=0.05)
        assert rec.streaming
        for r in records:
            rec.write(r)
        rec.close()
        direct = content(record(records, tmp_path / "direct.rrd"))
        while time.monotonic() < deadline:  # the server writes as data arrives
            if saved.exists() and saved.stat().st_size > 0:
                try:
                    if content(saved) == direct:
                        break
                except Exception:  # a half-written last message
                    pass
            time.sleep(0.2)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    assert content(saved) == direct


def test_a_journal_of_two_runs_replays_as_two_recordings(tmp_path):
    one, two = synthetic_run(300.0, seed=1), synthetic_run(200.0, seed=2, two_robots=True)
    journal = tmp_path / "two.jsonl"
    for run in (one, two):  # two `twin run --journal` into the same file append
        sink = JournalWriter(journal, fsync=False)
        for r in run:
            sink.write(r)
        sink.close()
    assert replay_journal(journal, rerun=tmp_path / "out.rrd") == len(one) + len(two)
    assert content(tmp_path / "out.rrd") == content(record(one, tmp_path / "one.rrd"))
    assert content(tmp_path / "out-2.rrd") == content(record(two, tmp_path / "two.rrd"))
    ids = {RrdReader(tmp_path / f).recordings()[0].recording_id for f in ("out.rrd", "out-2.rrd")}
    assert len(ids) == 2


def test_every_label_is_short(recorded):
    _, rr_rows, _ = recorded
    labels = [text for rows_ in rr_rows.values() for r in rows_ for k, v in r.items()
              if k.endswith(":labels") and v for text in v]
    assert labels and any(t == "boat1" for t in labels)
    assert max(map(len, labels)) <= MAX_LABEL, max(labels, key=len)
    texts = [t[0] for t in component(rr_rows["log/boat1"], "text")]
    assert any(len(t) > MAX_LABEL for t in texts)  # long texts are in the log instead


def test_north_up_and_plot_axes_are_view_setup(recorded):
    """The local view and the sweep put +x right and +y up (ViewCoordinates RUB) with
    rulers: the view's setup, read back from the recording's blueprint."""
    path, _, _ = recorded
    (store,) = RrdReader(path).blueprints()
    bp = rows(path, store=store)
    views = {r["ViewBlueprint:display_name"][0]: entity for entity, rs in bp.items() for r in rs
             if r.get("ViewBlueprint:class_identifier") == ["2D"]}
    assert len(views) == 2
    for view, frame, names in ((views["Local: east, north (m)"], "tf#/local", ["east (m)", "north (m)"]),
                               (views["Last sweep: RSSI vs servo angle"], "tf#/sweep", ["servo (deg)", "RSSI (dBm)"])):
        info = bp[f"{view}/SpatialInformation"][-1]
        assert info["SpatialInformation:axes"] == [[3, 1, 6]]  # Right, Up, Back
        assert info["SpatialInformation:target_frame"] == [frame]
        rulers = bp[f"{view}/Rulers"][-1]
        assert rulers["Rulers:visible"] == [True]
        assert [rulers["Rulers:name_x"][0], rulers["Rulers:name_y"][0]] == names

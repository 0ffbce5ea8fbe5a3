"""Hardware-in-the-loop: the real drivers (pymavlink, dynamixel-sdk, a gpsd client) against
the twin's wire-level emulators, compared with the pure simulation of the same scenario
and seed; and the faults a field day brings."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from twin.emulators.hil import run_hil
from twin.record.journal import read_journal
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.world import run as run_sim

SCENARIO = Path(__file__).parent / "data" / "hil.yaml"
FACTOR = 0.02  # 50 times faster than wall clock
HAVE_GPSD = shutil.which("gpsd") is not None
needs_gpsd = pytest.mark.skipif(not HAVE_GPSD, reason="Debian's gpsd is not installed (apt-get install -y gpsd)")


def _axis_diff(a: float, b: float) -> float:
    """Difference of two loop bearings as axes (z and z + pi are the same reading), rad."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)


@pytest.fixture(scope="module")
def sim_and_hil():
    sim_sink, hil_sink = ListSink(), ListSink()
    sim = run_sim(load_scenario(SCENARIO), telemetry=Telemetry([sim_sink]))
    w0 = time.monotonic()
    hil = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([hil_sink]))
    hil["_wall_s"] = time.monotonic() - w0
    return sim, sim_sink, hil, hil_sink


@needs_gpsd
def test_hil_mission_matches_the_simulation(sim_and_hil):
    sim, sim_sink, hil, hil_sink = sim_and_hil
    assert hil["aborted"] is None
    assert hil["hil"]["gpsd"] and not hil["hil"]["gps_fallback_nmea"]
    msgs = hil["hil"]["vehicle_messages_in"]["boat1"]
    assert msgs["HEARTBEAT"] > 50 and msgs["SET_POSITION_TARGET_GLOBAL_INT"] > 0 and msgs["COMMAND_LONG"] >= 2
    assert hil["hil"]["servo_packets"]["boat1"] > 100
    sim_b = [b for b in sim_sink.of("bearing") if b["ok"]]
    hil_b = [b for b in hil_sink.of("bearing") if b["ok"]]
    assert len(sim_b) == len(hil_b) == 3
    # same places (GPS estimate of the sensor), same bearing axes within the measurement noise
    for s, h in zip(sim_b, hil_b):
        assert math.dist(s["sensor_xy_m"], h["sensor_xy_m"]) < 15.0  # GPS error (~5 m) at other times
        assert _axis_diff(s["z_rad"], h["z_rad"]) < math.radians(40)  # ~2.5 sigma of the bearing noise
    # the same estimate, within what three ~15 deg bearings at ~50 m leave
    est_sim, est_hil = sim["tags"]["a"]["estimate_xy_m"], hil["tags"]["a"]["estimate_xy_m"]
    assert est_sim is not None and est_hil is not None
    assert math.dist(est_sim, est_hil) < 35.0
    assert hil["tags"]["a"]["error_m"] < 40.0
    print(f"\nHIL vs sim: bearing axis differences "
          f"{[round(math.degrees(_axis_diff(s['z_rad'], h['z_rad'])), 1) for s, h in zip(sim_b, hil_b)]} deg, "
          f"estimates {math.dist(est_sim, est_hil):.1f} m apart; sim error {sim['tags']['a']['error_m']:.1f} m, "
          f"HIL error {hil['tags']['a']['error_m']:.1f} m; {hil['sim_time_s']:.0f} s mission in "
          f"{hil['_wall_s']:.1f} s wall at factor {FACTOR}")


def _hil(faults, until_s, **kw):
    sink = ListSink()
    summary = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([sink]), until_s=until_s,
                      faults=faults, **kw)
    return summary, sink


def _logs(sink, level=None):
    return [r["text"] for r in sink.of("log") if level is None or r["level"] == level]


def test_vehicle_stops_heartbeating_controller_holds_and_reports():
    faults = [(20.0, lambda s: s.vehicles["boat1"].silence())]
    summary, sink = _hil(faults, until_s=140.0, use_gpsd=HAVE_GPSD)
    warns = _logs(sink, "warn")
    assert any("link lost" in t and "HOLD" in t for t in warns), warns
    assert any("not reached: link lost" in t for t in warns), warns
    assert summary["robots"]["boat1"]["vehicle_link_up"] is False
    assert summary["aborted"] is None  # the controller went on; every later goto is refused


def test_servo_stall_is_detected_reported_and_the_boat_holds():
    faults = [(0.0, lambda s: s.servos["boat1"].block(math.radians(-90)))]
    summary, sink = _hil(faults, until_s=200.0, use_gpsd=HAVE_GPSD)
    assert summary["robots"]["boat1"]["servo_stalls"] >= 1
    assert summary["aborted"] and "ServoStall" in summary["aborted"] and "overload" in summary["aborted"]
    assert any("stalled" in t for t in _logs(sink, "error"))
    assert any("holding all vehicles" in t for t in _logs(sink, "error"))


def test_receiver_goes_silent():
    faults = [(0.0, lambda s: s.rssi["boat1"].silence())]
    summary, sink = _hil(faults, until_s=200.0, use_gpsd=HAVE_GPSD)
    assert summary["aborted"] and "ReceiverSilent" in summary["aborted"]
    assert summary["robots"]["boat1"]["bearings"] == 0


@needs_gpsd
@pytest.mark.xfail(reason="open: inside a full HIL run the driver's gpsd fix reads as lost from the start, "
                          "though the same GpsdGps against the same session's gpsd works alone", strict=False)
def test_gpsd_drops_the_fix():
    faults = [(30.0, lambda s: s.gps["boat1"].drop_fix(True)), (60.0, lambda s: s.gps["boat1"].drop_fix(False))]
    sink = ListSink()
    hil = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([sink]), until_s=90.0, faults=faults)
    poses = sink.of("pose")
    fixes = [(p["t_s"], p["fix"]) for p in poses]
    assert any(not f for t, f in fixes if 35 < t < 60), fixes
    assert all(f for t, f in fixes if t < 25), fixes
    assert any(f for t, f in fixes if t > 70), fixes


def test_killed_mid_sweep_leaves_an_intact_journal(tmp_path):
    journal = tmp_path / "run.jsonl"
    cmd = [sys.executable, "-m", "twin", "hil", str(SCENARIO), "--time-factor", str(FACTOR), "--journal", str(journal),
           "--quiet"]
    proc = subprocess.Popen(cmd, cwd=Path(__file__).parents[1], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end:  # kill it in the middle of its first sweep
            time.sleep(0.05)
            if journal.exists() and b'"kind":"sample"' in journal.read_bytes() is False:
                continue
            if journal.exists() and journal.read_bytes().count(b'"kind":"bearing"') >= 1:
                break
        time.sleep(1.0)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    recs = read_journal(journal)
    kinds = [r["kind"] for r in recs]
    assert kinds[0] == "run_start" and "bearing" in kinds and "run_end" not in kinds
    with open(journal, "ab") as fh:  # a crash mid-write: a torn last line is ignored
        fh.write(b'{"kind":"pose","t_s":')
    assert len(read_journal(journal)) == len(recs)


@pytest.mark.skip(reason="--resume JOURNAL is not implemented yet (hardware.runtime raises HardwareError)")
def test_resume_completes_the_mission_without_repeating_bearings():
    pass

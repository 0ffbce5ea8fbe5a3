"""``twin hil --vehicle sitl``: ArduPilot's real Rover SITL drives the boat; the twin's
servo, GPS and receiver emulators follow it where SIMSTATE says it is, so the bearing
the drivers take is the one the world gives there."""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

from hardware.sitl import sitl_binary, sitl_dir
from twin.emulators.hil import run_hil
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario

FACTOR = 0.05  # SITL at 20 times real time
SCENARIO = Path(__file__).parent / "data" / "hil_sitl.yaml"

pytestmark = pytest.mark.skipif(sitl_binary() is None,
                                reason=f"ArduPilot SITL not found at {sitl_dir() / 'ardurover'} (set TWIN_SITL_DIR)")


def test_sitl_hil_the_emulators_follow_ardupilots_boat():
    sink = ListSink()
    pids = []
    summary = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([sink]), vehicle="sitl",
                      inspect=lambda s: pids.extend(v.pid for v in s.vehicles.values()))
    assert summary["aborted"] is None and summary["hil"]["vehicle"] == "sitl"
    r = summary["robots"]["boat1"]
    assert summary["hil"]["vehicle_messages_in"]["boat1"]["SIMSTATE"] > 100
    assert r["autopilot"]["end"] == {"mode": "HOLD", "armed": False, "link_up": True}
    assert r["autopilot"]["signing"] == {"signed": True, "forged": 0, "unsigned": 0}  # the rig's key, provisioned
    assert r["autopilot"]["params"]["FS_GCS_ENABLE"]["value"] == 1.0  # lake.parm
    # where ArduPilot's EKF says the boat is (GLOBAL_POSITION_INT) vs where its simulator has it (SIMSTATE)
    poses = [p for p in sink.of("pose") if p["est_xy_m"] and p["true_xy_m"]]
    assert len(poses) >= 5 and max(math.dist(p["est_xy_m"], p["true_xy_m"]) for p in poses) < 3.0
    assert r["distance_m"] > 8.0  # it drove to the waypoint (10 m east)
    assert summary["tags"]["a"]["detected"]
    b = sink.of("bearing")
    ok = [x for x in b if x["ok"]]  # two sweeps at the waypoint: a fit may fail (1 in 15 over the wire)
    assert len(b) == 2 and ok, [(x["ok"], x["reason"], x["n_samples"]) for x in b]
    sx, sy = ok[0]["sensor_xy_m"]
    assert math.dist((sx, sy), (110, 80)) <= 3.0 + 2.0  # the arrival radius, and the GPS error
    tag = summary["tags"]["a"]["true_xy_m"]
    true_z = math.atan2(tag[1] - sy, tag[0] - sx)
    axis = abs(math.remainder(ok[0]["z_rad"] - true_z, math.pi))  # z or z + pi
    assert axis < math.radians(45)  # the world's antenna at SITL's place: a real bearing, sigma ~15 deg
    for pid in pids:  # SITL stopped by its PID
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)

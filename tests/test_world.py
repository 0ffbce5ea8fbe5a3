"""The SimPy world end to end: determinism, the summary, battery, GPS, comms, geofence."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import shapely

from twin.cli import main
from twin.record.telemetry import CallbackSink, ListSink, Telemetry
from twin.scenario import lake_polygon, load_scenario
from twin.world import World, run

DATA = Path(__file__).parent / "data"
SMALL = DATA / "small.yaml"


def strip_wall(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_time_s", "events")}


def test_same_file_and_seed_same_summary_bit_for_bit():
    a = run(load_scenario(SMALL))
    b = run(load_scenario(SMALL))
    assert json.dumps(strip_wall(a), sort_keys=True) == json.dumps(strip_wall(b), sort_keys=True)
    assert a["events"] == b["events"]
    c = run(load_scenario(SMALL, seed=8))
    assert json.dumps(strip_wall(a), sort_keys=True) != json.dumps(strip_wall(c), sort_keys=True)


def test_recording_does_not_change_the_outcome():
    plain = run(load_scenario(SMALL))
    sink = ListSink()
    recorded = run(load_scenario(SMALL), telemetry=Telemetry([sink]))
    assert strip_wall(plain) == strip_wall(recorded)
    assert len(sink.of("bearing")) == plain["robots"]["boat1"]["bearings"] + plain["robots"]["boat1"]["failed_bearings"]


def test_the_event_count_is_the_events_simpy_processed(monkeypatch):
    """``CountingEnvironment`` reads SimPy's own counters (4.x internals, hence the pin in
    pyproject): the count must equal one taken step by step, with and without a recording
    (whose own events are left out)."""
    import twin.world as world_module

    stepped = {}

    class Stepping(world_module.CountingEnvironment):
        def step(self):
            stepped[id(self)] = stepped.get(id(self), 0) + 1
            super().step()

    monkeypatch.setattr(world_module, "CountingEnvironment", Stepping)
    for telemetry in (None, Telemetry([ListSink()])):
        stepped.clear()
        w = World(load_scenario(SMALL), telemetry=telemetry)
        summary = w.run()
        (steps,) = stepped.values()
        assert summary["events"] == steps - w.recorder_events > 100
        assert (w.recorder_events > 0) == (telemetry is not None)


def test_summary_fields(tmp_path):
    out = tmp_path / "s.json"
    with pytest.raises(SystemExit) as e:
        main(["run", str(SMALL), "--summary", str(out), "--quiet"])
    assert e.value.code == 0
    s = json.loads(out.read_text())
    for key in ("scenario", "seed", "sim_time_s", "wall_time_s", "events"):
        assert key in s
    r = s["robots"]["boat1"]
    for key in ("distance_m", "energy_wh", "battery_soc_end", "bearings"):
        assert key in r
    for t in s["tags"].values():
        for key in ("true_xy_m", "estimate_xy_m", "cov_m2", "error_m", "localized", "time_to_localize_s"):
            assert key in t
    assert s["events"] > 100 and s["sim_time_s"] > 600
    assert r["bearings"] >= 3
    assert 0 < r["battery_soc_end"] < 1


def test_a_tag_is_estimated_near_the_truth():
    s = run(load_scenario(SMALL))
    a = s["tags"]["a"]
    assert a["estimate_xy_m"] is not None
    # within 3 sigma of its own covariance
    err = np.asarray(a["estimate_xy_m"]) - np.asarray(a["true_xy_m"])
    nees = float(err @ np.linalg.solve(np.asarray(a["cov_m2"]), err))
    assert nees < 11.8  # chi-square(2) 99.7 %


def test_energy_matches_distance_and_time():
    s = run(load_scenario(SMALL))
    r = s["robots"]["boat1"]
    hotel_w = 25 + 3 + 10 + 0.5 + 0.5  # computer, sensors, receiver, servo idle, radio idle
    # at least the hotel load for the whole run, plus ~70 W per m/s of driving
    assert r["energy_wh"] > hotel_w * s["sim_time_s"] / 3600
    drive_wh = 70.0 * r["distance_m"] / 1.0 / 3600
    assert r["energy_wh"] == pytest.approx(hotel_w * s["sim_time_s"] / 3600 + drive_wh, rel=0.12)


def test_an_empty_robot_stops():
    # 20 Wh: about 25 minutes of hotel load plus driving
    s = run(load_scenario(SMALL, overrides={"battery.capacity_wh": 20, "battery.reserve_soc": 0.05,
                                              "mission.params.laps": 5}))
    r = s["robots"]["boat1"]
    assert r["battery_empty"]
    assert r["battery_soc_end"] == pytest.approx(0.05, abs=1e-6)
    assert r["returned_home"] is not True
    # the world stops the robot: the distance is what 20 Wh allow, far less than 5 laps
    assert r["distance_m"] < 1500


def test_pose_estimate_differs_from_truth_by_the_gps_error():
    sink = ListSink()
    run(load_scenario(SMALL, overrides={"gps.sigma_m": 3.0, "gps.dropout_rate_per_h": 0.0}), telemetry=Telemetry([sink]))
    poses = sink.of("pose")
    err = np.array([np.subtract(p["est_xy_m"], p["true_xy_m"]) for p in poses])
    assert len(err) > 100
    per_axis = err.std(axis=0)
    # Gauss-Markov with tau 60 s over ~20 min: few independent samples, so a loose band
    assert np.all(per_axis > 1.0) and np.all(per_axis < 6.0)
    assert np.mean(np.hypot(*err.T)) > 1.0


def test_recorded_poses_and_links_are_the_worlds():
    """The recorder evaluates a robot's plan once a pass: its pose record is what the
    vehicle reports and the body holds at that time, a link's distance the network's."""
    seen = {"pose": 0, "link": 0}

    def check(rec):
        if rec["kind"] == "pose":
            robot = next(r for r in world.robots if r.name == rec["robot"])
            p = robot.vehicle.pose()
            assert rec["est_xy_m"] == [p.x_m, p.y_m] and rec["heading_rad"] == p.heading_rad and rec["fix"] == p.fix
            assert rec["true_xy_m"] == world.bodies[rec["robot"]].position_at(world.env.now).tolist()
        elif rec["kind"] == "link":
            assert rec["distance_m"] == world.network.distance(rec["a"], rec["b"])
        seen[rec["kind"]] = seen.get(rec["kind"], 0) + 1

    text = SMALL.read_text() + (
        "comms:\n  base: [10, 10]\n  links:\n"
        "    - {a: boat1, b: base, kind: wifi, range_m: 150, outage_rate_per_h: 20}\n"
    )
    path = DATA / "_tmp_links.yaml"
    path.write_text(text)
    try:
        world = World(load_scenario(path), Telemetry([CallbackSink(check)]))
    finally:
        path.unlink()
    world.run()
    assert seen["pose"] > 100 and seen["link"] >= 3


def test_robot_never_leaves_the_water():
    scenario = load_scenario(SMALL, overrides={"mission.params.laps": 2})
    sink = ListSink()
    run(scenario, telemetry=Telemetry([sink]))
    water = lake_polygon(scenario).buffer(1e-6)
    xy = np.array([p["true_xy_m"] for p in sink.of("pose")])
    assert shapely.contains_xy(water, xy[:, 0], xy[:, 1]).all()
    for path in sink.of("path"):
        assert water.contains(shapely.LineString(path["points_xy_m"]))


def test_messages_to_base_are_counted():
    text = SMALL.read_text() + (
        "comms:\n  base: [10, 10]\n  report_period_s: 30\n  links:\n"
        "    - {a: boat1, b: base, kind: wifi, range_m: 200, outage_rate_per_h: 0}\n"
    )
    path = DATA / "_tmp_comms.yaml"
    path.write_text(text)
    sink = ListSink()
    try:
        s = run(load_scenario(path), telemetry=Telemetry([sink]))
    finally:
        path.unlink()
    m = s["messages"]
    assert m["sent"] == int(s["sim_time_s"] // 30)
    assert m["delivered"] + m["dropped"] == m["sent"]
    records = sink.of("message")
    assert len(records) == m["sent"]
    # every message beyond the 200 m range is dropped as out of range, and only those
    for r in records:
        assert (r["reason"] == "out of range") == (r["distance_m"] > 200)
    near = [r for r in records if r["distance_m"] < 100]
    far = [r for r in records if r["distance_m"] > 200]
    assert near and far, "the lap should take the boat both near the base and out of range"
    # wifi loses 2 % at half range: nearly every near message arrives, after its latency
    assert sum(r["delivered"] for r in near) >= 0.9 * len(near)
    assert all(r["latency_s"] > 0 for r in records if r["delivered"])


def test_world_without_links_sends_nothing():
    s = run(load_scenario(SMALL))
    assert s["messages"]["sent"] == 0


def test_random_walk_fish_moves_and_stays_in_water():
    scenario = load_scenario(SMALL, overrides={"tags[0].motion": {"model": "random_walk", "speed_sigma_mps": 0.2}})
    world = World(scenario)
    _, _, fish = world.tags[0]
    t = np.linspace(0, 7200, 500)
    xy = fish.positions_at(t)
    assert np.hypot(*(xy[-1] - xy[0])) > 10
    assert shapely.contains_xy(world.water_polygon, xy[:, 0], xy[:, 1]).all()
    again = World(scenario).tags[0][2].positions_at(t[::-1])[::-1]  # any query order, same path
    assert np.array_equal(xy, again)

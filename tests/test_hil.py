"""Hardware-in-the-loop: the real drivers (pymavlink, dynamixel-sdk, a gpsd client) against
the twin's wire-level emulators, compared with the pure simulation of the same scenario
and seed; and the faults a field day brings.

The emulators serve the simulation's own world (``twin.world.World``) on a clock that
starts with the mission, with receiver noise keyed by pulse (``twin.sim.pulses``), so the
HIL receiver reports exactly the simulated receiver's pulses for the windows and places
it listens at. What still differs from ``twin.world.run`` is timing and where the boat
stops: (1) wire round trips make every sweep step ~0.5 s longer (servo polling, waiting
for the RSSI stream to pass the window end), so after the first steps the dwells hold
other pulses, with their own per-pulse fading (3.5 dB) and RSSI noise: a bearing from
other pulses at the same place differs by ~6 deg rms (up to ~12 deg in 12 draws); (2)
the emulated autopilot closes the loop on its GPS estimate (it drives on until within
the arrival radius), the simulated vehicle stops where its plan ends, so HIL stops differ
by the GPS error's drift over a leg (up to ~8 m here), and the site multipath changes by
~4-7 deg of bearing per metre. The first sweep starts at the same place and time. So:
samples are compared exactly, bearings and estimates within those noises.
"""

from __future__ import annotations

import itertools
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hardware.rssi_receiver import PULSE_WIDTH_S
from twin.bearing import BearingParams, fit_bearing
from twin.emulators.hil import run_hil
from twin.record.journal import read_journal
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.world import run as run_sim

ROOT = Path(__file__).parents[1]
SCENARIO = Path(__file__).parent / "data" / "hil.yaml"
FACTOR = 0.02  # 50 times faster than wall clock
HAVE_GPSD = shutil.which("gpsd") is not None
needs_gpsd = pytest.mark.skipif(not HAVE_GPSD, reason="Debian's gpsd is not installed (apt-get install -y gpsd)")


def _axis_diff(a: float, b: float) -> float:
    """Difference of two loop bearings as axes (z and z + pi are the same reading), rad."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)


def _truth_after(sink, bearing, robot="boat1"):
    """The world truth of the checkpoint taken right after ``bearing`` (the boat at rest)."""
    cps = [c for c in sink.of("checkpoint") if c["t_s"] >= bearing["t_s"] and c["truth"]]
    return cps[0]["truth"][robot]


@pytest.fixture(scope="module")
def sim_and_hil():
    sim_sink, hil_sink = ListSink(), ListSink()
    sim = run_sim(load_scenario(SCENARIO), telemetry=Telemetry([sim_sink]))
    seen = {}
    w0 = time.monotonic()
    hil = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([hil_sink]),
                  inspect=lambda s: seen.update(sent=list(s.rssi["boat1"].sent)))
    hil["_wall_s"] = time.monotonic() - w0
    return sim, sim_sink, hil, hil_sink, seen["sent"]


@needs_gpsd
def test_hil_samples_are_the_emulated_receivers_pulses(sim_and_hil):
    """Every sweep sample the drivers took is exactly the mean of the pulses the emulated
    receiver sent in that dwell (world time = env time - the mission clock offset)."""
    _, _, hil, hil_sink, sent = sim_and_hil
    clock = hil["mission_clock"]
    offset = clock["env_t_s"] - clock["mission_t_s"]
    dwell = 3.0
    t = np.array([p[0] for p in sent])
    f = np.array([p[1] for p in sent])
    r = np.array([p[2] for p in sent])
    samples = hil_sink.of("sample")
    assert len(samples) == 72
    for s in samples:
        w0 = s["t_s"] - offset
        edges = np.array([w0 - PULSE_WIDTH_S, w0 + dwell])
        tuned = np.abs(f - s["frequency_mhz"]) < 0.0025  # the other tags' pulses are never counted
        near = tuned & (np.min(np.abs(t[:, None] - edges[None, :]), axis=1) < 1e-3)
        inside = tuned & ~near & (t > edges[0]) & (t < edges[1])
        # a pulse within 1 ms of a window edge may fall on either side (float rounding; a
        # loaded driver's dwells tend to start as a pulse arrives): any of those may count
        sides = [inside | np.isin(np.arange(t.size), list(c))
                 for k in range(int(near.sum()) + 1) for c in itertools.combinations(np.flatnonzero(near), k)]
        assert any(s["n_pulses"] == int(m.sum()) and (s["rssi_dbm"] is None or s["rssi_dbm"] == pytest.approx(
            float(r[m].mean()), abs=1e-9)) for m in sides), (s, t[inside | near])


@needs_gpsd
def test_hil_mission_matches_the_simulation(sim_and_hil):
    sim, sim_sink, hil, hil_sink, _ = sim_and_hil
    assert hil["aborted"] is None
    assert hil["hil"]["gpsd"] and not hil["hil"]["gps_fallback_nmea"]
    msgs = hil["hil"]["vehicle_messages_in"]["boat1"]
    assert msgs["HEARTBEAT"] > 50 and msgs["SET_POSITION_TARGET_GLOBAL_INT"] > 0 and msgs["COMMAND_LONG"] >= 2
    assert hil["hil"]["servo_packets"]["boat1"] > 100
    # the same mission: the same waypoints in order, one bearing on tag a at each
    assert [p["next_xy_m"] for p in hil_sink.of("plan")] == [p["next_xy_m"] for p in sim_sink.of("plan")]
    sim_b, hil_b = sim_sink.of("bearing"), hil_sink.of("bearing")
    assert [(b["step"], b["tag"]) for b in hil_b] == [(b["step"], b["tag"]) for b in sim_b] \
        == [(0, "a"), (1, "a"), (2, "a")]
    assert all(b["ok"] for b in sim_b) and sum(b["ok"] for b in hil_b) >= 2  # a HIL fit may fail (1 in 15 seen)
    t0 = hil_sink.of("run_start")[0]["t_s"]
    start_h, start_s = hil_b[0]["t_s"] - hil_b[0]["duration_s"] - t0, sim_b[0]["t_s"] - sim_b[0]["duration_s"]
    # the same timeline up to the first sweep, but for the wire: the round trips before it
    # (GUIDED, arming, the scan's dwell waiting for the stream) cost what a sweep step's do
    # (~0.5 env s idle, several s at load 12), measured on this run's first sweep
    lag_per_step = (hil_b[0]["duration_s"] - sim_b[0]["duration_s"]) / hil_b[0]["n_samples"]
    assert abs(start_h - start_s) < 1.0 + 3.0 * max(lag_per_step, 0.0), (start_h, start_s, lag_per_step)
    assert math.dist(hil_b[0]["sensor_xy_m"], sim_b[0]["sensor_xy_m"]) < 1.0  # and the same place
    diffs = []
    for i, (s, h) in enumerate(zip(sim_b, hil_b)):
        moved = math.dist(_truth_after(sim_sink, s)["xy_m"], _truth_after(hil_sink, h)["xy_m"])
        assert moved < (1.0 if i == 0 else 10.0)  # the GPS error's drift over a leg (2.5 m, tau 60 s, 0.1 m/s walk)
        if not h["ok"]:
            continue
        dz = math.degrees(_axis_diff(s["z_rad"], h["z_rad"]))
        # other pulses (~6 deg rms, up to ~12) at the same place; elsewhere also another
        # multipath (4-7 deg of bearing per metre between the two stops), up to 45 deg
        assert dz < (30.0 if i == 0 else min(30.0 + 7.0 * moved, 45.0)), (i, dz, moved)
        diffs.append((round(dz, 1), round(moved, 2)))
    # the same estimate, within what the two sets of three ~15 deg bearings leave (3 sigma)
    es, eh = sim["tags"]["a"], hil["tags"]["a"]
    sep = math.dist(es["estimate_xy_m"], eh["estimate_xy_m"])
    assert sep < 3.0 * math.hypot(es["uncertainty_m"], eh["uncertainty_m"])
    assert eh["error_m"] < 3.0 * eh["uncertainty_m"]
    print(f"\nHIL vs sim: bearing axis differences (deg, true stops m apart) {diffs}; estimates {sep:.1f} m apart; "
          f"sim error {es['error_m']:.1f} m, HIL error {eh['error_m']:.1f} m (1-sigma {eh['uncertainty_m']:.1f} m); "
          f"{hil['sim_time_s']:.0f} s mission in {hil['_wall_s']:.1f} s wall at factor {FACTOR}")


TWO_WAYPOINTS = {"mission.params.waypoints": [[110, 80], [190, 80]]}


def _hil(faults, until_s=None, overrides=None, **kw):
    """The HIL mission with these faults; ``until_s`` None: the mission's own end (on a busy
    machine its timeline stretches, so a fault test runs until what it tests has happened)."""
    sink = ListSink()
    summary = run_hil(load_scenario(SCENARIO, overrides), factor=FACTOR, telemetry=Telemetry([sink]), until_s=until_s,
                      faults=faults, use_gpsd=HAVE_GPSD, **kw)
    return summary, sink


def _logs(sink, level=None):
    return [r["text"] for r in sink.of("log") if level is None or r["level"] == level]


def _on(kind, **match):
    """A fault trigger: the first telemetry record of ``kind`` whose fields contain ``match``
    (a ``text`` value matches as a substring). Faults tied to what happened, not to when it
    happens on a busy machine (wire round trips stretch the mission's timeline under load)."""
    def accept(rec):
        if rec["kind"] != kind:
            return False
        return all(v in rec.get(k, "") if k == "text" else rec.get(k) == v for k, v in match.items())
    return accept


def test_vehicle_stops_heartbeating_controller_holds_and_reports():
    # silent from the first sample of the first sweep (at waypoint 1; the sweep runs on: it
    # needs no vehicle); back at the first pose after the controller holds at waypoint 2
    held = {}
    faults = [(_on("sample"), lambda s: s.vehicles["boat1"].silence()),
              (_on("log", text="holding, retrying"), lambda s: held.setdefault("yes", True)),
              (lambda r: "yes" in held and r["kind"] == "pose", lambda s: s.vehicles["boat1"].resume())]
    summary, sink = _hil(faults, overrides=TWO_WAYPOINTS)
    warns, errors = _logs(sink, "warn"), _logs(sink, "error")
    assert any("no vehicle heartbeat" in t and "HOLD" in t for t in warns), warns  # the driver
    assert any("waypoint 2 not reached: link lost: holding" in t for t in errors), errors  # the controller
    assert any("vehicle link back" in t for t in _logs(sink, "info"))
    r = summary["robots"]["boat1"]
    assert summary["aborted"] is None and r["bearings"] + r["failed_bearings"] >= 1  # (a fit may fail, 1 in 15)
    logs = sink.of("log")
    t_hold = next(r["t_s"] for r in logs if "holding, retrying" in r["text"])
    t_back = next(r["t_s"] for r in logs if "link back" in r["text"])
    first_bearing = sink.of("bearing")[0]["t_s"]
    assert first_bearing <= t_hold < t_back  # held at waypoint 2 until the link returned
    assert [p["why"] for p in sink.of("plan")][:2] == ["scripted waypoint 1", "scripted waypoint 2"]
    # no new plan while the vehicle was silent and holding: waypoint 2 is retried, not skipped
    assert not [p for p in sink.of("plan") if t_hold < p["t_s"] < t_back and p["why"] != "scripted waypoint 2"]


def test_servo_stall_fails_the_bearing_and_the_mission_goes_on():
    faults = [(0.0, lambda s: s.servos["boat1"].block(math.radians(-90)))]
    # it jams ~17 steps into the first sweep; the mission goes on to the next waypoint
    summary, sink = _hil(faults, overrides=TWO_WAYPOINTS)
    r = summary["robots"]["boat1"]
    assert summary["aborted"] is None and r["servo_stalls"] >= 1 and r["failed_bearings"] >= 1
    reasons = [b["reason"] for b in sink.of("bearing") if not b["ok"]]
    assert reasons[0].startswith("ServoStall: boat1 servo: stalled on the way to -90 deg")
    # (a later sweep, turning the other way, stalls on the way to another angle)
    assert all(t.startswith("ServoStall: boat1 servo: stalled") and "overload" in t for t in reasons), reasons
    assert sum(r["failed_bearing_reasons"].values()) == len(reasons) == r["failed_bearings"]
    assert any("stalled" in t for t in _logs(sink, "error"))
    assert any("bearing on a failed: ServoStall" in t for t in _logs(sink, "warn"))
    assert "scripted waypoint 2" in [p["why"] for p in sink.of("plan")]  # and on to the next waypoint


def test_receiver_goes_silent_mid_sweep():
    # silent from the 4th sample of the first sweep on (the receiver gives up after 5 s of
    # silence, at least 2 s of wall time = 100 s here)
    samples = []
    faults = [(lambda r: r["kind"] == "sample" and len(samples.append(r) or samples) == 4,
               lambda s: s.rssi["boat1"].silence())]
    summary, sink = _hil(faults, overrides=TWO_WAYPOINTS)
    r = summary["robots"]["boat1"]
    assert summary["aborted"] is None and r["bearings"] == 0 and r["failed_bearings"] == 1
    assert list(r["failed_bearing_reasons"]) == ["ReceiverSilent: receiver silent: no line for 5 s"]
    bad = sink.of("bearing")[0]
    assert 4 <= bad["n_samples"] < 24  # the samples before the silence are kept
    assert any("listening for a failed: ReceiverSilent" in t for t in _logs(sink, "warn"))  # at waypoint 2


@needs_gpsd
def test_gpsd_drops_the_fix():
    # dropped at the first sample of the first sweep, back at the first pose without a fix
    lost = []
    faults = [(_on("sample"), lambda s: s.gps["boat1"].drop_fix(True)),
              (lambda r: r["kind"] == "pose" and not r["fix"] and not lost.append(r), lambda s: s.gps["boat1"].drop_fix(False))]
    summary, sink = _hil(faults, overrides=TWO_WAYPOINTS)
    t_drop = sink.of("sample")[0]["t_s"]
    fixes = [(p["t_s"], p["fix"]) for p in sink.of("pose")]
    assert all(f for t, f in fixes if t < t_drop), fixes  # a fix from the start (gpsd serves before the mission)
    t_lost = lost[0]["t_s"]  # dropped (after the stale limit)
    assert any(f for t, f in fixes if t > t_lost), fixes  # and back
    assert summary["aborted"] is None


def _hil_cli(*args):
    cmd = [sys.executable, "-m", "twin", "hil", str(SCENARIO), "--time-factor", str(FACTOR), "--quiet", *args]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


@needs_gpsd
def test_killed_mid_sweep_then_resumed_completes_the_mission(tmp_path, sim_and_hil):
    _, _, hil, hil_sink, _ = sim_and_hil
    journal = tmp_path / "run.jsonl"
    proc = _hil_cli("--journal", str(journal))
    try:  # kill it in the middle of its second sweep
        end = time.monotonic() + 180  # a bound against a hang, not a time to meet
        while time.monotonic() < end and proc.poll() is None:
            time.sleep(0.05)
            recs = read_journal(journal) if journal.exists() else []
            done = [r["sweep_id"] for r in recs if r["kind"] == "bearing"]
            if len(done) == 1 and sum(r["kind"] == "sample" and r["sweep_id"] > done[0] for r in recs) >= 3:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    recs = read_journal(journal)
    kinds = [r["kind"] for r in recs]
    sweeps = [(r["kind"], r.get("sweep_id"), r.get("step")) for r in recs if r["kind"] in ("bearing", "plan")]
    assert kinds[0] == "run_start" and kinds.count("bearing") == 1 and "run_end" not in kinds, sweeps
    first_sweep = next(r["sweep_id"] for r in recs if r["kind"] == "bearing")
    assert any(r["kind"] == "sample" and r["sweep_id"] > first_sweep for r in recs)  # journaled as they came
    with open(journal, "ab") as fh:  # a crash mid-write: a torn last line is ignored
        fh.write(b'{"kind":"pose","t_s":')
    assert len(read_journal(journal)) == len(recs)

    proc = _hil_cli("--resume", str(journal))
    _, err = proc.communicate(timeout=300)  # against a hang only
    assert proc.returncode == 0, err.decode()
    recs = read_journal(journal)
    kinds = [r["kind"] for r in recs]
    assert kinds.count("run_start") == kinds.count("resume") == kinds.count("run_end") == 1
    bearings = [(b["step"], b["tag"]) for b in recs if b["kind"] == "bearing"]
    # none repeated and none before the checkpoint taken again. A waypoint whose scan does not
    # hear the tag over the wire (the dwell catches other pulses than in the simulation) takes no
    # bearing, so a step may be missing after the resume; the simulated resume test checks the
    # bit-for-bit continuation
    steps = [b[0] for b in bearings]
    assert steps == sorted(set(steps)) and set(steps) <= {0, 1, 2}, bearings
    assert all(tag == "a" for _, tag in bearings)
    resumed = next(r for r in recs if r["kind"] == "resume")
    first = next(b for b in recs if b["kind"] == "bearing")
    # resumed right after the journaled bearing (its checkpoint), whichever step it was
    assert (resumed["step"], resumed["bearings"], resumed["from_t_s"]) == \
        (first["step"] + 1, int(first["ok"]), first["t_s"]), resumed
    end = recs[-1]["summary"]
    r = end["robots"]["boat1"]
    assert r["bearings"] + r["failed_bearings"] == len(bearings) and end["tags"]["a"]["bearings"] == r["bearings"]
    # the resumed world starts from the checkpoint's truth and time: the rest of the mission
    # is the uninterrupted HIL run's but for wire timing
    # what the journal holds is what the bearing was computed from: its samples, fitted
    # again, give the journaled bearing (the killed run's pulses are not the uninterrupted
    # run's: on a busy machine wire timing shifts every dwell, see the module docstring)
    if first["ok"]:
        samples = [r for r in recs if r["kind"] == "sample" and r["sweep_id"] == first["sweep_id"]]
        fit = fit_bearing([r["bearing_world_rad"] for r in samples],
                          [math.nan if r["rssi_dbm"] is None else r["rssi_dbm"] for r in samples],
                          BearingParams.for_robot(load_scenario(SCENARIO).robots[0]))
        assert fit.z_rad == pytest.approx(first["z_rad"], abs=1e-9)
    if r["bearings"] >= 2:  # a fix: it agrees with the uninterrupted run's within their errors
        sep = math.dist(end["tags"]["a"]["estimate_xy_m"], hil["tags"]["a"]["estimate_xy_m"])
        assert sep < 3.0 * math.hypot(end["tags"]["a"]["uncertainty_m"], hil["tags"]["a"]["uncertainty_m"])
        print(f"\nresumed HIL estimate {sep:.1f} m from the uninterrupted one")


GATHER = Path(__file__).parent / "data" / "hil_gather.yaml"


def test_hil_gather_plans_as_the_simulation_and_fixes_every_tag_from_its_bearings():
    """``mission.controller: gather`` through the real drivers: the same plan as the
    simulation (one covering point, its three locations, the same tour), a bearing on both
    tags at each location, and each tag's reported fix and uncertainty area are the
    consistent batch fix of exactly the bearings the drivers delivered, fed to the
    estimator as the mission fed them (``feed_bearing``: its fix depends on when it was
    asked); a tag whose bearings give the estimator no fix (seen once at load 8: the
    mission then reports none for it) has none reported, and at least one tag is fixed."""
    from twin.estimation import make_estimator
    from twin.missions.gather import GatherParams, final_fix, uncertainty_area_m2
    from twin.missions.scripted import feed_bearing

    sim_sink, hil_sink = ListSink(), ListSink()
    sim = run_sim(load_scenario(GATHER), telemetry=Telemetry([sim_sink]))
    hil = run_hil(load_scenario(GATHER), factor=FACTOR, telemetry=Telemetry([hil_sink]), use_gpsd=HAVE_GPSD)
    assert hil["aborted"] is None
    plan_keys = ("covering_points", "locations", "locations_moved", "R_m", "R_prime_m", "bound_m2",
                 "fraction_above_bound", "u_max_m2", "tour_length_m", "tour_routed_m", "measurement_s", "cost_s")
    g, gs = hil["gather"], sim["gather"]
    assert {k: g[k] for k in plan_keys} == {k: gs[k] for k in plan_keys}
    assert (g["covering_points"], g["locations"], g["locations_moved"], g["bound_m2"]) == (1, 3, 0, 5.5 * 20.0)
    assert 0.0 < g["tour_end_s"] <= hil["sim_time_s"]
    assert [p["next_xy_m"] for p in hil_sink.of("plan")] == [p["next_xy_m"] for p in sim_sink.of("plan")]
    assert len(hil_sink.of("plan")) == 3
    bearings = hil_sink.of("bearing")
    taken = sorted((b["step"], b["tag"]) for b in bearings)
    # a bearing on each tag at each location, none twice (over the wire a scan may, rarely,
    # miss a tag: the dwell catches other pulses than in the simulation)
    assert len(set(taken)) == len(taken) >= 5 and set(taken) <= {(s, t) for s in range(3) for t in ("a", "b")}
    params = GatherParams(**load_scenario(GATHER).mission.params)
    fixed = []
    for name in ("a", "b"):
        ok = [b for b in bearings if b["tag"] == name and b["ok"]]
        assert len(ok) >= 2  # (a HIL fit may fail, 1 in 15 seen)
        est = make_estimator("batch", sigma_rad=math.radians(params.sigma_deg), position_sigma_m=params.position_sigma_m)
        times = []
        for b in ok:  # as a resume feeds the journaled bearings (the fix depends on when it was asked)
            feed_bearing(est, times, b["z_rad"], tuple(b["sensor_xy_m"]), b["t_s"] - b["duration_s"])
        assert (name in g["tags"]) == est.ready, (name, est.result().status, [b["z_rad"] for b in ok])
        if not est.ready:
            continue
        fixed.append(name)
        fix = final_fix(est, times, params)
        t, tg = hil["tags"][name], g["tags"][name]
        assert tg["bearings"] == len(ok) and tg["rejected"] == len(fix.rejected)
        area = uncertainty_area_m2(fix.result.cov_m2 if fix.resolved or not fix.result.ok else fix.mixture_cov_m2)
        assert tg["area_m2"] == pytest.approx(area, rel=1e-9)
        assert tg["area_over_u_star"] == pytest.approx(area / 20.0, rel=1e-9)
        assert tg["within_5_5U"] == (area <= 110.0)
        assert tg["trusted"] == (fix.result.ok and fix.consistent and area <= 110.0)
        assert t["estimate_xy_m"] == pytest.approx(
            (fix.result.estimate_xy_m if fix.resolved or not fix.result.ok else fix.mixture_mean_xy_m).tolist(), abs=1e-9)
        assert 0.0 < area < 1e4
    assert fixed, [(b["tag"], b["ok"], b["z_rad"]) for b in bearings]

"""``receiver.scan``: a bearing sweep's pulses computed together once the sweep is over
are the pulses of one listen per dwell, bit for bit, in the simulation; receivers that
hear as they go (hardware, HIL, the calibration harness) scan dwell by dwell."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from twin.bearing import BearingParams, measure_bearing
from twin.devices import DwellScan
from twin.scenario import load_scenario_text
from twin.sim.pulses import KeyedListener
from twin.world import World

# one boat at rest among tags near (heard), at the edge of its range, far (never heard),
# moving (random walk) and two 1 kHz apart (both in the 5 kHz passband)
SCENARIO = """
name: scan-test
seed: 11
lake:
  outline: [[0, 0], [600, 0], [600, 400], [0, 400]]
tags:
  - {name: near, frequency_mhz: 48.5, position: [150, 120], depth_m: 0.5}
  - {name: edge, frequency_mhz: 48.6, position: [230, 100], depth_m: 1.5}
  - {name: far, frequency_mhz: 48.7, position: [560, 360], depth_m: 3.0}
  - {name: fish, frequency_mhz: 48.8, position: [120, 150], depth_m: 0.8,
     motion: {model: random_walk, speed_sigma_mps: 0.3}}
  - {name: twin, frequency_mhz: 48.501, position: [60, 40], depth_m: 0.7}
robots:
  - name: boat1
    start: {x_m: 100, y_m: 80, heading_deg: 20}
mission:
  controller: scripted
  duration_s: 1200
  params:
    waypoints: [[110, 80]]
"""


class _NoScan:
    """The simulated receiver seen through ``listen`` alone (a duck-typed receiver)."""

    def __init__(self, receiver) -> None:
        self.receiver = receiver
        self.frequencies_mhz = receiver.frequencies_mhz

    def listen(self, frequency_mhz, dwell_s):
        return self.receiver.listen(frequency_mhz, dwell_s)


def _sweeps(batched: bool, false_alarm_hz: float = 0.0):
    world = World(load_scenario_text(SCENARIO))
    robot = world.robots[0]
    rx = robot.receiver
    if false_alarm_hz:
        rx.model = replace(rx.model, false_alarm_rate_hz=false_alarm_hz)
        rx.keyed = KeyedListener(rx.keyed.key, rx.model)
    if not batched:
        robot = replace(robot, receiver=_NoScan(rx))
    env, results = world.env, []

    def mission():
        for f in (48.5, 48.6, 48.7, 48.8, 48.5):
            res = yield env.process(measure_bearing(env, robot, f, BearingParams(dwell_s=2.0)))
            results.append(res)

    env.process(mission())
    env.run()
    return results


@pytest.mark.parametrize("false_alarm_hz", [0.0, 0.3])
def test_a_batched_sweep_gives_the_samples_of_one_listen_per_dwell(false_alarm_hz):
    batched, alone = _sweeps(True, false_alarm_hz), _sweeps(False, false_alarm_hz)
    assert len(batched) == len(alone) == 5
    for b, a in zip(batched, alone):
        assert b.samples == a.samples  # rssi means (nan where unheard), pulse counts, angles, times
        assert (b.ok, b.reason, b.z_rad, b.peak_rssi_dbm) == (a.ok, a.reason, a.z_rad, a.peak_rssi_dbm)
    counts = [sum(s.n_pulses for s in r.samples) for r in batched]
    assert counts[0] > 40 and counts[4] > 40  # the near tag and its neighbour in the passband
    assert counts[2] == (0 if false_alarm_hz == 0 else counts[2]) and counts[3] > 0
    if false_alarm_hz:
        assert counts[2] > 0  # the far tag's frequency heard only the false alarms


def test_pulses_at_rest_batched_are_those_of_each_window_alone():
    world = World(load_scenario_text(SCENARIO))
    rx = world.robots[0].receiver
    keyed = KeyedListener(rx.keyed.key, replace(rx.model, false_alarm_rate_hz=0.2))
    sources = [(tag, fish.position_at(0.0), depth) for tag, fish, depth in rx.sources]
    starts = np.arange(30.0, 230.0, 3.75)
    for xy in [(100.0, 80.0), (140.0, 110.0), (400.0, 300.0)]:
        for f in (48.5, 48.6, 48.7, 48.8):
            windows = [(t0, t0 + 3.0, sources, xy, 0.2 + 0.26 * i) for i, t0 in enumerate(starts)]
            together = keyed.listen_at_rest(f, windows, rx.antenna, rx.propagation)
            for (t0, t1, src, rxy, alpha), (t, r) in zip(windows, together):
                t1_, r1 = keyed.listen(f, t0, t1, src, np.array(rxy), alpha, rx.antenna, rx.propagation)
                assert np.array_equal(t, t1_) and np.array_equal(r, r1)
    places = [(100.0, 80.0), (100.0, 80.0), (140.0, 110.0), (100.0, 80.0)]  # sweeps at several places in one call
    windows = [(t0, t0 + 3.0, sources, places[i % 4], 0.2 + 0.26 * i) for i, t0 in enumerate(starts)]
    for f in (48.5, 48.6, 48.7, 48.8):
        together = keyed.listen_at_rest(f, windows, rx.antenna, rx.propagation)
        for (t0, t1, src, rxy, alpha), (t, r) in zip(windows, together):
            t1_, r1 = keyed.listen(f, t0, t1, src, np.array(rxy), alpha, rx.antenna, rx.propagation)
            assert np.array_equal(t, t1_) and np.array_equal(r, r1)


def test_receivers_that_hear_as_they_go_scan_dwell_by_dwell():
    """The fallback (the hardware receiver's and the calibration harness's scan; the HIL
    tests take bearings through the hardware one): each listen is the receiver's own."""
    world = World(load_scenario_text(SCENARIO))
    rx = world.robots[0].receiver
    scan = DwellScan(rx, 48.5, 2.0)
    ev = scan.listen()
    world.env.run(ev)
    assert ev.value.frequency_mhz == 48.5 and math.isclose(ev.value.dwell_s, 2.0)
    assert scan.results() == []


def test_pulses_of_a_pass_while_driving_batched_are_those_of_each_window_alone():
    from twin.physics.vehicle import BOAT, plan_motion
    from twin.sim.receiver import _Track

    world = World(load_scenario_text(SCENARIO))
    rx = world.robots[0].receiver
    keyed = KeyedListener(rx.keyed.key, replace(rx.model, false_alarm_rate_hz=0.2))
    plan = plan_motion([(20.0, 30.0), (160.0, 110.0), (420.0, 150.0)], limits=BOAT, t0_s=10.0)
    freqs = (48.5, 48.6, 48.7, 48.8, 48.501)
    t, windows = 12.0, []
    for _ in range(8):  # eight passes over the list: 40 windows along the drive
        for f in freqs:
            windows.append((f, t + 0.03, t + 2.03, [(tag, fish.position_at(t + 1.03), depth)
                                                    for tag, fish, depth in rx.sources]))
            t += 2.03
    got = keyed.listen_moving(windows, plan, 0.7, rx.antenna, rx.propagation)
    track = _Track(plan, 0.7)
    heard = 0
    for (f, t0, t1, src), (tt, r) in zip(windows, got):
        t1_, r1 = keyed.listen(f, t0, t1, src, track.positions, track.angles, rx.antenna, rx.propagation)
        assert np.array_equal(tt, t1_) and np.array_equal(r, r1)
        heard += tt.size
    assert heard > 30


def _drive(ahead: bool, servo_angles, freqs, batch: int | None = None, expects: list | None = None):
    from twin.missions.scanning import drive_and_scan

    world = World(load_scenario_text(SCENARIO))
    robot = world.robots[0]
    if batch is not None:
        robot.receiver.AHEAD = batch
    if expects is not None:
        expect = robot.receiver.expect
        robot.receiver.expect = lambda *a, **k: expects.append(a[0]) or expect(*a, **k)
    keyed, alone = robot.receiver.keyed, []
    listen = keyed.listen
    keyed.listen = lambda *a: alone.append(a[1]) or listen(*a)  # the windows heard one by one
    if not ahead:
        robot = replace(robot, receiver=_NoScan(robot.receiver))
    env, out = world.env, []

    def mission():
        for goal in [(300.0, 200.0), (80.0, 300.0), (500.0, 60.0)]:
            res = yield env.process(drive_and_scan(env, robot, goal, lambda: freqs, 2.0, lambda d: None,
                                                   servo_angles, keep_dwells=True))
            out.append(res)
        # stopped by a detection mid-pass: what was computed ahead is not used
        res = yield env.process(drive_and_scan(env, robot, (100.0, 100.0), lambda: freqs, 2.0,
                                               lambda d: "heard" if d.n_pulses else None, servo_angles,
                                               keep_dwells=True))
        out.append(res)

    env.process(mission())
    env.run()
    return out, len(alone)


@pytest.mark.parametrize("servo_angles, freqs", [
    ((math.pi / 2, 0.0), (48.5, 48.6, 48.7, 48.8, 48.501)),  # the servo turns between passes
    ((math.pi / 2,), (48.5, 48.6, 48.7, 48.8, 48.501)),  # passes repeat: computed across them
    ((0.3,), (48.5,)),  # one frequency (a local search): consecutive dwells, no tuning
    ((0.0, math.pi / 2), (48.6,)),  # a local search's: one frequency, the servo turning between dwells
])
def test_driving_with_the_passes_computed_ahead_hears_what_each_listen_would(servo_angles, freqs):
    (ahead, n_alone), (alone, n_dwells) = _drive(True, servo_angles, freqs), _drive(False, servo_angles, freqs)
    assert [a.dwells for a in ahead] == [a.dwells for a in alone]
    assert n_dwells == sum(len(a.dwells) for a in alone) > 40
    assert n_alone <= 2 * len(ahead)  # batched across passes and turns: at most the ends of the drives alone
    assert [a.stopped_by for a in ahead] == [None, None, None, "heard"]
    assert sum(d.n_pulses for a in ahead for d in a.dwells) > 30


@pytest.mark.parametrize("servo_angles, freqs", [
    ((math.pi / 2, 0.0), (48.5, 48.6, 48.7, 48.8, 48.501)),
    ((0.0, math.pi / 2), (48.6,)),
])
def test_the_listen_after_a_full_batch_is_still_foreseen(servo_angles, freqs):
    """Batches of 3 windows end mid-pass and mid-turn: the next listen starts the next
    batch (it is not heard alone, nor are the rest of the drive's), and the receiver is
    told the list once per drive, the passes after the first foreseen with it."""
    expects: list = []
    (ahead, n_alone), (alone, _) = _drive(True, servo_angles, freqs, batch=3, expects=expects), \
        _drive(False, servo_angles, freqs)
    assert [a.dwells for a in ahead] == [a.dwells for a in alone]
    assert n_alone <= 2 * len(ahead)
    assert len(expects) == len(ahead)


def test_a_listening_is_a_frozen_dataclass_as_generated():
    """``Listening``'s and ``Pulse``'s own ``__init__`` (cheaper) make what the generated ones
    made: the fields by position or name, equal and hashable by value, frozen, ``replace``-able."""
    from dataclasses import FrozenInstanceError, asdict, fields

    from twin.devices import Listening, Pulse

    a = Listening(48.5, 10.0, 1.5, (Pulse(10.2, -101.0),), -127.0)
    b = Listening(frequency_mhz=48.5, t_start_s=10.0, dwell_s=1.5, pulses=(Pulse(10.2, -101.0),), noise_floor_dbm=-127.0)
    assert a == b and hash(a) == hash(b) and a != replace(a, dwell_s=2.0)
    assert [f.name for f in fields(a)] == list(asdict(a)) == list(vars(a))
    assert replace(a, dwell_s=2.0).dwell_s == 2.0 and repr(a).startswith("Listening(frequency_mhz=48.5, t_start_s=10.0")
    with pytest.raises(FrozenInstanceError):
        a.dwell_s = 2.0
    with pytest.raises(TypeError):
        Listening(48.5, 10.0, 1.5, ())
    p = Pulse(rssi_dbm=-101.0, t_s=10.2)
    assert p == a.pulses[0] and hash(p) == hash(Pulse(10.2, -101.0)) and vars(p) == {"t_s": 10.2, "rssi_dbm": -101.0}
    assert replace(p, t_s=3.0) == Pulse(3.0, -101.0) != p and repr(p) == "Pulse(t_s=10.2, rssi_dbm=-101.0)"
    with pytest.raises(FrozenInstanceError):
        p.t_s = 1.0

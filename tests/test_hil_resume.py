"""The measurement journal and ``--resume`` in simulation; keyed receiver noise (the same
pulses however time is cut into windows, which the HIL emulator and a resumed world
rely on); device failures handled by the controller."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import simpy
from journal_tools import cli, write_journal

from hardware.errors import DeviceError as HwDeviceError
from hardware.errors import ReceiverSilent, ServoStall
from twin.devices import DeviceError, DeviceTimeout
from twin.record.journal import read_journal
from twin.record.resume import ResumeError, load_resume
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.sim.pulses import KeyedListener, PulseNoise
from twin.world import World

SCENARIO = Path(__file__).parent / "data" / "hil.yaml"


@pytest.fixture(scope="module")
def full_journal(tmp_path_factory):
    path = tmp_path_factory.mktemp("journal") / "full.jsonl"
    assert cli("run", SCENARIO, "--journal", path, "--quiet") == 0
    return read_journal(path)


def _cuts(records):
    """Crash points: mid-sweep (samples), right after a bearing, at checkpoints."""
    idx = [i for i, r in enumerate(records) if r["kind"] in ("sample", "bearing", "checkpoint", "detection")]
    return sorted(set(idx[1::9] + [i for i, r in enumerate(records) if r["kind"] == "bearing"]))


def test_a_resumed_simulation_ends_exactly_as_the_uninterrupted_one(tmp_path, full_journal):
    end = full_journal[-1]["summary"]
    full_b = [(b["step"], b["tag"], b["z_rad"]) for b in full_journal if b["kind"] == "bearing"]
    assert len(full_b) == 3
    cuts = _cuts(full_journal[:-1])
    assert len(cuts) >= 8
    for k, cut in enumerate(cuts):
        path = tmp_path / f"cut{k}.jsonl"
        write_journal(path, full_journal[:cut + 1], torn=k % 2 == 0)
        summary = tmp_path / f"cut{k}.json"
        assert cli("run", SCENARIO, "--resume", path, "--quiet", "--summary", summary) == 0
        recs = read_journal(path)
        got = [(b["step"], b["tag"], b["z_rad"]) for b in recs if b["kind"] == "bearing"]
        assert got == full_b, (cut, full_journal[cut]["kind"])  # the same bearings, none repeated
        assert [r["kind"] for r in recs].count("resume") == 1 and recs[-1]["kind"] == "run_end"
        res = recs[-1]["summary"]
        assert res["tags"]["a"]["estimate_xy_m"] == end["tags"]["a"]["estimate_xy_m"]  # bit for bit
        assert res["tags"]["a"]["cov_m2"] == end["tags"]["a"]["cov_m2"]
        assert res["sim_time_s"] == end["sim_time_s"]
        assert res["robots"]["boat1"]["bearings"] == end["robots"]["boat1"]["bearings"]
        assert res["robots"]["boat1"]["energy_wh"] == pytest.approx(end["robots"]["boat1"]["energy_wh"], rel=1e-12)
        assert res["robots"]["boat1"]["distance_m"] == pytest.approx(end["robots"]["boat1"]["distance_m"], rel=1e-12)


def test_resume_refuses_what_it_cannot_continue(tmp_path, full_journal, capsys):
    done = tmp_path / "done.jsonl"
    write_journal(done, full_journal)
    assert cli("run", SCENARIO, "--resume", done) == 2
    assert "the run ended" in capsys.readouterr().err
    part = tmp_path / "part.jsonl"
    write_journal(part, full_journal[:40])
    assert cli("run", SCENARIO, "--resume", part, "--seed", "99") == 2
    assert "seed 5, not 'hil-short' seed 99" in capsys.readouterr().err
    assert cli("run", SCENARIO, "--resume", part, "--journal", tmp_path / "other.jsonl") == 2
    assert "appends to that journal" in capsys.readouterr().err
    assert cli("run", SCENARIO, "--resume", tmp_path / "none.jsonl") == 2
    with pytest.raises(ResumeError, match="not a run journal"):
        write_journal(tmp_path / "bad.jsonl", full_journal[1:5])
        load_resume(tmp_path / "bad.jsonl")
    assert len(read_journal(part)) == 40  # a refused resume leaves the journal alone


def test_resume_point_and_checkpoints(full_journal):
    cps = [r if r["kind"] == "checkpoint" else {"t_s": r["t_s"], "step": r["step"], **r["checkpoint"]}
           for r in full_journal if r["kind"] == "checkpoint" or r.get("checkpoint")]
    # before each waypoint, with each bearing (one record: a crash cannot split them), before going home
    assert [(c["step"], c["state"]["pending"]) for c in cps] == [
        (0, None), (0, []), (1, None), (1, []), (2, None), (2, []), (3, None)]
    truth = cps[1]["truth"]["boat1"]
    assert not truth["moving"] and truth["servo_rad"] in (pytest.approx(math.radians(-180)),
                                                          pytest.approx(math.radians(165)))
    samples = [r for r in full_journal if r["kind"] == "sample"]
    bearing = next(r for r in full_journal if r["kind"] == "bearing")
    first = [s for s in samples if s["sweep_id"] == bearing["sweep_id"]]
    assert len(first) == 24 and first[-1]["t_s"] < bearing["t_s"]  # journaled as taken, before the bearing


def test_keyed_noise_is_the_same_however_time_is_cut():
    world = World(load_scenario(SCENARIO))
    rx = world.robots[0].receiver
    src = [(tag, fish.position_at(0.0), depth) for tag, fish, depth in rx.sources]
    xy = np.array([120.0, 90.0])

    def listen(t0, t1, alpha=0.3):
        return rx.keyed.listen(48.5, t0, t1, src, xy, alpha, rx.antenna, rx.propagation)

    whole_t, whole_r = listen(100.0, 400.0)
    assert whole_t.size > 200
    parts = [listen(a, a + 0.25) for a in np.arange(100.0, 400.0, 0.25)]
    # a pulse straddling a cut is reported by both windows (it overlaps both): keep first starts
    cut_t = np.concatenate([p[0][p[0] >= a] for p, a in zip(parts, np.arange(100.0, 400.0, 0.25))])
    cut_r = np.concatenate([p[1][p[0] >= a] for p, a in zip(parts, np.arange(100.0, 400.0, 0.25))])
    keep = whole_t >= 100.0
    assert np.array_equal(cut_t, whole_t[keep]) and np.array_equal(cut_r, whole_r[keep])
    # another receiver stream hears other noise on the same pulses
    other = KeyedListener(rx.keyed.key ^ 1, rx.model).listen(48.5, 100.0, 400.0, src, xy, 0.3, rx.antenna,
                                                             rx.propagation)
    assert not np.array_equal(other[1][: whole_r.size], whole_r[: other[1].size])


def test_keyed_noise_has_the_generators_statistics():
    ids = np.cumsum(np.full(20000, 0.9091)) + 0.1234
    z = PulseNoise(12345, ids).normal(0.0, 1.0, ids.size)
    u = PulseNoise(12345, ids)
    u.normal(0.0, 1.0, ids.size)
    u = u.random(ids.size)
    assert abs(z.mean()) < 0.03 and abs(z.std() - 1.0) < 0.02 and abs(np.corrcoef(z[:-1], z[1:])[0, 1]) < 0.03
    assert abs(u.mean() - 0.5) < 0.01 and 0.0 < u.min() and u.max() < 1.0
    assert abs(np.corrcoef(z, u)[0, 1]) < 0.03  # two draws of one pulse are independent
    assert np.array_equal(PulseNoise(12345, ids[:50]).normal(0, 1, 50), z[:50])  # a function of the pulse


def test_emulated_receiver_stream_is_the_simulated_receivers_pulses():
    """The HIL RSSI emulator (0.25 s chunks, the servo emulator's angle at each pulse) sends
    exactly what the simulated receiver hears in one dwell at the same place and angle."""
    from twin.emulators.world import EmuWorld

    scenario = load_scenario(SCENARIO)
    sim = World(scenario)
    emu = EmuWorld(scenario, factor=0.02)
    robot = emu.robots["boat1"]
    robot.antenna_angle = lambda t: 0.7
    rx = sim.robots[0].receiver
    body = sim.bodies["boat1"]
    src = [(tag, fish.position_at(0.5 * (200.0 + 260.0)), depth) for tag, fish, depth in rx.sources]
    t_sim, r_sim = rx.keyed.listen(48.5, 200.0, 260.0, src, body.position_at(200.0), body.heading_at(200.0) + 0.7,
                                   rx.antenna, rx.propagation)
    ts, rs = [], []
    for a in np.arange(200.0, 260.0, 0.25):
        t, r = robot.pulses(48.5, a, a + 0.25)
        ts.append(t[t >= a])
        rs.append(r[t >= a])
    keep = t_sim >= 200.0
    assert np.array_equal(np.concatenate(ts), t_sim[keep])
    assert np.allclose(np.concatenate(rs), r_sim[keep], atol=1e-9)


def test_device_errors_are_one_family_and_survive_simpy():
    assert issubclass(ServoStall, DeviceError) and issubclass(ReceiverSilent, DeviceError)
    assert HwDeviceError is DeviceError and issubclass(DeviceTimeout, DeviceError)
    env = simpy.Environment()
    caught = {}

    def fails():
        yield env.timeout(1)
        raise ServoStall("servo: stalled", 1.25, "overload")

    def waits():
        try:
            yield env.process(fails())
        except DeviceError as exc:
            caught["exc"] = exc

    env.run(env.process(waits()))
    exc = caught["exc"]
    assert type(exc) is ServoStall and exc.angle_rad == 1.25 and exc.detail == "overload" and str(exc) == "servo: stalled"


class _StallingServo:
    """A simulated servo that jams on every 5th move (four steps into each sweep)."""

    def __init__(self, inner) -> None:
        self.inner, self.moves = inner, 0
        self.min_angle_rad, self.max_angle_rad = inner.min_angle_rad, inner.max_angle_rad

    def angle(self):
        return self.inner.angle()

    def rotate_to(self, angle_rad):
        self.moves += 1
        if self.moves % 5 == 0:  # each sweep: four steps, then it jams
            ev = self.inner.env.event()
            ev.fail(ServoStall("boat1 servo: stalled on the way to 0 deg: overload", 0.0, "overload"))
            return ev
        return self.inner.rotate_to(angle_rad)


def test_a_failing_device_fails_the_bearing_not_the_mission():
    sink = ListSink()
    world = World(load_scenario(SCENARIO), Telemetry([sink]))
    world.robots[0].servo = _StallingServo(world.robots[0].servo)
    summary = world.run()
    r = summary["robots"]["boat1"]
    n = len(sink.of("bearing"))  # (a scan with the antenna left jammed may not hear the tag)
    assert n >= 2 and r["failed_bearings"] == n and r["bearings"] == 0
    assert r["failed_bearing_reasons"] == {"ServoStall: boat1 servo: stalled on the way to 0 deg: overload": n}
    assert [b["n_samples"] for b in sink.of("bearing")] == [4] * n  # what came before the stall is kept
    assert sum("bearing on a failed: ServoStall" in r["text"] for r in sink.of("log")) == n
    assert [p["why"] for p in sink.of("plan")] == [f"scripted waypoint {i}" for i in (1, 2, 3)]

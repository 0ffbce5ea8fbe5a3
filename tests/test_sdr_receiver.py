"""The SDR receiver: ``receiver.fidelity: iq`` in the sim, the device on sources, RTL-SDR."""

import math
from pathlib import Path

import numpy as np
import pytest
import simpy

from twin.bearing import BearingParams, fit_anchor, fit_bearing, measure_bearing
from twin.devices import Receiver
from twin.scenario import load_scenario, parse_override
from twin.sdr.detector import DetectorConfig
from twin.sdr.device import SdrReceiver, TuningPlan
from twin.sdr.rtlsdr import RtlSdrSource, open_rtlsdr
from twin.sdr.source import ArraySource, SourceError
from twin.sdr.synth import FrontEnd, Scene, TruePulse, synthesize
from twin.sim.iq_receiver import IQSimReceiver
from twin.world import World

DATA = Path(__file__).parent / "data"


def world(fidelity: str, *sets: str) -> World:
    path = DATA / "sdr.yaml"
    overrides = [parse_override(f"robots[0].receiver.fidelity={fidelity}", str(path))]
    overrides += [parse_override(s, str(path)) for s in sets]
    return World(load_scenario(path, overrides=overrides))


def bearing(w: World, f: float):
    robot = w.robots[0]
    proc = w.env.process(measure_bearing(w.env, robot, f, BearingParams()))
    w.env.run(proc)
    return proc.value


def axial_deg(a: float, b: float) -> float:
    d = (a - b) % math.pi
    return math.degrees(min(d, math.pi - d))


def test_iq_fidelity_hears_the_analytic_pulses_at_their_level():
    """One dwell at a standing robot: the same true pulses reach both receivers; the IQ
    chain's levels are within the analytic model's level noise (1.5 dB) plus a margin."""
    wa, wi = world("analytic", "robots[0].receiver.rssi_noise_db=0", "robots[0].receiver.miss_prob=0"), world("iq")
    assert isinstance(wi.robots[0].receiver, IQSimReceiver) and not isinstance(wa.robots[0].receiver, IQSimReceiver)
    assert isinstance(wi.robots[0].receiver, Receiver)
    for w in (wa, wi):
        w.robots[0].servo.rotate_to(math.atan2(30, 30))  # loop towards tag a
        w.env.run(5.0)
    ea, ei = wa.robots[0].receiver.listen(48.5, 12.0), wi.robots[0].receiver.listen(48.5, 12.0)
    wa.env.run(ea)
    wi.env.run(ei)
    a, i = ea.value, ei.value
    assert a.t_start_s == i.t_start_s and len(a.pulses) >= 10
    assert abs(i.noise_floor_dbm - -125.0) < 0.5
    assert len(i.pulses) == len(a.pulses)
    for p, q in zip(a.pulses, i.pulses):
        assert abs(p.t_s - q.t_s) < 0.003
        assert abs(p.rssi_dbm - q.rssi_dbm) < 1.0


def test_a_bearing_through_the_iq_chain_agrees_with_the_analytic_one():
    """The same sweep (24 angles x 3 s) through both chains, on two tags: the bearings
    agree within the bearing noise (15 deg, thesis ch 2)."""
    wa, wi = world("analytic"), world("iq")
    for f in (48.5, 48.51):
        ba, bi = bearing(wa, f), bearing(wi, f)
        assert ba.ok and bi.ok, (ba.reason, bi.reason)
        assert axial_deg(ba.z_rad, bi.z_rad) < 15.0
    assert wi.robots[0].receiver.windows >= 48


def test_fidelity_is_validated():
    from twin.scenario.errors import ScenarioError

    with pytest.raises(ScenarioError, match="receiver.fidelity"):
        world("fast")
    with pytest.raises(ScenarioError, match="sample_rate_hz"):
        world("iq", "robots[0].receiver.sdr.sample_rate_hz=1000")


@pytest.fixture(scope="module")
def recorded():
    rng = np.random.default_rng(5)
    front = FrontEnd(sample_rate_hz=100e3)
    truth = [TruePulse("a", 48.51, 0.5 + k / 1.1, 0.02, -100.0) for k in range(10)]
    truth += [TruePulse("b", 48.49, 0.8 + k / 1.1, 0.02, -105.0) for k in range(10)]
    return truth, synthesize(front, 48.5, 0.0, int(10 * 100e3), Scene(truth), rng), front


def test_device_on_a_replayed_recording_and_its_live_recording(tmp_path, recorded):
    from twin.sdr.sigmf_io import RecordingWriter, open_recording

    truth, x, front = recorded
    env = simpy.Environment()
    src = ArraySource(x, 100e3, 48.5)
    writer = RecordingWriter(tmp_path / "live", 100e3, 48.5, "cf32_le", front.calibration_db)
    rx = SdrReceiver(env, src, [48.49, 48.51], DetectorConfig(calibration_db=front.calibration_db), fixed_tuning=True,
                     recorder=writer, names={48.49: "b", 48.51: "a"})
    assert isinstance(rx, Receiver)

    def mission():
        got = []
        for f in (48.51, 48.49, 48.51):
            got.append((yield rx.listen(f, 2.5)))
        return got

    proc = env.process(mission())
    env.run(proc)
    for lst in proc.value:
        want = [p for p in truth if p.frequency_mhz == lst.frequency_mhz
                and lst.t_start_s < p.t_s + 0.02 and p.t_s < lst.t_start_s + lst.dwell_s]
        assert len(lst.pulses) == len(want) > 0
        assert all(abs(p.t_s - w.t_s) < 0.003 and abs(p.rssi_dbm - w.power_dbm) < 1.0 for p, w in zip(lst.pulses, want))
        assert abs(lst.noise_floor_dbm - -125.0) < 0.5
    meta = rx.close_recording()
    rec = open_recording(meta)
    assert len(rec.segments()) == 3 and rec.tag_frequencies_mhz() == [48.49, 48.51]
    det = rec.annotated("detection")  # every channel of the tuning, each window
    assert len(det) == sum(len(lst.pulses) for lst in proc.value) + sum(
        1 for p in truth for lst in proc.value if p.frequency_mhz != lst.frequency_mhz
        and lst.t_start_s - 0.04 < p.t_s < lst.t_start_s + lst.dwell_s + 0.04)
    bad = env.process(mission())
    with pytest.raises(SourceError, match=r"no samples for 5 s after the window \(the source has them up to 10.000 s"):
        env.run(bad)


def test_device_refuses_what_it_cannot_hear(recorded):
    truth, x, front = recorded
    env = simpy.Environment()
    rx = SdrReceiver(env, ArraySource(x, 100e3, 48.5), [48.51], fixed_tuning=True)
    with pytest.raises(SourceError, match="not in the receiver's tag list"):
        env.run(rx.listen(48.7, 1.0))
    rx2 = SdrReceiver(env, ArraySource(x, 100e3, 48.5), [48.51, 48.9])  # wants a second tuning
    assert len(set(rx2.plan.centers.values())) == 2
    with pytest.raises(SourceError, match="cannot retune"):
        env.run(rx2.listen(48.9, 1.0))


def test_tuning_plan_covers_a_48_50_mhz_list_with_few_tunings():
    freqs = [48.012 + 0.141 * k for k in range(15)]  # scenarios/default.yaml
    plan = TuningPlan(freqs, 2.4e6)
    centers = sorted(set(plan.centers.values()))
    assert len(centers) == 2  # 14 tags in 1.83 MHz, then carp15
    for f in freqs:
        off = abs(f - plan.center_for(f)) * 1e6
        assert 2000.0 < off <= 0.4 * 2.4e6 - 2500.0


class FakeDongle:
    """Stands in for ``rtlsdr.RtlSdr`` (no dongle here): the attributes and read_samples."""

    def __init__(self, x):
        self.x, self.i = x, 0
        self.sample_rate = self.center_freq = self.gain = 0.0
        self.freq_correction = 0

    def read_samples(self, n):
        import time

        time.sleep(0.001)
        out = self.x[self.i: self.i + n]
        if len(out) < n:
            raise OSError("LIBUSB_ERROR_NO_DEVICE")
        self.i += n
        return out

    def close(self):
        pass


def test_rtlsdr_source_buffers_and_times_blocks(recorded):
    """The source's buffering and timing with a stand-in dongle; the real one only as far
    as opening (below)."""
    truth, x, front = recorded
    clock_t = [0.0]
    dev = FakeDongle(x.astype(np.complex128))
    src = RtlSdrSource(dev, lambda: clock_t[0] if False else dev.i / 100e3, sample_rate_hz=100e3, center_mhz=48.5,
                       block=10_000)
    import time

    deadline = time.monotonic() + 10
    while src.available_until() < 5.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    w, t_first = src.window(1.0, 2.0)
    i0 = int(round(t_first * 100e3))
    assert np.array_equal(w, x[i0: i0 + len(w)]) and t_first <= 1.0 and t_first + len(w) / 100e3 >= 2.0
    src.tune(48.6)
    assert dev.center_freq == 48.6e6
    with pytest.raises(SourceError):
        src.window(1.0, 2.0)  # before the retune
    while src.error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    with pytest.raises(SourceError, match="stream stopped"):
        src.available_until()
    src.close()


def test_rtlsdr_open_fails_clearly_without_a_dongle():
    """The real pyrtlsdr when installed (the ``sdr`` extra): no dongle on this machine."""
    try:
        import rtlsdr  # noqa: F401
    except ImportError:
        with pytest.raises(SourceError, match="pyrtlsdr cannot be loaded"):
            open_rtlsdr()
        return
    with pytest.raises(SourceError, match="RTL-SDR: no dongle at index 0"):
        open_rtlsdr(0)


def test_rig_sdr_receiver_replays_a_recording(tmp_path, recorded):
    """``transport: sdr, sdr_source: sigmf`` as the hardware runtime builds it."""
    from types import SimpleNamespace

    from hardware.rig import ReceiverRig
    from hardware.runtime import HardwareRun
    from twin.scenario.errors import FieldError
    from twin.sdr.sigmf_io import open_recording, write_recording

    truth, x, front = recorded
    write_recording(tmp_path / "field", x, 100e3, 48.5, "ci16_le")
    cfg = ReceiverRig(transport="sdr", sdr_source="sigmf", recording="field.sigmf-meta", record_to="live",
                      calibration_db=front.calibration_db)
    cfg.validate()
    closers = []
    env = simpy.Environment()
    scenario = load_scenario(DATA / "sdr.yaml")
    fake = SimpleNamespace(scenario=scenario, env=env, rig=SimpleNamespace(base_dir=tmp_path),
                           bridge=SimpleNamespace(on_close=closers.append))
    rx = HardwareRun._sdr_receiver(fake, cfg, (48.51,))
    ev = rx.listen(48.51, 3.0)
    env.run(ev)
    want = [p for p in truth if p.frequency_mhz == 48.51 and p.t_s < 3.0]
    assert len(ev.value.pulses) == len(want) and abs(ev.value.pulses[0].rssi_dbm - -100.0) < 1.0
    for fn in closers:
        fn()
    assert len(open_recording(tmp_path / "live").segments()) == 1
    with pytest.raises(FieldError, match="needs a recording"):
        ReceiverRig(transport="sdr", sdr_source="sigmf").validate()


def fit_disagreement_deg(angles, levels, noise_db: float, bp: BearingParams, q: float = 0.999, n: int = 1000,
                         keep_anchor: bool = True) -> float:
    """How far (deg, the ``q`` quantile) a sweep's fit moves when its levels (dB) move by
    ``noise_db`` rms, independently per angle, over the draws whose fit keeps its anchor
    (``keep_anchor``; else over every draw whose fit succeeds), seeded: the same sweep, the
    same answer. Two chains whose levels differ by that much disagree by less on this
    sweep, but 1 time in 1/(1 - q): on a flat or ragged sweep far more than the bearing
    noise (a sweep of a HIL run: 28 deg at 1.4 dB)."""
    rng = np.random.default_rng(0)
    angles, levels = np.asarray(angles, dtype=float), np.asarray(levels, dtype=float)
    heard = np.isfinite(levels)
    z0, a0 = fit_bearing(angles, levels, bp).z_rad, fit_anchor(angles[heard], levels[heard], bp)
    moved = []
    for _ in range(n):
        v = levels + rng.normal(0.0, noise_db, len(levels))
        z = fit_bearing(angles, v, bp).z_rad
        if z is not None and (not keep_anchor
                              or axial_deg(fit_anchor(angles[heard], v[heard], bp), a0) <= bp.step_deg + 1e-6):
            moved.append(axial_deg(z, z0))
    return float(np.quantile(moved, q)) if moved else 90.0


def test_fit_disagreement_is_small_on_a_clean_sweep_and_large_on_a_flat_one():
    bp = BearingParams()
    angles = np.radians(np.arange(-180.0, 166.0, 15.0))
    clean = -100.0 + 10.0 * np.cos(angles - 0.3) ** 2
    assert fit_disagreement_deg(angles, clean, 1.0, bp) < 10.0
    flat = -100.0 + 1.5 * np.cos(angles - 0.3) ** 2
    assert fit_disagreement_deg(angles, flat, 1.0, bp) > 15.0


@pytest.mark.skipif(__import__("shutil").which("gpsd") is None, reason="Debian's gpsd is not installed")
def test_hil_bearing_through_the_sdr_chain_agrees_with_the_analytic_chain():
    """``twin hil`` with ``hardware/rigs/emulators_sdr.yaml``: the rig's SDR receiver and
    the real detector on the emulated world's samples take whole bearings (24 angles) at
    two waypoints. The analytic receiver's pulses over the same windows (the same keyed
    pulses with its level noise and misses, kept by the emulated SDR) give each angle's
    level within the analytic model's level noise, and, fitted the same way, the same
    bearing: within the bearing noise (15 deg), or on a sweep whose fit the chains' ~1 dB
    level difference moves farther, within how far it moves it 1 time in 1000
    (``fit_disagreement_deg``; the wall-clock timing picks each run's pulses, and 1 sweep
    in a few dozen was that ragged: 24 deg apart seen under load). Where both chains'
    fits centre on the same peak (fit anchors, the strongest orientations, at most a step
    apart) that quantile is over the draws that keep the anchor; on a broad peak the
    ~1 dB moves the strongest orientation (72 vs -149 deg seen, fits 10 deg apart) and
    it is over all draws. A fit may fail on either chain (a peak outside the fit window:
    about 1 sweep in 15 over the wire, whose timing picks the pulses), so of the two
    sweeps at least one must be compared."""
    from hardware.rig import load_rig
    from twin.emulators.hil import run_hil
    from twin.record.telemetry import ListSink, Telemetry

    sink = ListSink()
    rig = load_rig(Path(__file__).parents[1] / "hardware" / "rigs" / "emulators_sdr.yaml")
    scenario = load_scenario(DATA / "hil.yaml", [parse_override("mission.params.waypoints=[[110, 80], [190, 80]]",
                                                                "test")])
    served = {}
    summary = run_hil(scenario, rig, factor=0.05, telemetry=Telemetry([sink]),
                      inspect=lambda s: served.update(src=s.rssi["boat1"]))
    assert summary["aborted"] is None
    det = sink.of("detection")
    assert det and det[0]["tag"] == "a" and -119.0 < det[0]["rssi_dbm"] < -60.0  # the scan heard it
    bearings = sink.of("bearing")
    assert [b["tag"] for b in bearings] == ["a", "a"], [r["text"] for r in sink.of("log")]
    clock = summary["mission_clock"]
    offset = clock["env_t_s"] - clock["mission_t_s"]  # env time of mission time 0
    analytic = served["src"].analytic
    keys = np.array(list(analytic), dtype=float).reshape(-1, 2)
    vals = np.array(list(analytic.values()), dtype=float)
    bp = BearingParams.for_robot(scenario.robots[0])
    compared = []
    for b in bearings:
        sweep = [r for r in sink.of("sample") if r["sweep_id"] == b["sweep_id"]]
        assert len(sweep) == b["n_samples"] == 24
        levels, diffs = [], []
        for r in sweep:
            w0 = r["t_s"] - offset
            mine = (np.abs(keys[:, 0] - 48.5) < 1e-6) & (keys[:, 1] > w0 - 0.02) & (keys[:, 1] < w0 + bp.dwell_s)
            levels.append(float(vals[mine].mean()) if mine.sum() >= bp.min_pulses else math.nan)
            if r["rssi_dbm"] is not None and not math.isnan(levels[-1]):
                diffs.append(r["rssi_dbm"] - levels[-1])
        assert sum(not math.isnan(v) for v in levels) >= 18  # the analytic chain heard most angles too
        assert len(diffs) >= 18 and abs(float(np.mean(diffs))) < 1.0 and float(np.std(diffs)) < 2.0, diffs
        angles = np.array([r["bearing_world_rad"] for r in sweep])
        fit = fit_bearing(angles, levels, bp)
        iq_levels = np.array([math.nan if r["rssi_dbm"] is None else r["rssi_dbm"] for r in sweep])
        anchors = [fit_anchor(angles[np.isfinite(v)], v[np.isfinite(v)], bp) for v in (iq_levels, np.array(levels))]
        same_peak = None not in anchors and axial_deg(*anchors) <= bp.step_deg + 1e-6
        bound = None
        if b["ok"] and fit.z_rad is not None:
            dz = axial_deg(fit.z_rad, b["z_rad"])
            bound = max(15.0, fit_disagreement_deg(angles, iq_levels, float(np.std(diffs)), bp, keep_anchor=same_peak))
            assert dz < bound, (dz, bound, levels, [r["rssi_dbm"] for r in sweep])
            compared.append(dz)
        iq = b["reason"] if not b["ok"] else f"{math.degrees(b['z_rad']):.1f} deg"
        an = fit.reason if fit.z_rad is None else f"{math.degrees(fit.z_rad):.1f} deg"
        print(f"\nHIL SDR bearing {iq}, analytic chain on the same windows {an}; per-angle level IQ - analytic "
              f"{np.mean(diffs):+.2f} +- {np.std(diffs):.2f} dB; fit anchors "
              f"{', '.join('-' if x is None else f'{math.degrees(x):.0f}' for x in anchors)} deg"
              + ("" if bound is None else f"; bound {bound:.1f} deg"))
    assert compared, [(b["ok"], b["reason"]) for b in bearings]

"""The bearing procedure over the device interfaces (thesis ch 2, 5.1): the sweep's peak is
at the true bearing or its twin, the sweep is timed like the field's, and a sweep that
hears nothing (or too little) returns no bearing."""

import math
from dataclasses import replace

import numpy as np
import pytest

from twin.bearing import BearingParams, fit_bearing
from twin.calibration import CalibrationSetup, CalTag, Harness
from twin.physics.antenna import LoopAntenna
from twin.physics.propagation import Propagation
from twin.physics.receiver import ReceiverModel


def axis_error_deg(z: float, truth: float) -> float:
    return math.degrees((z - truth + math.pi / 2) % math.pi - math.pi / 2)


def ideal_setup(**kw) -> CalibrationSetup:
    """No multipath, shadowing, fading, RSSI noise, misses or false alarms."""
    base = dict(
        propagation=Propagation(shadowing_sigma_db=0.0, fading_sigma_db=0.0),
        antenna=LoopAntenna(multipath=0.0),
        receiver=ReceiverModel(rssi_noise_db=0.0, miss_prob=0.0, false_alarm_rate_hz=0.0, quantization_db=0.0),
        tags=[CalTag(48.5, (0.0, 0.0), 1.0)],
    )
    base.update(kw)
    return CalibrationSetup(**base)


STATIONS = [(r * math.cos(a), r * math.sin(a), h) for r, a, h in
            [(20, 0.3, 0.0), (35, 2.0, 1.0), (50, -2.5, -2.0), (15, -0.9, 3.0), (45, 1.2, -0.7)]]


def test_ideal_sweep_peaks_on_the_true_bearing_or_its_twin():
    h = Harness(ideal_setup())
    for x, y, heading in STATIONS:
        truth = math.atan2(-y, -x)  # robot -> tag at the origin
        res = h.bearing(x, y, heading)
        assert res.ok, res.reason
        assert abs(axis_error_deg(res.z_rad, truth)) < 1.0
        near = min(abs(math.remainder(res.z_rad - truth, 2 * math.pi)),
                   abs(math.remainder(res.z_twin_rad - truth, 2 * math.pi)))
        assert math.degrees(near) < 1.0
        assert abs(math.remainder(res.z_twin_rad - res.z_rad, 2 * math.pi)) == pytest.approx(math.pi)
        assert -math.pi <= res.z_rad < math.pi and -math.pi <= res.z_twin_rad < math.pi


def test_front_back_ratio_picks_the_front():
    h = Harness(ideal_setup(antenna=LoopAntenna(multipath=0.0, front_back_db=8.0)))
    for x, y, heading in STATIONS:
        truth = math.atan2(-y, -x)
        res = h.bearing(x, y, heading)
        assert res.ok
        assert abs(math.degrees(math.remainder(res.z_rad - truth, 2 * math.pi))) < 2.0


def test_noisy_sweep_still_peaks_near_the_truth_or_twin():
    h = Harness(CalibrationSetup(tags=[CalTag(48.5, (0.0, 0.0), 1.0)], seed=3))
    errs = []
    for k in range(30):
        a = 2 * math.pi * k / 30
        res = h.bearing(30 * math.cos(a), 30 * math.sin(a), 0.5 * k)
        if res.ok:
            errs.append(axis_error_deg(res.z_rad, a + math.pi))
    assert len(errs) >= 25
    assert np.all(np.abs(errs) < 60) and np.median(np.abs(errs)) < 15


def test_samples_timing_and_sweep_shape():
    h = Harness(ideal_setup())
    res = h.bearing(30.0, 0.0, 0.4)
    assert len(res.samples) == 24
    servo = [s.servo_rad for s in res.samples]
    assert np.allclose(np.abs(np.diff(servo)), math.radians(15))
    assert min(servo) == pytest.approx(-math.pi) and max(servo) == pytest.approx(math.pi - math.radians(15))
    for s in res.samples:
        assert s.angle_world_rad == pytest.approx(math.remainder(0.4 + s.servo_rad, 2 * math.pi))
        assert 3 <= s.n_pulses <= 4  # 3 s dwell at 1.1 Hz
    assert res.sensor_pose.x_m == 30.0 and res.sensor_pose.heading_rad == 0.4
    assert 60.0 <= res.duration_s <= 120.0
    first_end = servo[-1]
    res2 = h.bearing(30.0, 0.0, 0.4)  # the next sweep comes back: no long initial move
    assert res2.samples[0].servo_rad == pytest.approx(first_end)
    assert [s.servo_rad for s in res2.samples] == servo[::-1]
    assert res2.t_start_s == pytest.approx(res.t_start_s + res.duration_s)
    assert res2.duration_s < res.duration_s  # the first one had to reach a limit first
    assert res2.duration_s == pytest.approx(24 * (3.0 + 0.03) + 23 * (0.25 + 0.5))


def test_out_of_range_returns_no_bearing():
    h = Harness(CalibrationSetup(tags=[CalTag(48.5, (0.0, 0.0), 1.0)],
                                 receiver=ReceiverModel(false_alarm_rate_hz=0.0)))
    res = h.bearing(800.0, 0.0, 0.0)
    assert not res.ok and res.z_rad is None and res.z_twin_rad is None
    assert res.reason.startswith("no pulses heard")
    assert res.peak_rssi_dbm is None and all(math.isnan(s.rssi_dbm) for s in res.samples)
    assert 60.0 <= res.duration_s <= 120.0  # the whole sweep was spent listening
    with pytest.raises(ValueError):
        res.as_measurement()


def test_false_alarms_alone_do_not_make_a_bearing():
    h = Harness(CalibrationSetup(tags=[CalTag(48.5, (0.0, 0.0), 1.0)],
                                 receiver=ReceiverModel(false_alarm_rate_hz=0.05)), )
    outcomes = [h.bearing(800.0, 0.0, 0.0) for _ in range(5)]
    assert any(sum(s.n_pulses for s in r.samples) > 0 for r in outcomes)  # it did hear noise
    for r in outcomes:
        assert not r.ok and r.z_rad is None
        assert r.reason.startswith(("too few angles heard", "no pulses heard"))


def test_edge_of_range_fails_with_a_reason():
    h = Harness(CalibrationSetup(tags=[CalTag(48.5, (0.0, 0.0), 1.0)], seed=2))
    results = [h.bearing(95.0 * math.cos(a), 95.0 * math.sin(a), a) for a in np.linspace(0, 6, 10)]
    failed = [r for r in results if not r.ok]
    assert failed, "a tag at its detection range should not give 10 good bearings out of 10"
    for r in failed:
        assert r.z_rad is None and r.reason
        assert r.reason.split(":")[0] in ("too few angles heard", "weak peak", "flat sweep", "fit failed",
                                          "no pulses heard")


def test_fit_bearing_on_exact_patterns():
    ant = LoopAntenna()
    a = np.radians(np.arange(-180, 165.1, 15))
    for fit in ("poly", "trig"):
        for t in np.radians(np.arange(-90, 91, 7.0)):
            r = ant.gain_db(a - t) - 100.0
            z = fit_bearing(a, r, BearingParams(fit=fit)).z_rad
            assert abs(axis_error_deg(z, t)) < 0.5
    # nulls unheard (nan): still fine
    t = math.radians(33.0)
    r = ant.gain_db(a - t) - 100.0
    r[r < -110.0] = np.nan
    assert abs(axis_error_deg(fit_bearing(a, r).z_rad, t)) < 0.5
    # flat: no maximum, no bearing
    assert fit_bearing(a, np.full(a.size, -100.0)).z_rad is None
    assert fit_bearing(a, np.full(a.size, np.nan)).z_rad is None


def test_flat_sweep_is_refused():
    h = Harness(ideal_setup(antenna=LoopAntenna(multipath=0.0, null_depth_db=1.0)))
    res = h.bearing(30.0, 0.0, 0.0)
    assert not res.ok and res.reason.startswith("flat sweep") and res.z_rad is None


def test_as_measurement_is_ambiguous():
    res = Harness(ideal_setup()).bearing(20.0, 10.0, 0.0)
    m = res.as_measurement()
    assert m.ambiguous and m.z_rad == res.z_rad and (m.x_m, m.y_m) == (20.0, 10.0)
    assert m.sigma_rad == pytest.approx(math.pi / 12)


def test_params_are_checked():
    with pytest.raises(ValueError):
        BearingParams(fit="spline")
    with pytest.raises(ValueError):
        BearingParams(dwell_s=0.0)
    assert replace(BearingParams(), step_deg=30.0).step_deg == 30.0

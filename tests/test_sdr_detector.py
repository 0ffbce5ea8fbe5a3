"""The SDR pulse detector on synthesized IQ (twin.sdr.detector, twin.sdr.synth).

Samples at a reduced rate (100 kS/s: the detector's 1 kHz channels are the same at any
rate that holds the tags), a few tens of seconds each.
"""

import math

import numpy as np
import pytest

from twin.sdr.detector import DetectorConfig, PulseDetector, detect_chunks
from twin.sdr.synth import Carrier, FrontEnd, Scene, TruePulse, clipped_fraction, synthesize

FS = 100e3
FC = 48.5
TAGS = [48.49, 48.51, 48.52]
FLOOR = -125.0


def schedule(rng, f, t_end, power, period=1 / 1.1, jitter=0.02, miss=0.0, tag="t", phase=0.3):
    """Pulse starts with period jitter, some left out (missing pulses)."""
    out = []
    for k in range(int(t_end / period)):
        t = phase + k * period + rng.uniform(-jitter, jitter)
        if t + 0.03 < t_end and rng.random() >= miss:
            out.append(TruePulse(tag, f, t, 0.02, power(k)))
    return out


def match(found, truth, tol_s=0.004):
    """For each true pulse the detection on its frequency within tol_s, or None."""
    out = []
    for p in truth:
        cands = [d for d in found if d.frequency_mhz == p.frequency_mhz and abs(d.t_s - p.t_s) < tol_s]
        out.append(cands[0] if cands else None)
    return out


@pytest.fixture(scope="module")
def mixed():
    """30 s, three tags with jitter, 15 % missing pulses, SNR from -5 to 30 dB."""
    rng = np.random.default_rng(3)
    front = FrontEnd(sample_rate_hz=FS)
    truth = []
    for j, f in enumerate(TAGS):
        truth += schedule(rng, f, 30.0, lambda k: FLOOR + rng.uniform(-5.0, 30.0), miss=0.15, tag=f"t{j}", phase=0.2 + 0.3 * j)
    x = synthesize(front, FC, 0.0, int(30 * FS), Scene(truth), rng)
    det = PulseDetector(FS, FC, TAGS, DetectorConfig(calibration_db=front.calibration_db))
    return truth, x, det, det.detect(x)


def test_pulses_above_10_db_snr_are_detected_at_the_analytic_level(mixed):
    truth, x, det, found = mixed
    strong = [(p, d) for p, d in zip(truth, match(found, truth)) if p.power_dbm - FLOOR > 10.0]
    assert len(strong) > 40
    hit = [(p, d) for p, d in strong if d is not None]
    assert len(hit) / len(strong) >= 0.95
    for p, d in hit:
        analytic = 10 * math.log10(10 ** (p.power_dbm / 10) + 10 ** (FLOOR / 10))  # twin.physics.receiver.receive
        assert abs(d.mean_db - analytic) < 1.0, (p, d)
        assert abs(d.noise_db - FLOOR) < 0.5
        assert abs(d.snr_db - (p.power_dbm - FLOOR)) < 1.0
        assert abs(d.width_s - 0.02) < 0.002
        assert d.peak_db >= d.mean_db - 0.5
        assert abs(d.t_s - p.t_s) < 0.002


def test_no_detection_off_the_pulses(mixed):
    truth, x, det, found = mixed
    matched = {id(d) for d in match(found, truth) if d is not None}
    assert [d for d in found if id(d) not in matched] == []


def test_chunked_detection_equals_one_call(mixed):
    truth, x, det, found = mixed
    assert detect_chunks(lambda a, n: x[a: a + n], len(x), det, chunk_s=4.0) == found


def test_false_alarms_on_noise_and_cw_interferers_under_one_per_minute():
    """Two minutes of noise with a carrier in one channel, one 1.5 kHz off another's
    centre, and one switching on and off in the third: no pulse may be reported."""
    rng = np.random.default_rng(8)
    front = FrontEnd(sample_rate_hz=FS)
    carriers = [Carrier(48.49, -105.0), Carrier(48.5115, -110.0),
                Carrier(48.52, -100.0, t_on_s=20.0, t_off_s=50.0), Carrier(48.52, -100.0, t_on_s=80.0, t_off_s=80.5)]
    det = PulseDetector(FS, FC, TAGS, DetectorConfig(calibration_db=front.calibration_db))
    found = []
    for k in range(4):  # 30 s at a time: memory
        x = synthesize(front, FC, 30.0 * k, int(30 * FS), Scene([], carriers), rng)
        found += det.detect(x, 30.0 * k)
    per_channel_per_minute = len(found) / len(TAGS) / 2.0
    assert per_channel_per_minute < 1.0, found


def test_pulses_on_top_of_a_carrier_are_still_detected():
    rng = np.random.default_rng(9)
    front = FrontEnd(sample_rate_hz=FS)
    truth = schedule(rng, 48.51, 20.0, lambda k: -95.0)
    x = synthesize(front, FC, 0.0, int(20 * FS), Scene(truth, [Carrier(48.5105, -110.0)]), rng)
    det = PulseDetector(FS, FC, [48.51], DetectorConfig(calibration_db=front.calibration_db))
    found = det.detect(x)
    got = match(found, truth)
    assert sum(d is not None for d in got) >= 0.95 * len(truth)
    assert len(found) == sum(d is not None for d in got)
    assert all(abs(d.noise_db - 10 * math.log10(10 ** -11 + 10 ** -12.5)) < 0.5 for d in found)  # carrier + noise


def test_width_test_rejects_long_and_short_bursts():
    rng = np.random.default_rng(10)
    front = FrontEnd(sample_rate_hz=FS)
    bursts = [TruePulse("long", 48.51, 1.0 + 1.5 * k, 0.08, -100.0) for k in range(6)]
    bursts += [TruePulse("short", 48.51, 1.5 + 1.5 * k, 0.004, -100.0) for k in range(6)]
    right = [TruePulse("right", 48.51, 1.25 + 1.5 * k, 0.02, -100.0) for k in range(6)]
    x = synthesize(front, FC, 0.0, int(11 * FS), Scene(bursts + right), rng)
    found = PulseDetector(FS, FC, [48.51], DetectorConfig(calibration_db=front.calibration_db)).detect(x)
    assert sorted(round(d.t_s, 2) for d in found) == sorted(round(p.t_s, 2) for p in right)


def test_oscillator_offset_drift_and_8_bit_adc():
    """25 ppm (1.2 kHz at 48.5 MHz) and 500 Hz of tag drift stay in the 5 kHz channel; an
    8-bit ADC at a well-set gain costs no pulse."""
    rng = np.random.default_rng(11)
    front = FrontEnd(sample_rate_hz=FS, ppm=25.0, bits=8, gain_db=45.0)
    truth = schedule(rng, 48.51, 15.0, lambda k: -105.0, tag="d")
    x = synthesize(front, FC, 0.0, int(15 * FS), Scene(truth, drift_hz={"d": 500.0}), rng)
    assert np.all(np.abs(x.real * 128 - np.round(x.real * 128)) < 1e-3)  # quantised
    found = PulseDetector(FS, FC, [48.51], DetectorConfig(calibration_db=front.calibration_db)).detect(x)
    got = match(found, truth)
    assert all(d is not None for d in got)
    assert all(abs(d.mean_db - -105.0) < 1.0 for d in got)


def test_too_much_gain_clips_and_the_level_saturates():
    rng = np.random.default_rng(12)
    front = FrontEnd(sample_rate_hz=FS, gain_db=60.0)  # 0 dBFS = -90 dBm
    truth = schedule(rng, 48.51, 6.0, lambda k: -70.0)
    x = synthesize(front, FC, 0.0, int(6 * FS), Scene(truth), rng)
    assert clipped_fraction(x) > 0.005
    found = PulseDetector(FS, FC, [48.51], DetectorConfig(calibration_db=front.calibration_db)).detect(x)
    assert found and all(d.peak_db < -85.0 for d in found)  # 20 dB short of the truth: clipped at full scale


def test_frequencies_outside_the_band_are_refused():
    with pytest.raises(ValueError, match="outside the usable band"):
        PulseDetector(FS, FC, [48.6])
    with pytest.raises(ValueError):
        DetectorConfig(width_tolerance=(1.2, 2.0))

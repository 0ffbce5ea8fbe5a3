"""SigMF recordings (twin.sdr.sigmf_io, the ``sigmf`` package) and ``twin iq``."""

import json
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.sdr.detector import DetectorConfig, PulseDetector, detect_chunks
from twin.sdr.sigmf_io import RecordingError, open_recording, pulse_annotation, tag_annotation, write_recording
from twin.sdr.synth import FrontEnd, Scene, TruePulse, synthesize

FS = 100e3
FC = 48.5
DATA = Path(__file__).parent / "data"


def run_cli(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(21)
    truth = [TruePulse("a", 48.51, 0.4 + k / 1.1 + rng.uniform(-0.02, 0.02), 0.02, -110.0 + 2 * (k % 5)) for k in range(8)]
    truth += [TruePulse("b", 48.49, 0.7 + k / 1.1, 0.02, -100.0) for k in range(8)]
    front = FrontEnd(sample_rate_hz=FS)
    x = synthesize(front, FC, 0.0, int(8 * FS), Scene(truth), rng)
    return truth, x, front


def _det(front, freqs=(48.49, 48.51)):
    return PulseDetector(FS, FC, list(freqs), DetectorConfig(calibration_db=front.calibration_db))


@pytest.mark.parametrize("datatype", ["cf32_le", "ci16_le"])
def test_round_trip_gives_the_same_detections(tmp_path, scene, datatype):
    truth, x, front = scene
    ann = [tag_annotation(n, f, 5000.0, len(x)) for n, f in (("a", 48.51), ("b", 48.49))]
    ann += [pulse_annotation("pulse", p.tag, p.frequency_mhz, p.t_s, p.width_s, FS, 5000.0, power_dbm=p.power_dbm)
            for p in truth]
    meta = write_recording(tmp_path / "rec", x, FS, FC, datatype, ann, front.calibration_db)
    assert meta == tmp_path / "rec.sigmf-meta" and (tmp_path / "rec.sigmf-data").stat().st_size == len(x) * (8 if datatype == "cf32_le" else 4)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.sigmf-data", "rec.sigmf-meta"]  # no leftovers
    rec = open_recording(tmp_path / "rec.sigmf-data")
    assert (rec.sample_rate_hz, rec.center_mhz, rec.sample_count, rec.datatype) == (FS, FC, len(x), datatype)
    assert rec.calibration_db == front.calibration_db and rec.tag_frequencies_mhz() == [48.49, 48.51]
    assert len(rec.annotated("pulse")) == len(truth)
    direct = _det(front).detect(x)
    replayed = detect_chunks(rec.read, rec.sample_count, _det(front), chunk_s=3.0)
    assert len(direct) == len(truth)
    if datatype == "cf32_le":
        assert replayed == direct
    else:  # 16-bit quantisation: the same pulses, levels to a hundredth of a dB
        assert [(d.frequency_mhz, round(d.t_s, 4)) for d in replayed] == [(d.frequency_mhz, round(d.t_s, 4)) for d in direct]
        assert max(abs(a.mean_db - b.mean_db) for a, b in zip(direct, replayed)) < 0.05


@pytest.mark.parametrize("datatype", ["ci16_le", "cf32_le"])
def test_a_foreign_recording_is_read_and_detected(tmp_path, scene, capsys, datatype):
    """Plain numpy samples and hand-written metadata, as another tool would leave them
    (no twin extension, no checksum): levels in dBFS."""
    truth, x, front = scene
    if datatype == "ci16_le":
        raw = np.empty(2 * len(x), "<i2")
        raw[0::2] = np.round(x.real * 32767)
        raw[1::2] = np.round(x.imag * 32767)
    else:
        raw = x.astype("<c8")
    raw.tofile(tmp_path / "other.sigmf-data")
    (tmp_path / "other.sigmf-meta").write_text(json.dumps({
        "global": {"core:datatype": datatype, "core:sample_rate": FS, "core:version": "1.0.0"},
        "captures": [{"core:sample_start": 0, "core:frequency": FC * 1e6}], "annotations": []}))
    out_json = tmp_path / "p.json"
    code, out, err = run_cli(["iq", "detect", str(tmp_path / "other.sigmf-meta"), "--frequency-mhz", "48.51",
                              "--frequency-mhz", "48.49", "--json", str(out_json)], capsys)
    assert code == 0, err
    assert "levels in dBFS" in out and "48.510000 MHz: 8 pulses" in out and "48.490000 MHz: 8 pulses" in out
    got = json.loads(out_json.read_text())
    assert got["units"] == "dBFS" and len(got["pulses"]) == 16
    assert set(got["pulses"][0]) == {"frequency_mhz", "t_s", "peak_db", "mean_db", "noise_db", "snr_db", "width_s"}
    for p in truth:
        d = min((q for q in got["pulses"] if q["frequency_mhz"] == p.frequency_mhz), key=lambda q: abs(q["t_s"] - p.t_s))
        assert abs(d["t_s"] - p.t_s) < 0.002
        dbfs = p.power_dbm - front.calibration_db
        assert abs(d["mean_db"] - dbfs) < 1.0 and abs(d["width_s"] - 0.02) < 0.002


def test_detect_errors_are_one_line(tmp_path, scene, capsys):
    truth, x, front = scene
    code, out, err = run_cli(["iq", "detect", str(tmp_path / "none.sigmf-meta"), "--frequency-mhz", "48.5"], capsys)
    assert code == 2 and err.count("\n") == 1 and "no such recording" in err
    write_recording(tmp_path / "r", x, FS, FC, "ci16_le")
    code, out, err = run_cli(["iq", "detect", str(tmp_path / "r.sigmf-meta"), "--frequency-mhz", "49.0",
                              "--json", str(tmp_path / "o.json")], capsys)
    assert code == 2 and err.count("\n") == 1 and "outside the usable band" in err
    assert not (tmp_path / "o.json").exists()
    code, out, err = run_cli(["iq", "detect", str(tmp_path / "r.sigmf-meta")], capsys)
    assert code == 2 and "no --frequency-mhz given and no tag annotations" in err
    (tmp_path / "bad.sigmf-meta").write_text("{not json")
    (tmp_path / "bad.sigmf-data").write_bytes(b"")
    code, out, err = run_cli(["iq", "detect", str(tmp_path / "bad.sigmf-meta"), "--frequency-mhz", "48.5"], capsys)
    assert code == 2 and err.count("\n") == 1 and "not a readable SigMF recording" in err
    with pytest.raises(RecordingError, match="complex"):
        raw = tmp_path / "real"
        np.zeros(10, "<f4").tofile(str(raw) + ".sigmf-data")
        Path(str(raw) + ".sigmf-meta").write_text(json.dumps({"global": {"core:datatype": "rf32_le", "core:sample_rate": 1.0,
                                                                          "core:version": "1.0.0"}, "captures": [], "annotations": []}))
        open_recording(str(raw) + ".sigmf-meta")


def test_synth_writes_what_the_robot_would_record_and_detect_finds_it(tmp_path, capsys):
    out = tmp_path / "boat"
    argv = ["iq", "synth", str(DATA / "sdr.yaml"), "--robot", "boat1", "--duration-s", "4", "--out", str(out),
            "--sample-rate-hz", "100000", "--center-mhz", "48.5"]
    code, text, err = run_cli(argv, capsys)
    assert code == 0, err
    assert "3 tags in the band (a, b, c)" in text
    first = (tmp_path / "boat.sigmf-data").read_bytes()
    code, _, _ = run_cli(argv, capsys)
    assert (tmp_path / "boat.sigmf-data").read_bytes() == first  # same scenario and seed, same samples
    rec = open_recording(out)
    truth = rec.annotated("pulse")
    assert rec.tag_frequencies_mhz() == [48.5, 48.51, 48.53] and len(truth) >= 9
    code, text, err = run_cli(["iq", "detect", str(out) + ".sigmf-meta", "--json", str(tmp_path / "d.json")], capsys)
    assert code == 0, err
    assert "levels in dBm" in text
    found = json.loads((tmp_path / "d.json").read_text())["pulses"]
    heard = [a for a in truth if a["twin:power_dbm"] > -115.0]  # SNR above 10 dB
    assert heard
    for a in heard:
        d = [q for q in found if q["frequency_mhz"] == a["twin:frequency_mhz"] and abs(q["t_s"] - a["twin:t_s"]) < 0.003]
        assert len(d) == 1
        analytic = 10 * np.log10(10 ** (a["twin:power_dbm"] / 10) + 10 ** (-125 / 10))
        assert abs(d[0]["mean_db"] - analytic) < 1.0


def test_synth_errors(tmp_path, capsys):
    code, _, err = run_cli(["iq", "synth", str(DATA / "sdr.yaml"), "--robot", "nobody", "--duration-s", "1",
                            "--out", str(tmp_path / "x")], capsys)
    assert code == 2 and "no such robot" in err
    code, _, err = run_cli(["iq", "synth", str(DATA / "sdr.yaml"), "--robot", "boat1", "--duration-s", "1",
                            "--out", str(tmp_path / "x"), "--sample-rate-hz", "20000", "--center-mhz", "49.5"], capsys)
    assert code == 2 and "no tag within" in err
    assert list(tmp_path.iterdir()) == []


def test_synth_sweep_records_a_bearing_that_detect_fits(tmp_path, capsys):
    """``--sweep``: the antenna turns as in the robot's bearings (24 angles of 15 deg from
    the limit nearest --servo-deg, 3 s each, the servo's moves between); each dwell is
    annotated. ``twin iq detect`` fits a bearing per full sweep from its detections; the
    same fit on the recording's true pulses (the analytic chain's pulses, without its
    receiver) agrees within the bearing noise, and both point along the tag's axis."""
    import math

    from twin.bearing import BearingParams, fit_bearing
    from twin.sdr.record import dwell_levels
    from twin.sdr.sweep import ServoSweep

    out = tmp_path / "sweep"
    scenario = DATA / "sdr.yaml"
    code, text, err = run_cli(["iq", "synth", str(scenario), "--robot", "boat1", "--duration-s", "100", "--sweep",
                               "--sample-rate-hz", "50000", "--out", str(out)], capsys)
    assert code == 0, err
    rec = open_recording(out)
    dwells = rec.annotated("dwell")
    first = [a for a in dwells if a["twin:sweep"] == 0]
    assert len(first) == 24 and f"{len(dwells)} sweep dwells" in text
    servo = [a["twin:servo_deg"] for a in first]
    assert servo[0] == pytest.approx(165.0) and np.allclose(np.diff(servo), -15.0)  # from the limit nearest 0 deg
    assert all(a["twin:dwell_s"] == 3.0 for a in first)
    starts = np.array([a["twin:t_s"] for a in first])
    from twin.scenario import load_scenario
    from twin.sim import kinds

    rc = load_scenario(scenario).robots[0]
    move = kinds.servo(rc).move_time(0.0, math.radians(15.0))
    assert np.allclose(np.diff(starts), 3.0 + move)  # a dwell, then the next step's move and settle
    assert ServoSweep.for_robot(rc, 0.0, 100.0).sweep_s() == pytest.approx(starts[-1] + 3.0)
    code, text, err = run_cli(["iq", "detect", str(out) + ".sigmf-meta", "--json", str(tmp_path / "d.json")], capsys)
    assert code == 0, err
    assert "bearings per sweep" in text
    bearings = json.loads((tmp_path / "d.json").read_text())["bearings"]
    (iq,) = [b for b in bearings if b["frequency_mhz"] == 48.5 and b["sweep"] == 0]
    assert iq["angles"] == 24 and iq["z_deg"] is not None, iq
    # the true pulses of the recording (the analytic chain's, before the receiver) the same way
    true = [type("P", (), {"t_s": a["twin:t_s"], "width_s": 0.02, "frequency_mhz": a["twin:frequency_mhz"],
                           "mean_db": a["twin:power_dbm"]}) for a in rec.annotated("pulse")]
    rows = dwell_levels(first, true, 48.5)[0]
    fit = fit_bearing([r[0] for r in rows], [r[1] for r in rows], BearingParams())

    def axial(a, b):
        d = (a - b) % 180.0
        return min(d, 180.0 - d)

    assert axial(iq["z_deg"], math.degrees(fit.z_rad)) < 15.0  # within the bearing noise (thesis ch 2)
    to_tag = math.degrees(math.atan2(110 - 80, 130 - 100))  # boat1 at (100, 80), tag a at (130, 110)
    assert axial(iq["z_deg"], to_tag) < 30.0  # the site's multipath moves it, not beyond 2 sigma

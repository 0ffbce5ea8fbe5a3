"""Calibration (thesis ch 2, Fig 3.3): bearings at known tag positions come out zero-mean,
near-Gaussian with sigma near 15 deg and take 1-2 minutes, from the physics; the figures
move the right way when noise, dwell or step change; and ``twin calibrate`` reports them."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import stats

from twin.bearing import BearingParams
from twin.calibration import CalibrationSetup, run_calibration
from twin.physics.antenna import LoopAntenna
from twin.physics.receiver import ReceiverModel

TRIALS = 300


@pytest.fixture(scope="module")
def default():
    return run_calibration(CalibrationSetup(seed=0), TRIALS)


def sigma(res) -> float:
    return float(np.std(res.errors_deg, ddof=1))


def test_default_sigma_mean_and_duration_in_thesis_ranges(default):
    s = default.summary()
    assert s["trials"] == TRIALS
    assert s["failed"] <= 0.15 * TRIALS  # bearings 10-60 m from the tag mostly succeed
    assert 10.0 <= s["bearing_error_sigma_deg"] <= 20.0
    assert 12.5 <= s["bearing_error_sigma_deg"] <= 17.5  # near 15 deg, not just inside the band
    assert abs(s["bearing_error_mean_deg"]) < 2.5  # zero mean: about 3 standard errors
    d = s["duration_s"]
    assert 60.0 <= d["min"] <= d["median"] <= d["max"] <= 120.0


def test_default_error_is_near_gaussian(default):
    e = default.errors_deg
    assert stats.normaltest(e).pvalue > 0.01
    assert stats.shapiro(e).pvalue > 0.01
    assert abs(stats.skew(e)) < 0.4 and abs(stats.kurtosis(e)) < 1.0
    # and not an artefact of a heavy centre: about 68% within one sigma
    assert 0.6 < np.mean(np.abs(e - e.mean()) < e.std()) < 0.76


def test_more_rssi_noise_bigger_sigma(default):
    noisy = run_calibration(CalibrationSetup(seed=0, receiver=ReceiverModel(rssi_noise_db=6.0)), TRIALS)
    assert sigma(noisy) > sigma(default) + 1.5


def test_longer_dwell_longer_bearing_not_worse(default):
    long = run_calibration(CalibrationSetup(seed=0, bearing=BearingParams(dwell_s=6.0)), TRIALS)
    assert np.median(long.durations_s) > np.median(default.durations_s) + 60.0
    assert sigma(long) <= sigma(default) + 0.75
    short = run_calibration(CalibrationSetup(seed=0, bearing=BearingParams(dwell_s=1.8, min_pulses=1)), TRIALS)
    assert np.median(short.durations_s) < np.median(default.durations_s) - 25.0
    assert sigma(short) > sigma(default)


def test_coarser_step_shorter_bearing(default):
    coarse = run_calibration(CalibrationSetup(seed=0, bearing=BearingParams(step_deg=30.0)), 120)
    assert np.median(coarse.durations_s) < np.median(default.durations_s) - 30.0
    assert len(coarse.results[0].samples) == 12
    assert 8.0 <= sigma(coarse) <= 22.0


def test_sigma_comes_from_multipath_and_noise(default):
    clean = run_calibration(CalibrationSetup(seed=0, antenna=LoopAntenna(multipath=0.0)), 150)
    assert sigma(clean) < 0.75 * sigma(default)  # the site's scattered waves dominate
    strong = run_calibration(CalibrationSetup(seed=0, antenna=LoopAntenna(multipath=0.6)), 150)
    assert sigma(strong) > sigma(default)


def test_repeated_bearings_from_one_spot_share_a_bias():
    res = run_calibration(CalibrationSetup(seed=1, repeats=4), 240)
    groups = {}
    for i, r in enumerate(res.results):
        if r.ok:
            groups.setdefault(i // 4, []).append(
                math.degrees((r.z_rad - res.true_bearing_rad[i] + math.pi / 2) % math.pi - math.pi / 2))
    full = [np.array(g) for g in groups.values() if len(g) == 4]
    within = np.sqrt(np.mean([np.var(g, ddof=1) for g in full]))
    between = np.std([g.mean() for g in full], ddof=1)
    assert between > 1.5 * within  # the site error repeats; only the RSSI noise does not


def test_summary_json_fields(default):
    s = default.summary()
    json.dumps(s)
    for key in ("trials", "bearing_error_mean_deg", "bearing_error_sigma_deg", "duration_s", "normality"):
        assert key in s
    assert set(s["duration_s"]) >= {"min", "median", "max"}


SCENARIO = """
name: calib
seed: 5
lake:
  season: {season}
  outline: [[-400, -400], [600, -400], [600, 600], [-400, 600]]
tags:
  - {{frequency_mhz: 48.2, position: [0, 0], depth_m: 1.0}}
  - {{frequency_mhz: 48.4, position: [300, 300], depth_m: 1.0}}
robots:
  - name: boat1
    start: {{x_m: 50, y_m: 50}}
"""


def test_cli_calibrate_prints_and_writes_json(tmp_path, capsys):
    from twin.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO.format(season="summer"))
    out = tmp_path / "c.json"
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "60", "--json", str(out), "--mission-runs", "0"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "sigma" in text and "normality" in text and "duration" in text
    data = json.loads(out.read_text())
    assert data["trials"] == 60
    assert 8.0 <= data["bearing_error_sigma_deg"] <= 25.0
    assert abs(data["bearing_error_mean_deg"]) < 6.0
    assert 60.0 <= data["duration_s"]["min"] <= data["duration_s"]["median"] <= data["duration_s"]["max"] <= 120.0
    assert data["setup"]["compass_sigma_deg"] > 0  # the robot's compass is part of the chain


def test_cli_calibrate_winter_and_errors(tmp_path, capsys):
    from twin.cli import main

    path = tmp_path / "w.yaml"
    path.write_text(SCENARIO.format(season="winter"))
    out = tmp_path / "w.json"
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "30", "--json", str(out), "--max-range", "40", "--mission-runs", "0"])
    assert exc.value.code == 0
    data = json.loads(out.read_text())
    assert data["setup"]["propagation"]["ice_m"] == pytest.approx(0.4)
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "0"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(tmp_path / "missing.yaml")])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--robot", "nobody"])
    assert exc.value.code == 2
    # every station beyond range: no bearing succeeds, exit 1, still a report
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "3", "--min-range", "700", "--max-range", "800"])
    assert exc.value.code == 1
    assert "0 ok" in capsys.readouterr().out


def test_setup_from_scenario_uses_the_robot_config(tmp_path):
    from twin.calibration import setup_from_scenario
    from twin.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO.format(season="summer"))
    sc = load_scenario(path, overrides=[("robots[0].servo.step_deg", 30.0), ("robots[0].receiver.dwell_s", 2.0),
                                        ("robots[0].antenna.front_back_db", 3.0)])
    s = setup_from_scenario(sc)
    assert s.bearing.step_deg == 30.0 and s.bearing.dwell_s == 2.0
    assert s.servo.step_rad == pytest.approx(math.radians(30.0))
    assert s.antenna.front_back_db == 3.0
    assert [t.xy_m for t in s.tags] == [(0.0, 0.0), (300.0, 300.0)]
    assert replace(s, seed=9).seed == 9


def test_seen_error_is_the_true_error_without_gps_and_grows_with_it_close_in():
    """The estimator's view: against the reported pose. Without GPS error it is the
    sensor's own error exactly; 5 m from a tag 2.5 m of GPS error alone is ~20 deg."""
    near = ((0, 5.0),)
    exact = run_calibration(CalibrationSetup(seed=3, stations=near), 60)
    assert np.array_equal(exact.seen_errors_deg, exact.errors_deg)
    gps = run_calibration(CalibrationSetup(seed=3, stations=near, gps_sigma_m=2.5), 60)
    assert np.array_equal(gps.errors_deg, exact.errors_deg)  # same stations, same sensor draws
    extra = math.sqrt(max(sigma_of(gps.seen_errors_deg) ** 2 - sigma_of(gps.errors_deg) ** 2, 0.0))
    assert 10.0 < extra < 45.0  # atan(2.5 / 5) = 27 deg; a Gauss-Markov draw per bearing
    assert set(np.round(gps.range_m, 9)) == {5.0}


def sigma_of(e) -> float:
    return float(np.std(e, ddof=1))


def test_stations_from_pairs_and_by_range_counts():
    res = run_calibration(CalibrationSetup(seed=2, stations=((0, 8.0), (1, 45.0), (2, 90.0))), 45)
    s = res.summary()
    assert set(np.round(res.range_m, 9)) <= {8.0, 45.0, 90.0}
    bins = {(b["min_m"], b["max_m"]): b for b in s["by_range"]}
    r = np.asarray(res.range_m)
    assert bins[(0.0, 10.0)]["trials"] == int(np.sum(r == 8.0))
    assert bins[(30.0, 60.0)]["trials"] == int(np.sum(r == 45.0))
    assert bins[(60.0, None)]["trials"] == int(np.sum(r == 90.0))
    assert sum(b["trials"] for b in s["by_range"]) == 45
    ok = res.ok
    assert bins[(60.0, None)]["failure_rate"] == pytest.approx(float(np.mean(~ok[r == 90.0])))
    # each station's tag: tag 0 at 8 m, tag 1 at 45 m
    for (tx, ty), rr in zip(res.tag_xy_m, r):
        assert (tx, ty) == res.setup.tags[{8.0: 0, 45.0: 1, 90.0: 2}[round(rr, 9)]].xy_m


def test_cli_calibrate_estimator_view_uses_the_missions_ranges(tmp_path, capsys):
    from twin.calibration import mission_stations
    from twin.cli import main
    from twin.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO.format(season="summer"))
    stations, bearings = mission_stations(load_scenario(path), 1)
    assert len(stations) == len(bearings) > 0
    out = tmp_path / "c.json"
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "20", "--json", str(out)])
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    view = data["estimator_view"]
    assert "as the estimator sees it" in text and "the mission itself" in text
    assert view["mission"]["bearings"] == len(bearings)
    assert view["mission"]["failed"] == sum(not b["ok"] for b in bearings)
    assert view["setup"]["gps_sigma_m"] == pytest.approx(2.5)  # the robot's GPS
    ranges = sorted(r for _, r in stations)
    assert view["range_m"]["min"] >= ranges[0] - 1e-9 and view["range_m"]["max"] <= ranges[-1] + 1e-9
    assert view["error_against"].startswith("reported pose") and data["error_against"] == "true position"
    assert exc.value.code == (0 if data["ok"] else 1)


def test_cli_calibrate_procedure_table(tmp_path, capsys):
    from twin.cli import main

    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO.format(season="summer"))
    out = tmp_path / "t.json"
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--trials", "12", "--mission-runs", "0", "--steps", "15,30",
              "--dwells", "1,3", "--max-range", "30", "--json", str(out)])
    assert exc.value.code == 0
    rows = json.loads(out.read_text())["procedure_table"]
    assert [(r["step_deg"], r["dwell_s"]) for r in rows] == [(15, 1), (15, 3), (30, 1), (30, 3)]
    assert rows[0]["pulses_per_angle"] == pytest.approx(1.1)
    # 24 angles x (dwell + 0.03 s tune) + 23 moves of 0.75 s; 12 angles + 11 moves of 1 s
    assert rows[1]["duration_s"] == pytest.approx(24 * 3.03 + 23 * 0.75, abs=3.0)
    assert rows[3]["duration_s"] == pytest.approx(12 * 3.03 + 11 * 1.0, abs=3.0)
    # a 1 s dwell hears one pulse an angle, too few to count (min_pulses 2): more refusals
    assert rows[0]["failure_rate"] > rows[1]["failure_rate"]
    assert "servo step x dwell" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(path), "--steps", "15"])
    assert exc.value.code == 2


def test_quick_bearings_whatif_takes_the_time_it_states():
    """The what-if's header promises a bearing time; the procedure it sets takes that long."""
    import re
    from pathlib import Path

    from twin.calibration import setup_from_scenario
    from twin.scenario import load_scenario

    root = Path(__file__).resolve().parents[1]
    path = root / "scenarios/whatif/quick_bearings.yaml"
    quick_s, default_s = map(float, re.search(r"about (\d+) s instead of (\d+) s", path.read_text()).groups())
    for file, stated in ((path, quick_s), (root / "scenarios/default.yaml", default_s)):
        setup = setup_from_scenario(load_scenario(file), min_range_m=15.0, max_range_m=25.0)
        d = np.median(run_calibration(setup, 4).durations_s)
        assert d == pytest.approx(stated, rel=0.05)

"""Tracking a swimming tag (twin.missions.tracking, twin.estimation.tracking): the filter
alone, the controller on the swimming carp against beta-cautious, its errors, the evader
in the world and the recording."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from twin.estimation.tracking import TrackingFilter
from twin.physics.fish import FishMotion, random_walk_q
from twin.rng import stream
from twin.scenario import ScenarioError, load_scenario, load_scenario_text
from twin.world import run

ROOT = Path(__file__).resolve().parents[1]
CARP = ROOT / "scenarios" / "whatif" / "swimming_carp.yaml"
LAKE = shapely.Polygon([(0, 0), (1000, 0), (1000, 600), (0, 600)])
CHI2_2_95 = 5.991464547107979
SEEDS = (1, 2, 3, 4)  # the first four; bench_tracking.py runs more


def test_predict_adds_the_walks_q_and_the_drift():
    f = TrackingFilter([500.0, 300.0], 4.0 * np.eye(2), q_m2_s=0.2, drift_sigma_mps=0.0, n_particles=20000,
                       rng=stream(1, "pf"))
    f.predict(500.0)
    assert np.allclose(f.covariance(), (4.0 + 0.2 * 500.0) * np.eye(2), rtol=0.05, atol=2.0)
    with pytest.raises(ValueError, match="back in time"):
        f.predict(100.0)
    g = TrackingFilter([500.0, 300.0], 4.0 * np.eye(2), drift_sigma_mps=0.1, drift_tau_s=1e9, n_particles=20000,
                       rng=stream(1, "pf"))
    m, P = g.forecast(300.0)  # the linear forecast of the drift's spread: (0.1 x 300)^2 more
    g.predict(300.0)
    assert np.allclose(g.covariance(), P, rtol=0.1, atol=20.0)
    assert np.allclose(P, (4 + 900) * np.eye(2), rtol=0.1, atol=20.0)


def test_an_ambiguous_bearing_keeps_both_halves_until_a_second_one_decides():
    f = TrackingFilter([500.0, 300.0], 50.0**2 * np.eye(2), n_particles=8000, rng=stream(2, "pf"))
    f.update(0.0, (500.0, 300.0), sigma_rad=math.radians(5), ambiguous=True)  # the east-west line through it
    east = f.x[:, 0] > 500.0
    assert 0.4 < float(f.w[east].sum()) < 0.6  # both halves held
    f.update(math.pi / 2, (560.0, 200.0), sigma_rad=math.radians(5), ambiguous=True)  # north-south line at x = 560
    assert math.dist(f.estimate(), (560.0, 300.0)) < 5.0 and np.linalg.eigvalsh(f.covariance())[-1] < 15.0**2


def test_failed_bearings_push_the_cloud_out_of_hearing():
    f = TrackingFilter([500.0, 300.0], 40.0**2 * np.eye(2), n_particles=8000, rng=stream(3, "pf"))
    f.no_bearing((500.0, 300.0), 40.0, 90.0, 0.05)
    r = np.hypot(f.x[:, 0] - 500.0, f.x[:, 1] - 300.0)
    assert float(f.w[r < 40.0].sum()) < 0.1
    far = f.heaviest_sector((500.0, 300.0))
    assert math.dist(far, (500.0, 300.0)) > 40.0


def test_filter_alone_follows_a_drifting_fish_consistently():
    """Abstract setting: bearings every 100 s from 40 m around the forecast; NEES against
    chi-square(2) pooled over 8 seeds x 40 bearings."""
    sig = math.radians(16)
    nees, err = [], []
    for seed in range(8):
        fish = FishMotion((300.0, 300.0), LAKE, "drift", 0.03, 60.0, stream(seed, "fish", "t"),
                          sites=[(800.0, 350.0)], cruise_mps=0.12, max_speed_mps=0.3)
        noise = stream(seed, "noise")
        f = TrackingFilter([310.0, 290.0], 30.0**2 * np.eye(2), q_m2_s=random_walk_q(0.03, 60, 0.3),
                           drift_sigma_mps=0.1, max_speed_mps=0.3, sigma_rad=sig, n_particles=2000,
                           in_water=lambda x, y: shapely.contains_xy(LAKE, x, y),
                           rng=stream(seed, "pf"))
        for k in range(40):
            t = 100.0 * (k + 1)
            m, _ = f.forecast(t)
            s = m + 40.0 * np.array([math.cos(0.9 * k), math.sin(0.9 * k)])
            x = fish.position_at(t)
            z = (math.atan2(x[1] - s[1], x[0] - s[0]) + noise.normal(0, sig)) % math.pi
            f.update(z, s, ambiguous=True, t_s=t)
            e = f.estimate() - x
            nees.append(float(e @ np.linalg.solve(f.covariance(), e)))
            err.append(float(np.hypot(*e)))
    nees = np.array(nees)
    assert np.mean(nees[nees.size // 4:]) < 3.0 and np.mean(nees > CHI2_2_95) < 0.08
    assert np.median(err) < 20.0 and np.percentile(err, 95) < 60.0


@pytest.fixture(scope="module")
def carp_runs():
    return {(mode, seed): run(load_scenario(CARP, overrides=[("mission.params.mode", mode)], seed=seed))
            for seed in SEEDS for mode in ("track", "beta-cautious")}


def test_the_tracker_stays_with_a_swimming_carp_where_beta_cautious_diverges(carp_runs):
    way, finals, beta = [], [], []
    for seed in SEEDS:
        tr = carp_runs["track", seed]
        t = tr["tracking"]
        assert t["status"].startswith("handed over"), (seed, t["status"])
        assert t["handover"]["speed_mps"] < 0.05 and t["handover"]["slow_for_s"] >= 900.0
        rows = [e for e in t["estimates"] if e["source"] == "tracker"]
        assert len(rows) == t["lag"]["tracker"]["estimates"] > 30
        assert all(0.0 < e["age_s"] < 60.0 for e in rows)  # reported within a minute of the sweep's middle
        way += rows
        finals.append(tr["tags"]["carp1"])
        b = carp_runs["beta-cautious", seed]
        assert b["tracking"]["lag"]["beta-cautious"]["estimates"] >= 3
        beta.append(b["tags"]["carp1"])
    err = np.array([e["error_m"] for e in way])
    nees = np.array([e["nees"] for e in way])
    assert np.median(err) < 12.0 and np.percentile(err, 95) < 30.0  # bounded while it swims 500 m
    assert np.mean(nees) < 2.5 and np.mean(nees > CHI2_2_95) < 0.08  # not over-confident (chi-square 2 dof)
    assert all(f["localized"] and f["error_m"] < 10.0 and f["nees"] < 13.8 for f in finals)
    # beta-cautious on the same carp: it "localizes" a fix far from the fish, or gives up
    bad = [b for b in beta if (b["localized"] and b["error_m"] > 15.0) or not b["localized"]]
    assert len(bad) == len(SEEDS)
    assert np.mean([b["nees"] for b in beta]) > 13.8


def test_a_tracking_run_is_the_same_bit_for_bit(carp_runs):
    again = run(load_scenario(CARP, seed=SEEDS[0]))
    first = carp_runs["track", SEEDS[0]]
    for k in ("tracking", "tags", "robots", "sim_time_s", "events"):
        assert again[k] == first[k], k


def test_twin_run_prints_how_far_the_tracker_lagged(carp_runs):
    from twin.record.summary import format_summary

    s = carp_runs["track", SEEDS[0]]
    lag = s["tracking"]["lag"]["tracker"]
    text = format_summary(s)
    assert f"tracking carp1 (track): {s['tracking']['status']}" in text
    assert (f"  tracker: {lag['estimates']} estimates, error median {lag['median_error_m']:.1f} m, "
            f"max {lag['max_error_m']:.1f} m") in text
    assert "handed over at" in text and "  beta-cautious:" in text


BASE = CARP.read_text()


@pytest.mark.parametrize("edit, where", [
    (("  params:\n", "  params:\n    mode: chase\n"), "mission.params.mode"),
    (("    prior_xy_m: [165, 235]   # where it was last known\n", ""), "mission.params.prior_xy_m"),
    (("    prior_sigma_m: 30\n", "    prior_sigma_m: 30\n    max_range_m: 10\n"), "mission.params.max_range_m"),
    (("      model: drift\n", "      model: evader\n      strategy: zigzag\n"), "tags[0].motion.strategy"),
])
def test_bad_tracking_input_is_one_line(edit, where):
    with pytest.raises(ScenarioError) as exc:
        load_scenario_text(BASE.replace(*edit), file="carp.yaml")
    msg = str(exc.value)
    assert msg.startswith("carp.yaml:") and f": {where}" in msg and "\n" not in msg


def test_the_evader_flees_the_tracking_boat_and_stays_in_the_water():
    text = BASE.replace("      model: drift\n      sites: [[650, 300]]\n",
                        "      model: evader\n      strategy: away\n      flee_range_m: 60\n")
    s = run(load_scenario_text(text, file="evader.yaml", seed=2), until_s=2400.0)
    t = s["tracking"]
    start = np.array([150.0, 250.0])
    trail = np.array([e["true_xy_m"] for e in t["estimates"]])
    assert shapely.contains_xy(shapely.Polygon([(0, 0), (900, 0), (900, 500), (0, 500)]), trail[:, 0], trail[:, 1]).all()
    assert math.dist(trail[-1], start) > 100.0  # 2400 s at up to 0.12 m/s from a boat never 60 m away
    assert t["lag"]["tracker"]["estimates"] >= 10


def test_a_tracking_run_is_recorded_and_reads_back(tmp_path):
    from rrd_content import component, rows
    from twin.record.rerun_recorder import RerunRecorder
    from twin.record.telemetry import ListSink, Telemetry

    path = tmp_path / "track.rrd"
    sink = ListSink()
    tel = Telemetry([RerunRecorder(str(path)), sink])
    s = run(load_scenario(CARP, seed=SEEDS[0]), telemetry=tel, until_s=1500.0)
    tel.close()
    got = rows(path)
    n = sum(r["kind"] == "estimate" for r in sink.records)
    assert n == len(s["tracking"]["estimates"]) >= 5
    marks = component(got["local/tags/carp1/estimate"], "positions")
    assert len(marks) == n
    assert marks[-1][0] == pytest.approx(s["tracking"]["estimates"][-1]["mean_xy_m"], abs=1e-2)
    truth = component(got["local/tags/carp1/truth"], "positions")
    assert len(truth) > 20  # the swimming carp drawn at every motion step

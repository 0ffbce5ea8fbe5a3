"""beta-cautious in the abstract setting (Algorithm 5.1) and the ``twin study`` CLI."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

pytest.importorskip("twin.estimation")

from twin import bounds as B  # noqa: E402
from twin.missions.beta_cautious_core import (  # noqa: E402
    next_measurement_location,
    simulate_abstract,
    stop_reached,
    target_sigma_m,
)

SIG = math.radians(15.0)
P0 = 100.0**2 * np.eye(2)


def test_next_location_geometry():
    P = np.array([[90.0**2, 0.0], [0.0, 40.0**2]])  # major axis x
    xy, info = next_measurement_location([10.0, 20.0], P, [10.0, -500.0], 0.1, SIG)
    r = B.range_constraint_m(90.0, 0.1, SIG)
    assert info.range_m == pytest.approx(r)
    # perpendicular to the major axis (along y), the candidate closer to the robot
    assert xy == pytest.approx([10.0, 20.0 - r])
    assert info.chosen == 1 and not info.isotropic
    # the innovation variance from there is sigma_beta^2 (Lemma 5.1)
    assert info.expected_S_rad2 == pytest.approx(B.sigma_beta_rad(0.1) ** 2)
    # rotated covariance: the point stays perpendicular to the major eigenvector
    th = 0.7
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    xy2, info2 = next_measurement_location([0.0, 0.0], R @ P @ R.T, [300.0, 300.0], 0.1, SIG)
    u = np.array([math.cos(th), math.sin(th)])
    assert abs(float(xy2 @ u)) < 1e-9
    assert np.linalg.norm(xy2) == pytest.approx(r)
    # isotropic: the point lies towards the robot
    xy3, info3 = next_measurement_location([0.0, 0.0], P0, [220.0, 0.0], 0.1, SIG)
    assert info3.isotropic and xy3 == pytest.approx([B.range_constraint_m(100.0, 0.1, SIG), 0.0])


def test_stop_rule():
    assert target_sigma_m(P0, 0.1) == pytest.approx(10.0)
    assert target_sigma_m(P0, 0.1, precision_m=3.0) == 3.0
    assert stop_reached(np.diag([9.9**2, 1.0]), 10.0)
    assert not stop_reached(np.diag([1.0, 10.1**2]), 10.0)


def test_single_run_matches_lemmas():
    rng = np.random.default_rng(5)
    r = simulate_abstract(rng, [30.0, -40.0], [0.0, 0.0], P0, [220.0, 0.0], 0.1, 0.1, SIG, 120.0)
    q2 = B.variance_factor_per_measurement(0.1, SIG)
    assert r.n_measurements == B.n_measurements(0.1, 0.1, SIG) == 4
    # two measurements per axis: the covariance is exactly q^4 Sigma_0 (Lemma 5.2)
    assert r.final_cov == pytest.approx(q2**2 * P0, rel=1e-9, abs=1e-9)
    assert r.d_s0_s1_m == pytest.approx(220.0 - B.range_constraint_m(100.0, 0.1, SIG))
    assert r.time_s == pytest.approx(4 * 120.0 + r.travel_m)
    assert r.bound_s == pytest.approx(B.t_upper_s(100.0, 0.1, 0.1, SIG, 120.0, r.d_s0_s1_m))
    assert r.bound_ok and r.stopped == "precision"
    assert r.locations_xy_m.shape == (4, 2) and r.estimates_xy_m.shape == (5, 2)
    assert np.all((r.bearings_rad >= 0.0) & (r.bearings_rad < math.pi))  # ambiguous lines


def test_theorem_5_1_holds_over_seeded_trials():
    """Zero violations of Theorem 5.1 over 200 seeded trials per beta."""
    for beta in (0.01, 0.1, 0.3):
        rng = np.random.default_rng(1234)
        worst = 0.0
        for _ in range(200):
            x = rng.normal(0.0, 100.0, 2)
            r = simulate_abstract(rng, x, [0.0, 0.0], P0, [220.0, 0.0], beta, 0.1, SIG, 120.0)
            assert r.bound_ok, (beta, r.time_s, r.bound_s)
            assert r.n_measurements <= r.bound_n
            worst = max(worst, r.time_s / r.bound_s)
        assert worst < 1.0
    # anisotropic prior, odd start, other speed and precision request
    rng = np.random.default_rng(7)
    P = np.array([[120.0**2, 2000.0], [2000.0, 50.0**2]])
    for _ in range(100):
        x = rng.multivariate_normal([5.0, 5.0], P)
        r = simulate_abstract(rng, x, [5.0, 5.0], P, [-150.0, 300.0], 0.1, 0.1, SIG, 60.0, speed_mps=0.5,
                              precision_m=8.0)
        assert r.bound_ok and r.n_measurements <= r.bound_n
        assert math.sqrt(np.linalg.eigvalsh(r.final_cov).max()) <= 8.0 + 1e-9


def test_compare_filters_and_omniscient():
    rng = np.random.default_rng(3)
    r = simulate_abstract(rng, [50.0, 80.0], [0.0, 0.0], P0, [220.0, 0.0], 0.01, 0.1, SIG, 120.0,
                          compare=("mhekf", "gsf"), omniscient=True)
    assert set(r.errors_by_filter) == {"ekf", "mhekf", "gsf", "omniscient"}
    assert all(len(v) == r.n_measurements + 1 for v in r.errors_by_filter.values())
    assert r.same_hypothesis in (True, False)


def test_study_cli_small(tmp_path, capsys):
    from twin.cli import study

    p = argparse.ArgumentParser(prog="twin")
    study.register(p.add_subparsers(dest="command"))
    args = p.parse_args(["study", "beta-cautious", "--trials", "8", "--out", str(tmp_path), "--workers", "1"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "wall time" in out and "violations" in out
    d = json.loads((tmp_path / "beta-cautious.json").read_text())
    for k in ("trials", "bound_violations", "measurements_median", "ratio_observed", "ratio_theory",
              "final_error_median_by_beta"):
        assert k in d
    assert d["trials"] == 8 and d["bound_violations"] == 0
    assert d["ratio_theory"] == pytest.approx(B.beta_cautious_bounds().C_eq5_15)
    assert set(d["final_error_median_by_beta"]) == {"ekf", "mhekf", "gsf", "omniscient"}
    assert (tmp_path / "beta-cautious.png").stat().st_size > 10_000
    lines = (tmp_path / "beta-cautious.csv").read_text().splitlines()
    assert len(lines) == 1 + 8 * d["configurations"] and "bound_s" in lines[0]
    # --physics: clear message, non-zero exit, when the world is not there
    args = p.parse_args(["study", "beta-cautious", "--physics", "--out", str(tmp_path)])
    if not study._world_available():
        assert args.func(args) == 2
        assert "needs the simulated world" in capsys.readouterr().err

"""Closed-form bounds (twin.bounds) and the ``twin bounds`` CLI."""

from __future__ import annotations

import argparse
import itertools
import json
import math

import numpy as np
import pytest

from twin import bounds as B

SIG = math.pi / 12  # 15 deg, section 5.5
T51 = dict(beta=0.1, gamma=0.1, sigma_rad=SIG, sigma0_m=100.0, r0_m=220.0, t_m_s=120.0)


# ---------------------------------------------------------------- hand-computed values
def test_sigma_beta_table_5_1():
    # Phi^-1(0.95) = 1.6448536; pi / (2 * 1.6448536) = 0.9549764
    assert B.sigma_beta_rad(0.1) == pytest.approx(0.9549764, rel=1e-6)
    assert B.sigma_beta_rad(0.05) == pytest.approx(math.pi / (2 * 1.9599640), rel=1e-6)


def test_lemma_5_3_n():
    ratio = B.sigma_beta_rad(0.1) ** 2 / SIG**2  # 13.306..
    assert ratio == pytest.approx(13.30599, rel=1e-4)
    assert B.n_measurements_continuous(0.1, 0.1, SIG) == pytest.approx(4 * math.log(10) / math.log(ratio))
    assert B.n_measurements_continuous(0.1, 0.1, SIG) == pytest.approx(3.55857, rel=1e-5)
    assert B.n_measurements(0.1, 0.1, SIG) == 4
    # beta = 0.01: sigma_beta = 0.60983, ratio 5.4262, N = 5.45 -> 6
    assert B.n_measurements(0.01, 0.1, SIG) == 6
    # a loose request needs one measurement per axis
    assert B.n_measurements(0.5, 0.5, SIG) == 2


def test_eq_5_7_range_and_lemma_5_2_factor():
    sb = B.sigma_beta_rad(0.1)
    r = B.range_constraint_m(100.0, 0.1, SIG)
    assert r == pytest.approx(100.0 / math.sqrt(sb**2 - SIG**2))
    assert r == pytest.approx(108.886, rel=1e-5)
    # Eq 5.2 reduces to Eq 5.7 at alpha = pi/2
    assert B.min_range_m(100.0**2, 50.0**2, math.pi / 2, 0.1, SIG) == pytest.approx(r)
    # an EKF information update from that range multiplies the observed variance by
    # sigma_s^2 / sigma_beta^2 and makes S = sigma_beta^2 (Lemma 5.1/5.2)
    P = np.diag([100.0**2, 60.0**2])
    H = np.array([1.0 / r, 0.0])  # sensor on the minor (y) axis observes x
    S = H @ P @ H + SIG**2
    assert S == pytest.approx(sb**2)
    P1 = np.linalg.inv(np.linalg.inv(P) + np.outer(H, H) / SIG**2)
    assert P1[0, 0] / P[0, 0] == pytest.approx(B.variance_factor_per_measurement(0.1, SIG))
    assert P1[1, 1] == pytest.approx(P[1, 1])


def test_c_dist_c3_table_5_1():
    sb = B.sigma_beta_rad(0.1)
    d = math.sqrt(sb**2 - SIG**2)
    k = math.sqrt(2) / d + math.pi * d / sb**2  # 4.70356
    assert k == pytest.approx(4.70356, rel=1e-5)
    assert B.c_dist(0.1, 0.1, SIG) == pytest.approx(k * 0.9 / (1 - SIG / sb))
    assert B.c_dist(0.1, 0.1, SIG) == pytest.approx(5.83200, rel=1e-5)
    assert B.c_dist(0.1, 0.1, SIG, printed=True) == pytest.approx(4.43084, rel=1e-5)
    # section 5.4.2: "C3 ~ 6e-4"; 0.01 / 0.99 / (2 (pi/12)^2 120)
    assert B.c3(0.1, SIG, 120.0) == pytest.approx(0.01 / 0.99 / (2 * SIG**2 * 120), rel=1e-12)
    assert B.c3(0.1, SIG, 120.0) == pytest.approx(6.1407e-4, rel=1e-4)
    assert B.c3(0.1, SIG, 120.0, speed_mps=2.0) == pytest.approx(B.c3(0.1, SIG, 120.0) / 2)


def test_thesis_ratio_5_439():
    """Eq 5.18/5.19 at the thesis' system values: hat r_0 = sigma_0 = 100."""
    c = B.ratio_eq5_19(0.1, 0.1, SIG, 100.0, 100.0, 120.0)
    assert round(c, 3) == 5.439
    assert B.ratio_eq5_15(0.1, 0.1, SIG, 100.0, 100.0, 120.0) == c


def test_table_5_1_bounds():
    b = B.beta_cautious_bounds(**T51)
    assert b.N == 4
    assert b.T_measure_s == 480.0
    assert b.T_upper_s == pytest.approx(480.0 + 583.2006 + 220.0, rel=1e-6)
    assert b.T_lower_online_s == pytest.approx(120.0 + 220.0 - 6.14068, rel=1e-6)
    assert b.T_lower_offline_s == b.T_lower_online_s  # r* defaults to hat r_0
    assert b.C_eq5_15 == pytest.approx(b.T_upper_s / b.T_lower_online_s)
    assert b.C_eq5_15 == pytest.approx(3.84354, rel=1e-5)
    assert b.k_opt == pytest.approx(0.0255862, rel=1e-5)
    assert b.assumptions_hold
    # r_opt at k_opt saves exactly C3 sigma_0^2 of travel (Theorem 5.2 proof)
    a = B.r_opt_m(1.0, 100.0, 0.1, SIG)
    assert a * math.sqrt(b.k_opt) == pytest.approx(b.C3 * 100.0**2)
    # offline bound with r* != hat r_0
    b2 = B.beta_cautious_bounds(**T51, r_star_m=10.0)
    assert b2.T_lower_offline_s == pytest.approx(120.0 + 10.0 - 6.14068, rel=1e-6)
    assert B.beta_cautious_bounds(**T51, r_star_m=1.0).T_lower_offline_s == 120.0


def test_speed_scales_travel_only():
    b1 = B.beta_cautious_bounds(**T51)
    b2 = B.beta_cautious_bounds(**{**T51, "speed_mps": 2.0})
    assert b2.T_upper_s == pytest.approx(b1.T_measure_s + b1.D_upper_m / 2.0)


# ---------------------------------------------------------------- structure and consistency
def test_monotonicity():
    gammas = [0.5, 0.3, 0.1, 0.05, 0.01]
    ns = [B.n_measurements_continuous(0.1, g, SIG) for g in gammas]
    assert all(a < b for a, b in zip(ns, ns[1:]))  # tighter gamma -> more measurements
    ups = [B.t_upper_s(100.0, 0.1, g, SIG, 120.0, 220.0) for g in gammas]
    assert all(a < b for a, b in zip(ups, ups[1:]))
    betas = [0.01, 0.05, 0.1, 0.2, 0.45]
    nb = [B.n_measurements_continuous(b, 0.1, SIG) for b in betas]
    assert all(a > b for a, b in zip(nb, nb[1:]))  # more risk -> fewer measurements
    cd = [B.c_dist(b, 0.1, SIG) for b in betas]
    assert all(a > b for a, b in zip(cd, cd[1:]))
    # more noise -> more measurements
    assert B.n_measurements_continuous(0.1, 0.1, 0.3) > B.n_measurements_continuous(0.1, 0.1, 0.2)


def test_lower_le_upper_and_ratio_over_grid():
    grid = itertools.product(
        [0.01, 0.1, 0.3, 0.45],  # beta
        [0.01, 0.1, 0.5, 0.9],  # gamma
        [math.radians(5), SIG, math.radians(25)],  # sigma
        [10.0, 100.0, 1000.0],  # sigma0
        [1.0, 100.0, 220.0, 2000.0],  # r0
        [1.0, 120.0, 600.0],  # t_m
        [0.5, 1.0, 2.0],  # speed
    )
    n = 0
    for beta, gamma, sig, s0, r0, tm, v in grid:
        if B.sigma_beta_rad(beta) <= sig:
            continue
        b = B.beta_cautious_bounds(beta, gamma, sig, s0, r0, tm, v)
        assert b.T_lower_online_s <= b.T_upper_s
        assert b.T_lower_offline_s <= b.T_upper_s
        assert b.C_eq5_19 == pytest.approx(b.T_upper_s / b.T_lower_online_s, rel=1e-12)
        assert b.C_eq5_15 >= 1.0
        assert b.N >= b.N_continuous and b.N % 2 == 0
        n += 1
    assert n > 2000


def test_theorem_5_2_is_below_a_two_axis_relaxation():
    """T' of Theorem 5.2 never exceeds min_{k>=2} k t_m + max(r* - sqrt(k/2) a, 0)/v, the
    cost of any sequence (both axes need information, one bearing gives rank 1)."""
    ks = np.arange(2, 20001)
    for gamma, sig, s0, r, tm, v in itertools.product(
        [0.01, 0.1, 0.5, 0.9], [0.05, SIG, 0.5], [10.0, 100.0, 1000.0], [0.0, 50.0, 220.0, 5000.0], [1.0, 120.0], [0.5, 1.0, 2.0]
    ):
        a = s0 * gamma / (sig * math.sqrt(1 - gamma**2))
        relax = np.min(ks * tm + np.maximum(r - np.sqrt(ks / 2) * a, 0.0) / v)
        assert B.t_lower_offline_s(r, s0, gamma, sig, tm, v) <= relax + 1e-9


def test_invalid_parameters():
    with pytest.raises(ValueError):
        B.sigma_beta_rad(0.0)
    with pytest.raises(ValueError):
        B.n_measurements(0.1, 1.0, SIG)
    with pytest.raises(ValueError):
        B.c_dist(0.1, 0.1, 1.5)  # sigma_s > sigma_beta: infinite range
    with pytest.raises(ValueError):
        B.local_search_cost_worst("eight-path")


# ---------------------------------------------------------------- local search
def test_local_search_eq_8_1_to_8_3():
    r, v = 100.0, 2.0
    # Eq 8.1 at theta: 4r/v (cos + sin)
    th = 0.3
    assert B.search_paths_cost_s(th, 4, r, v, 5.0) == pytest.approx(4 * r / v * (math.cos(th) + math.sin(th)) + 20.0)
    # Eq 8.2: max at 45 deg = 2^(5/2) r/v + 4 eps
    thetas = np.linspace(0.0, math.pi / 2, 2001)
    costs = np.array([B.search_paths_cost_s(t, 4, r, v, 5.0) for t in thetas])
    assert costs.max() == pytest.approx(B.local_search_cost_worst("single", r, v, 5.0), rel=1e-6)
    assert B.local_search_cost_worst("single", r, v, 0.0) == pytest.approx(4 * math.sqrt(2) * 50.0)
    # mean of Eq 8.1 over theta uniform (16/pi r/v + 4 eps), and never below 4 r/v
    assert costs.mean() == pytest.approx(B.local_search_cost_expected("single", r, v, 5.0), rel=1e-3)
    assert costs.min() == pytest.approx(4 * r / v + 20.0)
    # Eq 8.3 and the 8.2.3 example: v = 2, r = 100 -> ~19 minutes
    assert B.local_search_cost_worst("four-path", r, v, 0.0) == pytest.approx(17 * 50 + 2**2.5 * 50)
    assert B.local_search_cost_worst("four-path", r, v, 0.0) / 60 == pytest.approx(18.88, abs=0.01)
    assert B.local_search_cost_worst("four-path", r, v, 1.0) - B.local_search_cost_worst("four-path", r, v, 0.0) == 8.0
    # Twelve-Path, one target: mean 48/pi r/v; worst over theta below the aggregation bound
    c12 = np.array([B.search_paths_cost_s(t, 12, r, v) for t in np.linspace(0, 2 * math.pi, 4001)])
    assert c12.mean() == pytest.approx(B.local_search_cost_expected("twelve-path", r, v), rel=1e-3)
    assert c12.max() == pytest.approx(4 * r / v / math.sin(math.pi / 12), rel=1e-5)
    assert c12.max() < B.local_search_cost_worst("twelve-path", r, v)
    for s in B.LOCAL_SEARCH_STRATEGIES:
        assert B.local_search_cost_expected(s, r, v, 3.0) <= B.local_search_cost_worst(s, r, v, 3.0)


# ---------------------------------------------------------------- JSON and CLI
JSON_KEYS = ["N", "C_dist", "C3", "T_upper_s", "T_lower_offline_s", "T_lower_online_s", "C_eq5_15", "C_eq5_19"]


def _parser():
    from twin.cli import bounds as cli

    p = argparse.ArgumentParser(prog="twin")
    cli.register(p.add_subparsers(dest="command"))
    return p


def test_json_keys():
    d = B.beta_cautious_bounds().to_json_dict()
    for k in JSON_KEYS + ["beta", "gamma", "sigma_rad", "sigma0_m", "r0_m", "t_m_s", "speed_mps"]:
        assert k in d
    json.dumps(d)


def test_cli_beta_cautious(tmp_path, capsys):
    out = tmp_path / "b.json"
    args = _parser().parse_args(["bounds", "beta-cautious", "--json", str(out)])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "T_upper" in text and "1283.2 s" in text and "C (Eq 5.19)" in text
    d = json.loads(out.read_text())
    assert set(JSON_KEYS) <= set(d)
    assert d["N"] == 4 and d["C_eq5_15"] == pytest.approx(3.84354, rel=1e-5)
    # the thesis' Eq 5.19 example
    args = _parser().parse_args(["bounds", "beta-cautious", "--r0-m", "100", "--json", str(out)])
    assert args.func(args) == 0
    assert json.loads(out.read_text())["C_eq5_19"] == pytest.approx(5.439, abs=5e-4)


def test_cli_local_search_and_errors(tmp_path, capsys):
    out = tmp_path / "ls.json"
    args = _parser().parse_args(["bounds", "local-search", "--json", str(out)])
    assert args.func(args) == 0
    assert "four-path" in capsys.readouterr().out
    assert json.loads(out.read_text())["T_four_path_worst_s"] == pytest.approx(1132.84, abs=0.01)
    args = _parser().parse_args(["bounds", "beta-cautious", "--sigma-deg", "80"])
    assert args.func(args) == 2
    assert "sigma_beta" in capsys.readouterr().err
    args = _parser().parse_args(["bounds"])
    assert args.func(args) == 2


def test_lemma_5_2_sigma_is_the_factor_of_one_bearing_as_the_estimator_weighs_it():
    """Without GPS, compass error and stand-off it is sigma_s (Lemma 5.2's factor); with
    them its factor is the linearized variance reduction of a bearing from the planned
    spot (Eq 3.6-3.7 with the variance sigma_s^2 + sigma_c^2 + sigma_pos^2 / r^2), and it
    grows as the 1-sigma planned from shrinks."""
    beta, sig, sp, sc = 0.1, math.pi / 12, 2.5, math.radians(2.0)
    assert B.lemma_5_2_sigma_rad(beta, sig, 30.0) == pytest.approx(sig, rel=1e-12)
    sb = B.sigma_beta_rad(beta)
    for sx, stand in ((30.0, 7.0), (5.0, 7.0), (5.0, 0.0)):
        r = max(math.hypot(sx, sp) / math.sqrt(sb**2 - sig**2), stand)
        P = sx**2 * np.eye(2)
        H = np.array([[1.0 / r, 0.0]])  # spot on the y axis at range r: the bearing observes x
        R = sig**2 + sc**2 + sp**2 / r**2
        post = P - P @ H.T @ H @ P / float((H @ P @ H.T)[0, 0] + R)
        f = post[0, 0] / P[0, 0]
        s_eff = B.lemma_5_2_sigma_rad(beta, sig, sx, position_sigma_m=sp, common_sigma_rad=sc, min_range_m=stand)
        assert B.variance_factor_per_measurement(beta, s_eff) == pytest.approx(f, rel=1e-12)
    kw = dict(position_sigma_m=sp, common_sigma_rad=sc, min_range_m=7.0)
    assert (sig < B.lemma_5_2_sigma_rad(beta, sig, 30.0, **kw) < B.lemma_5_2_sigma_rad(beta, sig, 10.0, **kw)
            < B.lemma_5_2_sigma_rad(beta, sig, 5.0, **kw) < sb)
    assert B.n_measurements(beta, 5.0 / 25.0, B.lemma_5_2_sigma_rad(beta, sig, 5.0, **kw)) == 6
    with pytest.raises(ValueError):
        B.lemma_5_2_sigma_rad(beta, sig, 0.0)

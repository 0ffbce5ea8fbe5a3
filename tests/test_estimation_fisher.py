"""Fisher information, CRLB, ellipses and NEES (thesis Eq 3.12, 3.15-3.22, 9.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from twin.estimation import (
    DEFAULT_GATE_NIS,
    confidence_scale,
    crlb,
    ellipse_area,
    ellipse_axes,
    fisher_information,
    fisher_information_polar,
    information_update,
    min_eig,
    min_eig_information,
    nees,
    nees_interval,
    two_bearing_uncertainty,
)

SIG = math.pi / 12


def test_cartesian_and_polar_fim_agree():
    rng = np.random.default_rng(1)
    x = np.array([25.0, -40.0])
    S = rng.uniform(-300, 300, (9, 2))
    sig = rng.uniform(0.1, 0.4, 9)
    r = np.hypot(*(S - x).T)
    alpha = np.arctan2(S[:, 1] - x[1], S[:, 0] - x[0])
    assert np.allclose(fisher_information(S, x, sig), fisher_information_polar(r, alpha, sig))
    # and with alpha + pi (direction sensor -> target): the same, H^T H is even
    assert np.allclose(fisher_information(S, x, sig),
                       fisher_information_polar(r, alpha + math.pi, sig))


def test_orthogonal_pair_by_hand():
    # two sensors at range 100 on the x and y axes: F = diag(1, 1) / (100^2 sigma^2)
    F = fisher_information([[100.0, 0.0], [0.0, 100.0]], [0.0, 0.0], SIG)
    assert np.allclose(F, np.eye(2) / (1e4 * SIG**2))
    assert min_eig_information([[100.0, 0.0], [0.0, 100.0]], [0.0, 0.0], SIG) == \
        pytest.approx(1.0 / (1e4 * SIG**2))
    assert np.allclose(crlb([[100.0, 0.0], [0.0, 100.0]], [0.0, 0.0], SIG), 1e4 * SIG**2 * np.eye(2))


def test_information_update_accumulates_eq_3_12():
    rng = np.random.default_rng(2)
    S = rng.uniform(-100, 100, (5, 2))
    x = np.array([3.0, 4.0])
    info = np.zeros((2, 2))
    for s in S:
        info = information_update(info, s, x, SIG)
    assert np.allclose(info, fisher_information(S, x, SIG))


def test_min_eig_against_numpy():
    rng = np.random.default_rng(3)
    for _ in range(50):
        A = rng.normal(size=(2, 2))
        M = A @ A.T
        assert min_eig(M) == pytest.approx(np.linalg.eigvalsh(M)[0], abs=1e-12)


def test_crlb_rank_deficient_is_infinite():
    S = np.array([[-100.0, 0.0], [-50.0, 0.0]])
    assert np.all(np.isinf(crlb(S, [10.0, 0.0], SIG)))
    assert min_eig_information(S, [10.0, 0.0], SIG) == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.isinf(crlb(np.zeros((0, 2)), [0.0, 0.0], SIG)))


def test_ellipse_axes_orientation_and_confidence():
    th = 0.4
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    C = R @ np.diag([9.0, 1.0]) @ R.T
    ax = ellipse_axes(C)
    assert ax.semi_major_m == pytest.approx(3.0) and ax.semi_minor_m == pytest.approx(1.0)
    assert ax.orientation_rad == pytest.approx(th)
    k95 = math.sqrt(chi2.ppf(0.95, 2))
    assert confidence_scale(0.95) == pytest.approx(k95)
    ax95 = ellipse_axes(C, probability=0.95)
    assert ax95.semi_major_m == pytest.approx(3.0 * k95)
    assert ellipse_area(C) == pytest.approx(math.pi * 3.0)
    assert ellipse_area(C, probability=0.95) == pytest.approx(math.pi * 3.0 * k95**2)
    assert confidence_scale(0.9, dof=1) == pytest.approx(math.sqrt(chi2.ppf(0.9, 1)))


def test_two_bearing_area_eq_9_4_equals_crlb_ellipse_area():
    rng = np.random.default_rng(4)
    for _ in range(20):
        s1, s2, w = rng.uniform(-200, 200, (3, 2))
        U = two_bearing_uncertainty(s1, s2, w, SIG)
        assert U == pytest.approx(ellipse_area(crlb([s1, s2], w, SIG)), rel=1e-9)
    assert two_bearing_uncertainty([0, 0], [10, 0], [20, 0], SIG) == math.inf


def test_nees_values_and_monte_carlo():
    assert nees([1.0, 0.0], np.diag([4.0, 1.0])) == pytest.approx(0.25)
    assert nees([1.0, 1.0], [[2.0, 1.0], [1.0, 2.0]]) == pytest.approx(2.0 / 3.0)
    assert nees([1.0, 0.0], np.zeros((2, 2))) == math.inf
    rng = np.random.default_rng(5)
    C = np.array([[50.0, 20.0], [20.0, 30.0]])
    e = rng.multivariate_normal([0, 0], C, 2000)
    lo, hi = nees_interval(2000, 0.999)
    assert lo < np.mean([nees(ei, C) for ei in e]) < hi
    assert nees_interval(10, 0.95) == pytest.approx(
        (chi2.ppf(0.025, 20) / 10, chi2.ppf(0.975, 20) / 10))


def test_default_gate_is_chi2_999():
    assert DEFAULT_GATE_NIS == pytest.approx(chi2.ppf(0.999, 1), rel=1e-12)

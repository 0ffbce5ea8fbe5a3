"""EKF and information filter (thesis Eq 3.6-3.8, 3.12), gating, ambiguity, wrapping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_tools import ring

from twin.estimation import (
    EKF,
    bearing,
    crlb,
    ekf_update,
    fisher_information,
    information_update,
    solve_batch,
    wrap_angle,
)

SIG = math.radians(15.0)


def test_ekf_linearized_at_truth_matches_crlb():
    """Noise-free bearings and a prior centred on the truth keep every H_i at x*: the
    posterior information is then P0^-1 + F(S, x*) (Eq 3.12 = 3.19 + prior)."""
    rng = np.random.default_rng(11)
    truth = np.array([40.0, -25.0])
    S = ring(rng, truth, 12)
    P0 = 50.0**2 * np.eye(2)
    ekf = EKF(truth, P0, sigma_rad=SIG)
    for s in S:
        res = ekf.update(bearing(s, truth), s)
        assert res.accepted and abs(res.innovation_rad) < 1e-12
    assert np.allclose(ekf.estimate(), truth, atol=1e-9)
    expected = np.linalg.inv(np.linalg.inv(P0) + fisher_information(S, truth, SIG))
    assert np.allclose(ekf.covariance(), expected, rtol=1e-9)
    # with a vague prior the EKF covariance is the CRLB itself (efficient filter)
    vague = EKF(truth, 1e10 * np.eye(2), sigma_rad=SIG)
    for s in S:
        vague.update(bearing(s, truth), s)
    assert np.allclose(vague.covariance(), crlb(S, truth, SIG), rtol=1e-5)


def test_information_form_equals_covariance_form():
    rng = np.random.default_rng(2)
    truth = np.array([0.0, 0.0])
    S = ring(rng, truth, 6)
    P0 = np.array([[400.0, 120.0], [120.0, 900.0]])
    m0 = np.array([20.0, -10.0])
    ekf = EKF(m0, P0, sigma_rad=SIG, gate_nis=None)
    info = np.linalg.inv(P0)
    for s in S:
        at = ekf.estimate()  # the EKF linearizes at its current estimate
        info = information_update(info, s, at, SIG)  # Eq 3.12
        ekf.update(bearing(s, truth) + 0.1, s)
    assert np.allclose(np.linalg.inv(info), ekf.covariance(), rtol=1e-9)
    assert np.allclose(ekf.information(), info, rtol=1e-9)


def test_functional_update_matches_class_and_hand_computation():
    m0, P0 = np.array([0.0, 0.0]), np.diag([100.0, 400.0])
    s = np.array([-100.0, 0.0])
    z = 0.1
    m1, P1, y, S = ekf_update(m0, P0, z, s, SIG)
    # by hand: zhat = 0, H = [0, 1/100], S = 400/1e4 + sigma^2, K = P H^T / S
    S_hand = 400.0 / 1e4 + SIG**2
    K = np.array([0.0, 400.0 / 100.0]) / S_hand
    assert y == pytest.approx(0.1) and S == pytest.approx(S_hand)
    assert np.allclose(m1, K * 0.1)
    assert np.allclose(P1, P0 - np.outer(K, K) * S_hand)
    ekf = EKF(m0, P0, sigma_rad=SIG)
    ekf.update(z, s)
    assert np.allclose(ekf.estimate(), m1) and np.allclose(ekf.covariance(), P1)


def test_gate_rejects_and_reports_implausible_bearing():
    ekf = EKF([0.0, 0.0], 10.0**2 * np.eye(2), sigma_rad=SIG)
    before = (ekf.estimate(), ekf.covariance())
    res = ekf.update(math.pi / 2, (-100.0, 0.0))  # 90 deg off a tight estimate
    S = (10.0 / 100.0) ** 2 + SIG**2
    assert not res.accepted
    assert res.reason.startswith("gated")
    assert res.nis == pytest.approx((math.pi / 2) ** 2 / S)
    assert np.array_equal(ekf.estimate(), before[0])
    assert np.array_equal(ekf.covariance(), before[1])
    assert ekf.measurements == [] and len(ekf.rejected) == 1
    assert ekf.rejected[0][1] == res.reason
    # a plausible one passes; without a gate the implausible one is applied
    assert ekf.update(0.05, (-100.0, 0.0)).accepted
    open_ekf = EKF([0.0, 0.0], 10.0**2 * np.eye(2), sigma_rad=SIG, gate_nis=None)
    assert open_ekf.update(math.pi / 2, (-100.0, 0.0)).accepted


def test_ambiguous_bearing_uses_forward_half():
    prior = ([0.0, 0.0], 30.0**2 * np.eye(2))
    a = EKF(*prior, sigma_rad=SIG)
    b = EKF(*prior, sigma_rad=SIG)
    res = a.update(math.pi + 0.05, (-100.0, 0.0), ambiguous=True)  # reads "west"
    b.update(0.05, (-100.0, 0.0))
    assert res.accepted
    assert res.z_used_rad == pytest.approx(0.05) and res.innovation_rad == pytest.approx(0.05)
    assert np.allclose(a.estimate(), b.estimate()) and np.allclose(a.covariance(), b.covariance())
    assert a.measurements[0].z_rad == pytest.approx(0.05) and a.measurements[0].ambiguous
    # the same reading taken as unambiguous points away from the estimate: gated
    c = EKF(*prior, sigma_rad=SIG)
    assert not c.update(math.pi + 0.05, (-100.0, 0.0)).accepted


def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def test_wrapping_near_pi_is_rotation_invariant():
    """Target due west of the sensors: the bearings straddle +-pi.  The same problem
    rotated by 90 deg has no wrap; the estimates must agree after rotating back."""
    rng = np.random.default_rng(7)
    truth = np.array([-100.0, 0.0])
    S = np.c_[np.zeros(9), np.linspace(-40, 40, 9)] + rng.normal(0, 3, (9, 2))
    z = wrap_angle(bearing(S, truth) + rng.normal(0, math.radians(4), 9))
    assert np.any(z > 3.0) and np.any(z < -3.0)  # really across the cut
    R = _rot(math.pi / 2)
    a = EKF([-80.0, 10.0], 40.0**2 * np.eye(2), sigma_rad=SIG)
    b = EKF(R @ [-80.0, 10.0], R @ (40.0**2 * np.eye(2)) @ R.T, sigma_rad=SIG)
    for zi, si in zip(z, S):
        ra = a.update(zi, si)
        rb = b.update(wrap_angle(zi + math.pi / 2), R @ si)
        assert ra.accepted and abs(ra.innovation_rad) < 0.5
        assert ra.innovation_rad == pytest.approx(rb.innovation_rad, abs=1e-9)
    assert np.allclose(R @ a.estimate(), b.estimate(), atol=1e-7)
    assert np.allclose(R @ a.covariance() @ R.T, b.covariance(), rtol=1e-7)
    assert np.linalg.norm(a.estimate() - truth) < 15.0


def test_no_prior_initializes_from_batch():
    truth = np.array([30.0, 40.0])
    S = np.array([[0.0, 0.0], [80.0, 0.0], [0.0, 90.0]])
    z = bearing(S, truth) + np.array([0.02, -0.03, 0.01])
    ekf = EKF(sigma_rad=SIG)
    r1 = ekf.update(z[0], S[0])
    assert r1.accepted and r1.reason.startswith("buffered") and not ekf.ready
    assert np.all(np.isfinite(ekf.estimate())) and np.all(np.isfinite(ekf.covariance()))
    r2 = ekf.update(z[1], S[1])
    assert ekf.ready and "initialized" in r2.reason
    ref = solve_batch(z[:2], S[:2], SIG)
    assert np.allclose(ekf.estimate(), ref.estimate_xy_m)
    assert np.allclose(ekf.covariance(), ref.cov_m2)
    assert ekf.update(z[2], S[2]).accepted and len(ekf.measurements) == 3


def test_sensor_on_estimate_is_rejected_not_nan():
    ekf = EKF([5.0, 5.0], np.eye(2), sigma_rad=SIG)
    res = ekf.update(0.3, (5.0, 5.0))
    assert not res.accepted and "undefined" in res.reason
    assert np.all(np.isfinite(ekf.estimate()))


def test_innovation_variance_matches_lemma_5_1():
    # S = (sx^2 sin^2 a + sy^2 cos^2 a) / r^2 + sigma^2 for a diagonal covariance
    sx2, sy2, r, a = 80.0**2, 30.0**2, 150.0, 0.6
    ekf = EKF([10.0, 20.0], np.diag([sx2, sy2]), sigma_rad=SIG)
    s = (10.0 + r * math.cos(a), 20.0 + r * math.sin(a))
    expected = (sx2 * math.sin(a) ** 2 + sy2 * math.cos(a) ** 2) / r**2 + SIG**2
    assert ekf.innovation_variance(s) == pytest.approx(expected, rel=1e-12)


def test_input_validation():
    ekf = EKF([0.0, 0.0], np.eye(2))
    with pytest.raises(ValueError):
        ekf.update(0.1, (1.0, 2.0, 0.3))  # a pose with heading: ambiguous frame
    with pytest.raises(ValueError):
        ekf.update(float("nan"), (1.0, 2.0))
    with pytest.raises(ValueError):
        EKF([0.0, 0.0], None)
    with pytest.raises(ValueError):
        EKF([0.0, 0.0], np.diag([1.0, -1.0]))

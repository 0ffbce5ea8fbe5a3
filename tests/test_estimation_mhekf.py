"""Multi-hypothesis EKF and Gaussian sum filter over ambiguous bearings (sec 5.1, 5.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.estimation import (
    EKF,
    GaussianSumFilter,
    MultiHypothesisEKF,
    angle_diff,
    bearing,
    wrap_angle,
)

SIG = math.radians(15.0)

# Truth north of a tight cluster of sensors, prior on the mirror side (south): the
# cluster's bearing lines cross both near the truth and near its mirror image, so only
# the rays (which half) tell them apart; two far bearings from east and west decide.
TRUTH = np.array([0.0, 100.0])
PRIOR = (np.array([0.0, -100.0]), 80.0**2 * np.eye(2))
SENSORS = np.array([[-30, 0], [0, 0], [30, 0], [-15, 5], [15, 5], [0, -5], [200, 120],
                    [-200, 60]], dtype=float)


def _run(seed):
    rng = np.random.default_rng(seed)
    z = bearing(SENSORS, TRUTH) + rng.normal(0, SIG, len(SENSORS))
    reported = wrap_angle(z + math.pi * rng.integers(0, 2, len(SENSORS)))  # either half
    mh = MultiHypothesisEKF(*PRIOR, sigma_rad=SIG, gate_nis=None)
    gsf = GaussianSumFilter(*PRIOR, sigma_rad=SIG, gate_nis=None)
    ekf = EKF(*PRIOR, sigma_rad=SIG, gate_nis=None)
    for zi, si in zip(reported, SENSORS):
        for f in (mh, gsf, ekf):
            assert f.update(zi, si, ambiguous=True).accepted
    return mh, gsf, ekf


def test_keeps_all_2_to_the_k_combinations_with_normalized_weights():
    mh, gsf, _ = _run(0)
    k = len(SENSORS)
    assert mh.n_hypotheses == 2**k == gsf.n_hypotheses
    w = mh.weights
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(w) <= 0.0)  # heaviest first
    hyps = mh.hypotheses()
    # every hypothesis used, for each bearing, one of its two halves; all 2^k differ
    raw = np.array([b.z_rad for b in mh.measurements])
    patterns = set()
    for h in hyps:
        d = np.abs(angle_diff(np.array(h.z_used_rad), raw))
        assert np.all((d < 1e-9) | (np.abs(d - math.pi) < 1e-9))
        patterns.add(tuple(d > 1.0))
    assert len(patterns) == 2**k


def test_mhekf_recovers_the_right_hypothesis_where_the_forward_ekf_fails():
    runs = 40
    right = mh_near = gsf_near = ekf_near = 0
    for seed in range(runs):
        mh, gsf, ekf = _run(seed)
        best = mh.hypotheses()[0]
        true_dirs = bearing(SENSORS, TRUTH)
        right += bool(np.all(np.abs(angle_diff(np.array(best.z_used_rad), true_dirs))
                             < 0.5 * math.pi))
        mh_near += np.linalg.norm(mh.estimate() - TRUTH) < 40.0
        gsf_near += np.linalg.norm(gsf.estimate() - TRUTH) < 40.0
        ekf_near += np.linalg.norm(ekf.estimate() - TRUTH) < 40.0
    assert right >= 0.85 * runs
    assert mh_near >= 0.85 * runs and gsf_near >= 0.85 * runs
    assert ekf_near <= 0.1 * runs  # the all-forward EKF locks onto the mirror side


def test_unambiguous_bearings_with_prior_in_front_equal_the_ekf():
    rng = np.random.default_rng(5)
    truth = np.array([0.0, 0.0])
    prior = (np.array([10.0, -5.0]), 20.0**2 * np.eye(2))
    mh = MultiHypothesisEKF(*prior, sigma_rad=SIG)
    gsf = GaussianSumFilter(*prior, sigma_rad=SIG)
    ekf = EKF(*prior, sigma_rad=SIG)
    for ang in np.linspace(0, 2 * math.pi, 7, endpoint=False):
        s = 300.0 * np.array([math.cos(ang), math.sin(ang)])
        z = bearing(s, truth) + rng.normal(0, SIG)
        for f in (mh, gsf, ekf):
            f.update(z, s)
    assert mh.n_hypotheses == 1
    for f in (mh, gsf):
        assert np.allclose(f.estimate(), ekf.estimate(), atol=1e-9)
        assert np.allclose(f.covariance(), ekf.covariance(), rtol=1e-9)


def test_ambiguous_far_sensor_backward_child_has_negligible_weight():
    mh = MultiHypothesisEKF([0.0, 0.0], 20.0**2 * np.eye(2), sigma_rad=SIG)
    ekf = EKF([0.0, 0.0], 20.0**2 * np.eye(2), sigma_rad=SIG)
    mh.update(math.pi + 0.05, (-300.0, 0.0), ambiguous=True)
    ekf.update(math.pi + 0.05, (-300.0, 0.0), ambiguous=True)
    assert mh.n_hypotheses == 2
    assert mh.weights[1] < 1e-12
    assert np.allclose(mh.estimate(), ekf.estimate(), atol=1e-9)  # forward = the EKF


def test_gsf_output_is_the_mixture_moments():
    _, gsf, _ = _run(3)
    hyps = gsf.hypotheses()
    w = np.array([h.weight for h in hyps])
    m = np.array([h.mean_xy_m for h in hyps])
    mu = w @ m
    C = sum(wi * (h.cov_m2 + np.outer(mi - mu, mi - mu)) for wi, h, mi in zip(w, hyps, m))
    assert np.allclose(gsf.estimate(), mu)
    assert np.allclose(gsf.covariance(), C)


def test_merging_preserves_mixture_moments():
    s, z = (10.0, 0.0), 1.2  # the sensor sits inside the prior: both halves plausible
    prior = ([0.0, 0.0], 50.0**2 * np.eye(2))
    full = GaussianSumFilter(*prior, sigma_rad=SIG)
    merged = GaussianSumFilter(*prior, sigma_rad=SIG, merge_nis=1e9)
    full.update(z, s, ambiguous=True)
    res = merged.update(z, s, ambiguous=True)
    assert full.n_hypotheses == 2 and merged.n_hypotheses == 1
    assert min(full.weights) > 0.3  # a real split
    assert "merged 1" in res.reason
    assert np.allclose(merged.estimate(), full.estimate())
    assert np.allclose(merged.covariance(), full.covariance())


def test_pruning_and_cap():
    rng = np.random.default_rng(8)
    capped = MultiHypothesisEKF(*PRIOR, sigma_rad=SIG, gate_nis=None, max_hypotheses=16)
    pruned = MultiHypothesisEKF(*PRIOR, sigma_rad=SIG, gate_nis=None, prune_weight=1e-3)
    full = MultiHypothesisEKF(*PRIOR, sigma_rad=SIG, gate_nis=None)
    z = bearing(SENSORS, TRUTH) + rng.normal(0, SIG, len(SENSORS))
    reasons = []
    for zi, si in zip(z, SENSORS):
        reasons.append(capped.update(zi, si, ambiguous=True).reason)
        pruned.update(zi, si, ambiguous=True)
        full.update(zi, si, ambiguous=True)
    assert capped.n_hypotheses == 16 and any("pruned" in r for r in reasons)
    assert pruned.n_hypotheses < full.n_hypotheses == 256
    assert np.all(pruned.weights >= 1e-3 * 0.999)
    assert capped.weights.sum() == pytest.approx(1.0)
    # the heaviest hypothesis survives pruning
    assert np.allclose(pruned.estimate(), full.estimate(), atol=1e-6)


def test_gate_rejects_bearing_implausible_for_every_hypothesis():
    mh = MultiHypothesisEKF([0.0, 0.0], 5.0**2 * np.eye(2), sigma_rad=SIG)
    res = mh.update(math.pi / 2, (-300.0, 0.0), ambiguous=True)  # 90 deg off both halves
    assert not res.accepted and res.reason.startswith("gated")
    assert mh.n_hypotheses == 1 and len(mh.rejected) == 1 and mh.measurements == []


def test_without_prior_starts_from_batch():
    mh = MultiHypothesisEKF(sigma_rad=SIG)
    assert not mh.ready and np.all(np.isfinite(mh.estimate()))
    truth = np.array([20.0, 30.0])
    S = np.array([[0.0, 0.0], [60.0, 0.0], [0.0, 80.0]])
    for i, s in enumerate(S):
        mh.update(bearing(s, truth) + 0.01 * (i - 1), s, ambiguous=True)
    assert mh.ready and mh.n_hypotheses >= 1
    assert np.linalg.norm(mh.estimate() - truth) < 5.0

"""The fix the controllers report (``twin.estimation.posterior_fix``): the consistent
fix's kept bearings and their exact posterior.  A planted wrong-half bearing is caught
and a fix next to a measurement spot has an honest covariance (issue 12)."""

from __future__ import annotations

import math

import numpy as np

from twin.estimation import EKF, consistent_fix, grid_posterior, posterior_fix

SIG = math.radians(15.0)
CHI2_2_95 = 5.991464547107979
CHI2_2_999 = 13.815510557964274


def _bearings(target, sensors, rng, sigma=SIG):
    t, S = np.asarray(target, dtype=float), np.asarray(sensors, dtype=float)
    return np.arctan2(t[1] - S[:, 1], t[0] - S[:, 0]) + rng.normal(0.0, sigma, len(S))


def _nees(est, cov, truth):
    e = np.asarray(est, dtype=float) - np.asarray(truth, dtype=float)
    return float(e @ np.linalg.solve(cov, e))


def test_a_planted_wrong_half_bearing_is_caught_by_the_reported_posterior():
    """The first spot lies between the prior mean and the tag, so the EKF keeps the half
    pointing back at its prior; the reported posterior sits on the tag's side of that
    spot and contains the tag."""
    m0, P0 = np.zeros(2), 30.0**2 * np.eye(2)
    truth = np.array([55.0, 8.0])
    S = np.array([[33.0, 0.0], [55.0, 40.0], [90.0, 8.0], [55.0, -30.0]])
    z = _bearings(truth, S, np.random.default_rng(5)) % math.pi  # the symmetric loop's reading
    ekf = EKF(m0, P0, sigma_rad=SIG, gate_nis=None)
    first = ekf.update(z[0], S[0], ambiguous=True)
    true_dir = math.atan2(truth[1] - S[0, 1], truth[0] - S[0, 0])
    assert abs(math.remainder(first.z_used_rad - true_dir, 2 * math.pi)) > math.pi / 2  # the plant works
    fix = posterior_fix(z, S, SIG, prior_mean=m0, prior_cov=P0, position_sigma_m=2.5, x0s=[ekf.estimate()])
    assert fix.consistent.ok and fix.consistent.rejected == []
    x = fix.mean_xy_m
    used = math.atan2(x[1] - S[0, 1], x[0] - S[0, 0])
    assert abs(math.remainder(used - true_dir, 2 * math.pi)) < math.pi / 2  # on the true side of spot 0
    assert _nees(x, fix.cov_m2, truth) < CHI2_2_95


def test_a_posterior_fix_next_to_a_measurement_spot_has_an_honest_covariance():
    """GPS error 2.5 m per axis at every spot, one spot 5 cm from the tag: the reported
    posterior's NEES follows chi-square(2) and it never claims centimetres."""
    truth = np.array([0.0, 0.0])
    S_true = np.array([[0.05, 0.0], [30.0, 5.0], [-10.0, 28.0], [-20.0, -25.0]])
    rng = np.random.default_rng(2027)
    nees, minor = [], []
    for _ in range(100):
        z = _bearings(truth, S_true, rng) % math.pi
        S = S_true + rng.normal(0.0, 2.5, S_true.shape)  # where the GPS says the spots were
        fix = posterior_fix(z, S, SIG, prior_mean=[3.0, -2.0], prior_cov=20.0**2 * np.eye(2), position_sigma_m=2.5)
        nees.append(_nees(fix.mean_xy_m, fix.cov_m2, truth))
        minor.append(math.sqrt(np.linalg.eigvalsh(fix.cov_m2)[0]))
    nees = np.array(nees)
    assert np.mean(nees > CHI2_2_999) <= 0.02 and np.mean(nees > CHI2_2_95) <= 0.10
    assert min(minor) > 1.0  # a spot at the tag gives at most sigma_pos of information


def test_posterior_fix_is_the_posterior_of_the_bearings_the_consistent_fix_kept():
    truth = np.array([10.0, -5.0])
    ang = np.radians(np.arange(0, 360, 45))
    S = truth + 40.0 * np.c_[np.cos(ang), np.sin(ang)]
    z = _bearings(truth, S, np.random.default_rng(11))
    z[3] += math.radians(70.0)  # multipath: 70 deg off
    kw = dict(prior_mean=[0.0, 0.0], prior_cov=60.0**2 * np.eye(2), position_sigma_m=2.5,
              common_sigma_rad=math.radians(2.0))
    fix = posterior_fix(z, S, SIG, **kw)
    cf = consistent_fix(z, S, SIG, **kw)
    assert fix.consistent.rejected == cf.rejected == [3]
    g = grid_posterior(np.delete(z, 3), np.delete(S, 3, axis=0), SIG, **kw)
    assert np.array_equal(fix.mean_xy_m, g.mean_xy_m) and np.array_equal(fix.cov_m2, g.cov_m2)


def _everywhere(X, Y):
    return np.ones(np.shape(X), dtype=bool)


def _alone(z, S, **kw):
    """The grid posterior evaluated from scratch: with a support (here the whole plane,
    the same cells and values) nothing evaluated before is used."""
    return grid_posterior(z, S, SIG, support=_everywhere, **kw)


def test_a_grid_posterior_is_the_same_whatever_was_evaluated_before_it():
    """The first grid keeps its prior and bearings between calls (a controller's next fix
    evaluates only its new bearings): growing sets, a bearing dropped from the middle and
    put back, another prior in between, each equal bit for bit to the same call alone;
    and the same from two threads at once."""
    truth = np.array([30.0, 20.0])
    rng = np.random.default_rng(5)
    S = rng.uniform(-60.0, 60.0, (6, 2))
    z = _bearings(truth, S, rng)
    kw = dict(prior_mean=[0.0, 0.0], prior_cov=50.0**2 * np.eye(2), position_sigma_m=2.5)
    other = dict(kw, prior_mean=[5.0, -5.0])
    subsets = [[0], [0, 1], [0, 1, 2], [0, 2], [0, 2, 3], [0, 1, 2, 3], [0, 1, 2, 3, 4, 5]]
    for idx in subsets:
        for prior in (kw, other):
            warm = grid_posterior(z[idx], S[idx], SIG, **prior)
            cold = _alone(z[idx], S[idx], **prior)
            assert np.array_equal(warm.mean_xy_m, cold.mean_xy_m) and np.array_equal(warm.cov_m2, cold.cov_m2)
    moved = S.copy()
    moved[1, 0] += 1e-9  # a bearing from another spot is evaluated anew
    warm = grid_posterior(z[:3], moved[:3], SIG, **kw)
    cold = _alone(z[:3], moved[:3], **kw)
    assert np.array_equal(warm.mean_xy_m, cold.mean_xy_m) and np.array_equal(warm.cov_m2, cold.cov_m2)
    assert not np.array_equal(warm.mean_xy_m, grid_posterior(z[:3], S[:3], SIG, **kw).mean_xy_m)
    import threading

    def many(out):
        for idx in subsets * 3:
            out.append(grid_posterior(z[idx], S[idx], SIG, **kw).mean_xy_m)

    got = [[], []]
    threads = [threading.Thread(target=many, args=(g,)) for g in got]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    want = [_alone(z[idx], S[idx], **kw).mean_xy_m for idx in subsets * 3]
    assert all(np.array_equal(a, b) for g in got for a, b in zip(g, want, strict=True))

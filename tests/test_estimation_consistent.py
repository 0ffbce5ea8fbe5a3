"""Consistent fixes (issue 12): a planted wrong-half bearing and a gross error are caught,
and a fix next to a measurement spot has an honest covariance (sensor position error)."""

from __future__ import annotations

import math

import numpy as np

from twin.estimation import EKF, consistent_fix, solve_batch

SIG = math.radians(15.0)
CHI2_2_999 = 13.815510557964274
CHI2_2_95 = 5.991464547107979


def _true_bearings(target, sensors, rng, sigma=SIG):
    t = np.asarray(target, dtype=float)
    S = np.asarray(sensors, dtype=float)
    return np.arctan2(t[1] - S[:, 1], t[0] - S[:, 0]) + rng.normal(0.0, sigma, len(S))


def _nees(est, cov, truth):
    e = np.asarray(est) - np.asarray(truth)
    return float(e @ np.linalg.solve(cov, e))


def test_a_planted_wrong_half_bearing_is_caught():
    """The first spot lies between the prior mean and the tag: the EKF takes the half
    pointing back at its prior (the wrong one); the consistent fix uses the true half."""
    m0, P0 = np.zeros(2), 30.0**2 * np.eye(2)
    truth = np.array([55.0, 8.0])
    S = np.array([[33.0, 0.0], [55.0, 40.0], [90.0, 8.0], [55.0, -30.0]])
    rng = np.random.default_rng(5)
    z = _true_bearings(truth, S, rng) % math.pi  # reported modulo pi: the symmetric loop
    ekf = EKF(m0, P0, sigma_rad=SIG, gate_nis=None)
    first = ekf.update(z[0], S[0], ambiguous=True)
    true_dir = math.atan2(truth[1] - S[0, 1], truth[0] - S[0, 0])
    assert abs(math.remainder(first.z_used_rad - true_dir, 2 * math.pi)) > math.pi / 2  # the plant works
    fix = consistent_fix(z, S, SIG, prior_mean=m0, prior_cov=P0, x0s=[ekf.estimate()])
    assert fix.ok and fix.rejected == []
    x = fix.result.estimate_xy_m
    assert _nees(x, fix.result.cov_m2, truth) < CHI2_2_999
    used = math.atan2(x[1] - S[0, 1], x[0] - S[0, 0])
    assert abs(math.remainder(used - true_dir, 2 * math.pi)) < math.pi / 2  # the fix is on the true side


def test_a_gross_error_is_rejected_and_without_rejection_the_fix_is_inconsistent():
    truth = np.array([10.0, -5.0])
    ang = np.radians(np.arange(0, 360, 45))
    S = truth + 40.0 * np.c_[np.cos(ang), np.sin(ang)]
    rng = np.random.default_rng(11)
    z = _true_bearings(truth, S, rng)
    z[3] += math.radians(70.0)  # multipath: 70 deg off
    prior = dict(prior_mean=[0.0, 0.0], prior_cov=60.0**2 * np.eye(2))
    kept = consistent_fix(z, S, SIG, ambiguous=True, max_reject=0, **prior)
    assert not kept.consistent and not kept.ok and kept.p_value < 0.01
    fix = consistent_fix(z, S, SIG, ambiguous=True, **prior)
    assert fix.rejected == [3] and fix.consistent and fix.ok
    assert 3 not in fix.kept and len(fix.kept) == len(z) - 1
    assert _nees(fix.result.estimate_xy_m, fix.result.cov_m2, truth) < CHI2_2_999


def test_unresolved_halves_are_not_a_fix_and_the_mixture_covers_both():
    """Two bearing lines from nearly the same spot cross at the sensor on both sides: a
    weak prior centred on the spot leaves two modes of equal weight."""
    m0, P0 = np.array([0.0, 0.0]), 40.0**2 * np.eye(2)
    S = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    z = np.array([0.0, 0.0, 0.0])  # three bearings along the x axis: target east or west
    fix = consistent_fix(z, S, SIG, prior_mean=m0, prior_cov=P0, x0s=[(30.0, 0.0), (-30.0, 0.0)])
    assert len(fix.modes) >= 2 and not fix.resolved and not fix.ok
    xs = sorted(m.result.estimate_xy_m[0] for m in fix.modes[:2])
    assert xs[0] < -5.0 and xs[1] > 5.0
    # the planning prior spans both hypotheses
    assert fix.mixture_cov_m2[0, 0] > max(m.result.cov_m2[0, 0] for m in fix.modes[:2])


def test_a_fix_next_to_a_measurement_spot_has_an_honest_covariance():
    """GPS error 2.5 m per axis on every spot, one spot 5 cm from the tag: with the
    position error modelled the NEES follows chi-square(2); without it the fix claims
    centimetres and the NEES explodes."""
    truth = np.array([0.0, 0.0])
    S_true = np.array([[0.05, 0.0], [30.0, 5.0], [-10.0, 28.0], [-20.0, -25.0], [15.0, -30.0]])
    prior = dict(prior_mean=[3.0, -2.0], prior_cov=20.0**2 * np.eye(2))
    rng = np.random.default_rng(2026)
    honest, naive, minor = [], [], []
    for _ in range(300):
        z = _true_bearings(truth, S_true, rng)
        S = S_true + rng.normal(0.0, 2.5, S_true.shape)  # where the GPS says the spots were
        r = solve_batch(z, S, SIG, ambiguous=True, position_sigma_m=2.5, **prior)
        honest.append(_nees(r.estimate_xy_m, r.cov_m2, truth))
        minor.append(math.sqrt(np.linalg.eigvalsh(r.cov_m2)[0]))
        n = solve_batch(z, S, SIG, ambiguous=True, **prior)
        naive.append(_nees(n.estimate_xy_m, n.cov_m2, truth))
    honest, naive = np.array(honest), np.array(naive)
    assert np.mean(honest > CHI2_2_999) <= 0.02 and np.mean(honest > CHI2_2_95) <= 0.10
    assert np.mean(naive > CHI2_2_999) > 0.2  # the 1/r^2 information of the 5 cm spot lies
    assert min(minor) > 0.5  # never centimetre precision


def test_the_fix_reports_the_sigma_it_used_per_bearing():
    S = np.array([[20.0, 0.0], [0.0, 20.0], [3.0, 0.0]])
    z = _true_bearings((0.0, 0.0), S, np.random.default_rng(1))
    r = solve_batch(z, S, SIG, ambiguous=True, position_sigma_m=2.5)
    x = r.estimate_xy_m
    rng_ = np.hypot(x[0] - S[:, 0], x[1] - S[:, 1])
    assert np.allclose(r.sigma_used_rad, np.sqrt(SIG**2 + 2.5**2 / rng_**2), rtol=1e-2)
    assert r.min_range_m == min(rng_)


def test_correlated_position_errors_inflate_the_covariance():
    S = np.array([[30.0, 0.0], [30.0, 4.0], [0.0, 30.0], [4.0, 30.0]])
    z = _true_bearings((0.0, 0.0), S, np.random.default_rng(3))
    kw = dict(ambiguous=True, position_sigma_m=2.5, prior_mean=[0, 0], prior_cov=50.0**2 * np.eye(2))
    free = solve_batch(z, S, SIG, **kw)
    corr = solve_batch(z, S, SIG, position_corr=np.full((4, 4), 0.9) + 0.1 * np.eye(4), **kw)
    assert np.allclose(free.estimate_xy_m, corr.estimate_xy_m)
    assert np.trace(corr.cov_m2) > 1.05 * np.trace(free.cov_m2)


def test_the_posterior_of_two_nearby_bearings_is_honest_where_the_laplace_covariance_is_not():
    """Two bearings from spots 11 m apart with the tag drawn from the prior (a 3-sigma
    circle of 72 m): the batch MAP's linearized covariance claims metres where the
    likelihood along the lines stays flat; the gridded posterior's moments follow
    chi-square(2) (truth drawn from the prior: the Bayesian sense of consistency)."""
    from twin.estimation import grid_posterior

    m0, P0 = np.array([0.0, 0.0]), 24.0**2 * np.eye(2)
    S = np.array([[-7.0, 5.0], [-6.0, 16.0]])
    rng = np.random.default_rng(16)
    grid, lap = [], []
    while len(grid) < 150:
        truth = rng.multivariate_normal(m0, P0)
        if np.min(np.hypot(*(truth - S).T)) < 3.0:
            continue
        z = _true_bearings(truth, S, rng, sigma=math.hypot(SIG, math.radians(2.0))) % math.pi
        kw = dict(prior_mean=m0, prior_cov=P0, position_sigma_m=0.0, common_sigma_rad=math.radians(2.0))
        g = grid_posterior(z, S, SIG, **kw)
        grid.append(_nees(g.mean_xy_m, g.cov_m2, truth))
        b = solve_batch(z, S, SIG, ambiguous=True, prior_mean=m0, prior_cov=P0)
        lap.append(_nees(b.estimate_xy_m, b.cov_m2, truth))
    grid, lap = np.array(grid), np.array(lap)
    assert np.mean(grid > CHI2_2_999) <= 0.02 and np.mean(grid > CHI2_2_95) <= 0.10
    assert 1.5 < grid.mean() < 2.6  # E[NEES] = 2 for the posterior mean and covariance
    assert np.mean(lap > CHI2_2_999) > 0.05  # the Laplace covariance is overconfident here


def test_the_posterior_matches_the_batch_fix_where_the_geometry_is_good():
    from twin.estimation import grid_posterior

    truth = np.array([12.0, -4.0])
    ang = np.radians(np.arange(0, 360, 60))
    S = truth + 35.0 * np.c_[np.cos(ang), np.sin(ang)]
    z = _true_bearings(truth, S, np.random.default_rng(4))
    kw = dict(prior_mean=[0.0, 0.0], prior_cov=30.0**2 * np.eye(2), position_sigma_m=2.5)
    g = grid_posterior(z, S, SIG, ambiguous=True, **kw)
    b = solve_batch(z, S, SIG, ambiguous=True, **kw)
    assert _nees(g.mean_xy_m, b.cov_m2, b.estimate_xy_m) < 0.05  # mean and mode 0.2 sigma apart at most
    sd_g, sd_b = np.sqrt(np.linalg.eigvalsh(g.cov_m2)), np.sqrt(np.linalg.eigvalsh(b.cov_m2))
    assert np.allclose(sd_g, sd_b, rtol=0.15)
    assert g.cell_m < 0.2 * sd_g[0]  # the refined grid resolves the ellipse


def _reference_posterior(z, S, sig, amb, sp, m0, P0, X, Y):
    """Eq 5.1 on the cells X, Y as written: the wrapped residual of each half, the two
    halves' densities summed, the position error's variance at each cell's range."""
    dx, dy = X - m0[0], Y - m0[1]
    L = np.linalg.inv(P0)
    lp = -0.5 * (L[0, 0] * dx * dx + 2 * L[0, 1] * dx * dy + L[1, 1] * dy * dy)
    for i in range(len(z)):
        ex, ey = X - S[i, 0], Y - S[i, 1]
        var = sig**2 + sp**2 / np.maximum(ex * ex + ey * ey, 1e-12)
        d = np.remainder(z[i] - np.arctan2(ey, ex) + np.pi, 2 * np.pi) - np.pi
        dens = np.exp(-0.5 * d * d / var)
        if amb[i]:
            f = np.remainder(d + 2 * np.pi, 2 * np.pi) - np.pi  # the residual of z + pi
            dens = dens + np.exp(-0.5 * f * f / var)
        lp += np.log(dens / np.sqrt(var))
    w = np.exp(lp - lp.max())
    w /= w.sum()
    mean = np.array([np.sum(w * X), np.sum(w * Y)])
    ex, ey = X - mean[0], Y - mean[1]
    return mean, np.array([[np.sum(w * ex * ex), np.sum(w * ex * ey)], [np.sum(w * ex * ey), np.sum(w * ey * ey)]])


def test_the_fast_grid_terms_are_eq_5_1_to_rounding():
    """The gridded posterior (atan of cross over dot products, the far half's term from the
    near one, constant logs dropped) against Eq 5.1 evaluated as written, one pass over
    the same cells: mean and covariance to 1e-9, with and without a position error, for
    ambiguous, signed and mixed bearings, cells on a sensor included."""
    from twin.estimation import grid_posterior

    rng = np.random.default_rng(11)
    for trial in range(24):
        n = int(rng.integers(1, 12))
        truth = rng.uniform(-40, 40, 2)
        S = rng.uniform(-90, 90, (n, 2))
        S[0] = [0.0, 0.0]  # a sensor on a grid cell (the grid is centred on the prior mean)
        z = np.arctan2(truth[1] - S[:, 1], truth[0] - S[:, 0]) + rng.normal(0, SIG, n)
        amb = [True, False, rng.random(n) < 0.5][trial % 3]
        amb = np.broadcast_to(amb, (n,))
        sp = 2.5 if trial % 2 else 0.0
        P0 = np.diag(rng.uniform(200, 2500, 2))
        g = grid_posterior(z, S, SIG, ambiguous=amb, prior_mean=[0.0, 0.0], prior_cov=P0, position_sigma_m=sp,
                           passes=1)
        half = 4.5 * np.sqrt(P0.max())
        xs = np.linspace(-half, half, 121)
        X, Y = np.meshgrid(xs, xs)
        mean, cov = _reference_posterior(z, S, SIG, amb, sp, np.zeros(2), P0, X, Y)
        cov = cov + g.cell_m**2 / 12 * np.eye(2)
        scale = np.sqrt(np.max(np.linalg.eigvalsh(cov)))
        assert np.max(np.abs(g.mean_xy_m - mean)) <= 1e-9 * scale, trial
        assert np.max(np.abs(g.cov_m2 - cov)) <= 1e-9 * np.max(np.abs(cov)), trial
def test_a_uniform_prior_on_a_support_is_its_moments_and_truncates_the_likelihood():
    """``support`` without ``prior_cov``: a uniform prior there. A bearing far from a disc
    leaves the disc's own moments (covariance a^2/4); a bearing through it leaves a chord;
    outside the support there is no mass; nothing to grid is a clear error."""
    import pytest
    import shapely

    from twin.estimation import grid_posterior

    a = 20.0
    geom = shapely.Point(5.0, -3.0).buffer(a, quad_segs=64)

    def disc(X, Y):
        return shapely.contains_xy(geom, X, Y)

    kw = dict(support=disc, support_bounds=geom.bounds)
    # a bearing from 100 km pointing away from the disc: the same likelihood all over it
    g = grid_posterior([0.0], [[1e5, 0.0]], SIG, ambiguous=False, **kw)
    assert g.mean_xy_m == pytest.approx([5.0, -3.0], abs=0.05)
    assert np.diag(g.cov_m2) == pytest.approx([a * a / 4.0] * 2, rel=0.03)
    # a sharp bearing along y = -3 from 3 km east: the chord of the disc, x in [-15, 25] (the
    # band's width grows with range, so the mean moves var / range = 0.05 m west)
    g = grid_posterior([math.pi], [[3000.0, -3.0]], math.radians(0.02), ambiguous=False, **kw)
    assert g.mean_xy_m == pytest.approx([5.0, -3.0], abs=0.3)
    assert g.cov_m2[0, 0] == pytest.approx((2 * a) ** 2 / 12.0, rel=0.05)  # uniform along the chord
    assert g.cov_m2[1, 1] < 1.5
    # a Gaussian prior truncated to the half plane x > 5: the half-normal's mean sd sqrt(2/pi)
    g = grid_posterior([0.0], [[1e5, 0.0]], SIG, ambiguous=False, prior_mean=[5.0, -3.0],
                       prior_cov=100.0 * np.eye(2), support=lambda X, Y: X >= 5.0)
    assert g.mean_xy_m == pytest.approx([5.0 + 10.0 * math.sqrt(2 / math.pi), -3.0], abs=0.3)
    assert g.cov_m2[0, 0] == pytest.approx(100.0 * (1 - 2 / math.pi), rel=0.05)
    with pytest.raises(ValueError, match="support"):
        grid_posterior([0.0], [[0.0, 0.0]], SIG)
    with pytest.raises(ValueError, match="support_bounds"):
        grid_posterior([0.0], [[0.0, 0.0]], SIG, support=disc, support_bounds=(1.0, 0.0, 0.0, 1.0))

"""Batch maximum likelihood (thesis Eq 3.13-3.14): CRLB, Monte Carlo bias and NEES,
wrapping, ambiguity, degenerate geometry."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from geometry_tools import ring
from scipy.stats import binom, chi2

from twin.estimation import (
    UNOBSERVED_VAR_M2,
    BatchEstimator,
    bearing,
    crlb,
    fisher_information,
    nees,
    nees_interval,
    solve_batch,
    wrap_angle,
)

SIG = math.radians(15.0)


def _finite(res):
    return np.all(np.isfinite(res.estimate_xy_m)) and np.all(np.isfinite(res.cov_m2)) \
        and np.all(np.isfinite(res.information)) and math.isfinite(res.cost)


def test_noise_free_solution_is_truth_and_covariance_is_crlb():
    rng = np.random.default_rng(4)
    truth = np.array([-35.0, 60.0])
    S = ring(rng, truth, 15)
    res = solve_batch(bearing(S, truth), S, SIG)
    assert res.ok and res.status == "converged" and res.rank == 2
    assert np.allclose(res.estimate_xy_m, truth, atol=1e-6)
    assert np.allclose(res.cov_m2, crlb(S, truth, SIG), rtol=1e-6)  # Eq 3.14 = Eq 3.19
    assert res.cost == pytest.approx(0.0, abs=1e-12)


def test_start_without_prior_finds_the_same_optimum_as_a_start_at_truth():
    rng = np.random.default_rng(9)
    for _ in range(30):
        truth = rng.uniform(-100, 100, 2)
        S = ring(rng, truth, 8)
        z = bearing(S, truth) + rng.normal(0, SIG, 8)
        free = solve_batch(z, S, SIG)
        warm = solve_batch(z, S, SIG, x0=truth)
        assert free.ok and warm.ok
        assert free.cost <= warm.cost + 1e-9
        # the gradient vanishes at the solution (Eq 3.13 fixed point)
        H = np.c_[-(free.estimate_xy_m[1] - S[:, 1]), free.estimate_xy_m[0] - S[:, 0]]
        H /= np.sum((free.estimate_xy_m - S) ** 2, axis=1)[:, None]
        g = H.T @ free.residuals_rad / SIG**2
        assert np.sqrt(g @ free.cov_m2 @ g) < 1e-5


def test_monte_carlo_unbiased_and_nees_chi_square_consistent():
    """300 random geometries (30 bearings around a random target, ranges 50-200 m),
    sigma = 15 deg.  Unbiased: the summed error, whitened by the summed CRLBs, is
    chi-square(2).  Consistent: the mean NEES lies in the 99.9 % interval of
    chi-square(2 M) / M, and the share of NEES above the chi2(2) 95 % point is binomial."""
    rng = np.random.default_rng(2024)
    M, N = 300, 30
    errs, bounds, nees_est = [], [], []
    for _ in range(M):
        truth = rng.uniform(-100, 100, 2)
        S = ring(rng, truth, N)
        z = wrap_angle(bearing(S, truth) + rng.normal(0, SIG, N))
        res = solve_batch(z, S, SIG)
        assert res.ok, res.message
        e = res.estimate_xy_m - truth
        errs.append(e)
        bounds.append(crlb(S, truth, SIG))
        nees_est.append(nees(e, res.cov_m2))
    e_sum = np.sum(errs, axis=0)
    T = float(e_sum @ np.linalg.solve(np.sum(bounds, axis=0), e_sum))
    assert T < chi2.ppf(0.999, 2), f"bias statistic {T:.2f}"
    lo, hi = nees_interval(M, probability=0.999)
    mean_nees = float(np.mean(nees_est))
    assert lo < mean_nees < hi, f"mean NEES {mean_nees:.3f} not in [{lo:.3f}, {hi:.3f}]"
    tail = int(np.sum(np.array(nees_est) > chi2.ppf(0.95, 2)))
    assert binom.ppf(0.0005, M, 0.05) <= tail <= binom.ppf(0.9995, M, 0.05)


def test_wrapping_rotation_invariance_across_pi():
    rng = np.random.default_rng(13)
    truth = np.array([-150.0, 5.0])
    S = np.c_[rng.uniform(-20, 20, 12), rng.uniform(-60, 60, 12)]
    z = wrap_angle(bearing(S, truth) + rng.normal(0, SIG, 12))
    assert np.any(z > 2.8) and np.any(z < -2.8)
    a = solve_batch(z, S, SIG)
    th = 1.1
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    b = solve_batch(wrap_angle(z + th), S @ R.T, SIG)
    assert a.ok and b.ok
    assert np.allclose(R @ a.estimate_xy_m, b.estimate_xy_m, atol=1e-6)
    assert np.allclose(R @ a.cov_m2 @ R.T, b.cov_m2, rtol=1e-6)
    assert np.all(np.abs(a.residuals_rad) < 1.2)  # wrapped, never ~2 pi


def test_ambiguous_bearings_are_invariant_to_which_half_was_reported():
    rng = np.random.default_rng(21)
    truth = np.array([10.0, 20.0])
    S = ring(rng, truth, 12)
    z = bearing(S, truth) + rng.normal(0, SIG, 12)
    flipped = wrap_angle(z + math.pi * rng.integers(0, 2, 12))
    plain = solve_batch(z, S, SIG)
    amb = solve_batch(flipped, S, SIG, ambiguous=True)
    amb_ref = solve_batch(z, S, SIG, ambiguous=True)
    assert amb.ok and np.allclose(amb.estimate_xy_m, amb_ref.estimate_xy_m, atol=1e-8)
    assert np.linalg.norm(amb.estimate_xy_m - plain.estimate_xy_m) < 1.0
    # the flipped set read as unambiguous is a different (worse) problem
    assert solve_batch(flipped, S, SIG).cost > amb.cost + 10.0


def test_prior_makes_a_single_bearing_solvable_map():
    res = solve_batch([0.0], [[-100.0, 0.0]], SIG, prior_mean=[0.0, 10.0],
                      prior_cov=20.0**2 * np.eye(2))
    assert res.ok
    assert abs(res.estimate_xy_m[1]) < 10.0  # pulled towards the bearing line y = 0
    # information = prior information + that of the bearing at the MAP point
    F = fisher_information([[-100.0, 0.0]], res.estimate_xy_m, SIG)
    assert np.allclose(np.linalg.inv(res.cov_m2), np.eye(2) / 20.0**2 + F, rtol=1e-9)
    lo, hi = np.linalg.eigvalsh(res.cov_m2)
    assert lo < 20.0**2 * 0.7 and hi == pytest.approx(20.0**2, rel=1e-3)


# ---------------------------------------------------------------- degenerate geometry
@pytest.fixture
def no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def test_all_sensors_collinear_with_target(no_warnings):
    S = np.array([[-100.0, 0.0], [-50.0, 0.0], [0.0, 0.0]])
    res = solve_batch(np.zeros(3), S, SIG)  # the target lies on the x axis, east
    assert res.status == "degenerate" and not res.ok and res.rank == 1
    assert _finite(res)
    assert abs(res.estimate_xy_m[1]) < 1e-9 and res.estimate_xy_m[0] > 0.0  # on the ray
    assert res.cov_m2[0, 0] == pytest.approx(UNOBSERVED_VAR_M2, rel=1e-6)  # along the line
    assert res.cov_m2[1, 1] < 1e3  # across it the bearings do inform
    assert "degenerate" in res.message


def test_single_bearing_and_one_spot(no_warnings):
    one = solve_batch([0.7], [[3.0, 4.0]], SIG)
    assert one.status == "degenerate" and one.rank == 1 and _finite(one)
    assert bearing([3.0, 4.0], one.estimate_xy_m) == pytest.approx(0.7)
    spot = solve_batch([0.1, 0.5, 0.9], [[3.0, 3.0]] * 3, SIG)
    assert spot.status == "degenerate" and _finite(spot)
    assert np.linalg.norm(spot.estimate_xy_m - [3.0, 3.0]) > 0.5  # not on the sensor
    none = solve_batch([], np.zeros((0, 2)), SIG)
    assert none.status == "no_measurements" and none.rank == 0 and _finite(none)


def test_parallel_and_diverging_rays(no_warnings):
    par = solve_batch([0.5, 0.5, 0.5], [[0, 0], [0, 10], [0, 20]], SIG)
    assert par.status == "diverged" and not par.ok and _finite(par)
    div = solve_batch([0.1, -0.1], [[0, 10], [0, -10]], SIG)
    assert not div.ok and _finite(div)


def test_likelihood_peak_on_a_sensor_is_reported(no_warnings):
    # ten noisy bearings where the MLE runs onto sensor 0 (found by random search)
    S = np.array([[-100.051, -56.8], [92.591, 46.51], [-0.327, 52.557], [-12.419, -14.907],
                  [-19.781, 9.514], [-233.183, -106.554], [-152.543, 3.719],
                  [-200.577, 68.355], [50.541, 26.432], [-203.146, -67.062]])
    z = np.array([0.40758, -2.0877, -2.27782, -2.35247, -2.34165, -0.08042, -1.00974,
                  -0.98455, -2.17662, 0.24076])
    res = solve_batch(z, S, SIG)
    assert res.status == "at_sensor" and not res.ok and _finite(res)


def test_batch_estimator_interface_and_gate():
    rng = np.random.default_rng(3)
    truth = np.array([5.0, -5.0])
    S = ring(rng, truth, 10)
    z = bearing(S, truth) + rng.normal(0, SIG, 10)
    est = BatchEstimator(sigma_rad=SIG)
    for zi, si in zip(z, S):
        assert est.update(zi, si).accepted
    ref = solve_batch(z, S, SIG)
    assert est.ready
    assert np.allclose(est.estimate(), ref.estimate_xy_m, atol=1e-6)
    assert np.allclose(est.covariance(), ref.cov_m2, rtol=1e-5)
    gated = BatchEstimator(sigma_rad=SIG, gate_nis=9.0)
    for zi, si in zip(z, S):
        gated.update(zi, si)
    res = gated.update(bearing(S[0], truth) + 2.0, S[0])
    assert not res.accepted and res.reason.startswith("gated") and len(gated.rejected) == 1


def test_the_few_bearing_solve_is_the_numpy_one_to_rounding():
    """A fix of a few bearings runs in Python floats (``_FewProblem``): its residuals,
    cost, information, gradient and second-order term are the vectorized ones to 1e-12,
    for signed, ambiguous and mixed bearings, with a prior and without, at points near
    and on the far side of the sensors (residuals near +-pi/2 and +-pi)."""
    from twin.estimation.batch import FEW_BEARINGS, _FewProblem, _Problem

    rng = np.random.default_rng(5)
    for trial in range(60):
        n = int(rng.integers(1, FEW_BEARINGS + 1))
        sx, sy = rng.uniform(-50, 50, n), rng.uniform(-50, 50, n)
        z = rng.uniform(-4, 4, n)
        w = 1.0 / rng.uniform(0.01, 0.2, n) ** 2
        amb = [np.ones(n, bool), np.zeros(n, bool), rng.random(n) < 0.5][trial % 3]
        prior = None if trial % 2 else (rng.uniform(-9, 9, 2), np.diag(rng.uniform(5, 500, 2)))
        a, b = _Problem(z, sx, sy, w, amb, prior), _FewProblem(z, sx, sy, w, amb, prior)
        for x in rng.uniform(-80, 80, (4, 2)):
            assert np.allclose(b.residuals(*x), a.residuals(*x), rtol=0, atol=1e-12)
            assert math.isclose(b.cost(*x), a.cost(*x), rel_tol=1e-12)
            la, lb = np.array(a.linearize(*x)), np.array(b.linearize(*x))
            assert np.allclose(lb, la, rtol=1e-11, atol=1e-12 * np.max(np.abs(la))), (trial, la, lb)


def test_a_problem_solved_from_several_starts_is_each_solve_batch():
    """``BatchProblem`` checks the bearings once; each of its solves, one after the other
    on the same problem, is ``solve_batch`` from that start, bit for bit (few and many
    bearings, with the sensor position error, correlated positions, another correlation
    after them, and a prior)."""
    from twin.estimation.batch import FEW_BEARINGS, BatchProblem

    rng = np.random.default_rng(8)
    truth = np.array([20.0, 35.0])
    for n in (3, FEW_BEARINGS + 4):
        S = rng.uniform(-80.0, 80.0, (n, 2))
        z = bearing(S, truth) + rng.normal(0.0, SIG, n)
        corr = np.exp(-np.abs(np.subtract.outer(np.arange(n), np.arange(n))) / 3.0)
        kw = dict(ambiguous=True, prior_mean=[0.0, 0.0], prior_cov=70.0**2 * np.eye(2), position_sigma_m=2.5)
        problem = BatchProblem(z, S, SIG, **kw)
        other = np.exp(-np.abs(np.subtract.outer(np.arange(n), np.arange(n))) / 1.5)
        starts = [None, (10.0, 10.0), (-40.0, 60.0), truth, (10.0, 10.0), (-40.0, 60.0)]
        for j, x0 in enumerate(starts):
            # (the last start under another correlation: the sandwich's kept terms are that corr's)
            extra = dict(position_corr=other if j == len(starts) - 1 else corr,
                         common_sigma_rad=math.radians(2.0)) if x0 is not None else {}
            a = problem.solve(x0, start_at_x0=x0 is not None, **extra)
            b = solve_batch(z, S, SIG, x0=x0, start_at_x0=x0 is not None, **kw, **extra)
            for f in ("estimate_xy_m", "cov_m2", "information", "residuals_rad", "sigma_used_rad"):
                assert np.array_equal(getattr(a, f), getattr(b, f)), f
            assert (a.status, a.rank, a.iterations, a.cost, a.message, a.min_range_m) == \
                (b.status, b.rank, b.iterations, b.cost, b.message, b.min_range_m)
    with pytest.raises(ValueError, match="x0 must be a finite point"):
        BatchProblem(z, S, SIG).solve((math.nan, 0.0))
    with pytest.raises(ValueError, match="start_at_x0 needs x0"):
        BatchProblem(z, S, SIG).solve(start_at_x0=True)


def _reference_gauss_newton(prob, xa, xb, max_iter, tol_sigma, cx, cy, max_range, seen):
    """``_gauss_newton`` as it was: every trial point linearized. Counts in ``seen`` the
    steps shorter than tol_sigma taken and refused, and the steps taken and refused right
    after a refused one."""
    J, F00, F01, F11, g0, g1, T00, T01 = prob.linearize(xa, xb)
    mu, status, it, tol2 = 1e-3, "max_iterations", 0, tol_sigma * tol_sigma
    ra = rb = math.nan
    rejected = None
    after = False
    while it < max_iter:
        it += 1
        tr = F00 + F11
        if not tr > 0.0:
            status = "degenerate"
            break
        a, b, c = F00 - T00, F01 - T01, F11 + T00
        if not (a > 0.0 and a * c - b * b > 1e-12 * tr * tr):
            a, b, c = F00, F01, F11
        damp = mu * 0.5 * tr
        a += damp
        c += damp
        det = a * c - b * b
        d0 = (c * g0 - b * g1) / det
        d1 = (a * g1 - b * g0) / det
        step2 = F00 * d0 * d0 + 2.0 * F01 * d0 * d1 + F11 * d1 * d1
        na, nb = xa + d0, xb + d1
        lin = rejected if (na == ra and nb == rb and na != 0.0 and nb != 0.0) else prob.linearize(na, nb)
        Jn = lin[0]
        if Jn <= J:
            seen["taken_short"] += step2 <= tol2
            seen["taken_after_refused"] += after
            after = False
            xa, xb = na, nb
            decrease = J - Jn
            J, F00, F01, F11, g0, g1, T00, T01 = lin
            mu = max(mu * 0.1, 1e-12)
            if math.hypot(xa - cx, xb - cy) > max_range:
                status = "diverged"
                break
            if step2 <= tol2 or decrease <= 1e-15 * max(J, 1e-300):
                status = "converged"
                break
        else:
            seen["refused_short"] += step2 <= tol2
            seen["refused_after_refused"] += after
            after = True
            ra, rb, rejected = na, nb, lin
            mu *= 10.0
            if mu > 1e12:
                status = "converged"
                break
    return xa, xb, status, it


def test_cost_and_information_are_linearize_bit_for_bit():
    """``cost`` and ``information`` (what the solve evaluates where it needs no gradient)
    are ``linearize``'s J and (J, F00, F01, F11) to the last bit, numpy and Python floats,
    signed, ambiguous and mixed bearings, with a prior and without, on a sensor too."""
    from twin.estimation.batch import FEW_BEARINGS, _FewProblem, _Problem

    rng = np.random.default_rng(11)
    for trial in range(90):
        n = int(rng.integers(1, FEW_BEARINGS + 6))
        sx, sy = rng.uniform(-50, 50, n), rng.uniform(-50, 50, n)
        z, w = rng.uniform(-4, 4, n), 1.0 / rng.uniform(0.01, 0.2, n) ** 2
        amb = [np.ones(n, bool), np.zeros(n, bool), rng.random(n) < 0.5][trial % 3]
        prior = None if trial % 2 else (rng.uniform(-9, 9, 2), np.diag(rng.uniform(5, 500, 2)))
        for cls in (_Problem, _FewProblem) if n <= FEW_BEARINGS else (_Problem,):
            p = cls(z, sx, sy, w, amb, prior)
            for x in [*rng.uniform(-80, 80, (4, 2)), (sx[0], sy[0])]:
                lin = p.linearize(float(x[0]), float(x[1]))
                assert p.cost(float(x[0]), float(x[1])) == lin[0]
                assert p.information(float(x[0]), float(x[1])) == tuple(lin[:4])


def test_gauss_newton_is_the_iteration_that_linearizes_every_trial_point():
    """``_gauss_newton`` evaluates only the cost of a step shorter than tol_sigma (taken, it
    ends the iteration) and of a step after a refused one (linearized once taken): the same
    iterates, point, status and count as linearizing every trial, bit for bit, over noisy
    ambiguous fixes from scattered starts (steps refused at that length, the numerically
    flat end, steps taken and refused after refused ones included)."""
    from collections import Counter

    from twin.estimation.batch import BatchProblem, _gauss_newton

    rng = np.random.default_rng(12)
    seen = Counter()
    for trial in range(150):
        n = int(rng.integers(1, 9))
        truth = rng.uniform(-30, 30, 2)
        S = rng.uniform(-60.0, 60.0, (n, 2))
        z = bearing(S, truth) + rng.normal(0.0, 0.26, n)
        kw = dict(prior_mean=truth + rng.normal(0, 10, 2), prior_cov=25.0**2 * np.eye(2)) if trial % 3 else {}
        bp = BatchProblem(z, S, 0.26, ambiguous=trial % 2 == 0, position_sigma_m=2.5, **kw)
        for x0 in rng.uniform(-60, 60, (3, 2)):
            prob = bp.problem(bp._weights(*x0))
            for tol in (1e-6, 1e-9):
                args = (50, tol, bp.cx, bp.cy, 1e4 * bp.spread)
                got = _gauss_newton(prob, float(x0[0]), float(x0[1]), *args)
                assert got == _reference_gauss_newton(prob, float(x0[0]), float(x0[1]), *args, seen)
    assert seen["taken_short"] > 100 and seen["refused_short"] > 0, seen
    assert seen["taken_after_refused"] > 50 and seen["refused_after_refused"] > 50, seen


def test_the_wraps_skipped_inside_the_interval_leave_the_residual_as_the_full_wraps_do():
    """``_FewProblem`` skips a wrap where r is well inside (-pi, pi) (|r| < 3; the axial one
    for |r| < 1.5): there the full wraps give r itself, bit for bit, and its cost is the
    sum of the fully wrapped residuals (``residuals``) in order, for bearings and points
    that wrap (z over +-10 rad) and ones that do not."""
    from twin.estimation.batch import _FewProblem
    from twin.estimation.measurement import TWO_PI

    rng = np.random.default_rng(13)
    edge = [np.nextafter(v, 0.0) for v in (3.0, -3.0, 1.5, -1.5)] + [0.0, -0.0, 1e-300, -2.9999, 1.4999]
    for r in [*edge, *rng.uniform(-3.0, 3.0, 2000)]:
        assert r - TWO_PI * math.floor((r + math.pi) / TWO_PI) == r
        if -1.5 < r < 1.5:
            r2 = 2.0 * r
            assert 0.5 * (r2 - TWO_PI * math.floor((r2 + math.pi) / TWO_PI)) == r
    for trial in range(90):
        n = int(rng.integers(1, 9))
        sx, sy = rng.uniform(-50, 50, n), rng.uniform(-50, 50, n)
        z, w = rng.uniform(-10, 10, n), 1.0 / rng.uniform(0.01, 0.2, n) ** 2
        amb = [np.ones(n, bool), np.zeros(n, bool), rng.random(n) < 0.5][trial % 3]
        p = _FewProblem(z, sx, sy, w, amb, None)
        for x in rng.uniform(-80, 80, (4, 2)):
            J = 0.0
            for wi, ri in zip(w.tolist(), p.residuals(*x).tolist()):
                J += wi * (ri * ri)
            assert p.cost(*x) == J

"""Offline solvers of thesis chapter 6 (twin.multirobot.offline): Eq 3.24 at the
returned counts and not with one fewer, Algorithm 6.3 -> 6.2 as r_c -> infinity,
Theorem 6.2's factor 2, Theorem 6.1's sigma / sqrt(k)."""

import math

import numpy as np
import pytest

from twin.multirobot import offline as O

THESIS = dict(sigma_rad=math.pi / 12, lambda_d=1 / 25, t_m_s=120.0)  # 7.2.2: 5 m, 15 deg, ~2 min
CASES = [((140.0, 0.0), (0.0, 0.0), THESIS),
         ((30.0, -50.0), (12.0, 7.0), dict(sigma_rad=0.2, lambda_d=0.5, t_m_s=2.0)),
         ((3.0, 0.0), (0.0, 0.0), dict(sigma_rad=1.0, lambda_d=3.0, t_m_s=0.1))]


def _one_fewer(plan):
    for u, cs in enumerate(plan.counts):
        for i, c in enumerate(cs):
            fewer = [list(x) for x in plan.counts]
            fewer[u][i] = c - 1
            yield plan.min_eig_with(fewer)


def _plans(s0, x, kw):
    yield O.one_robot(s0, x, **kw)
    yield O.two_robots(s0, x, **kw)
    yield O.n_robots(s0, x, 4, **kw)
    yield O.n_robots(s0, x, 6, **kw)
    yield O.communication_constrained(s0, x, 0.05 * math.dist(s0, x), **kw)
    yield O.communication_constrained(s0, x, 0.05 * math.dist(s0, x), n=4, **kw)


@pytest.mark.parametrize("s0, x, kw", CASES)
def test_eq_3_24_met_at_counts_and_not_with_one_fewer(s0, x, kw):
    for plan in _plans(s0, x, kw):
        assert plan.meets, (plan.algorithm, plan.min_eig, plan.lambda_d)
        assert plan.min_eig == pytest.approx(kw["lambda_d"], rel=1e-3)  # on the boundary: nothing wasted
        for lam in _one_fewer(plan):
            assert lam < kw["lambda_d"] * (1 - 1e-6), plan.algorithm
        # the reported cost is Eq 3.23 of the plan's own paths
        for locs, cs, meet, c in zip(plan.locations, plan.counts, plan.rendezvous_xy_m, plan.robot_cost_s):
            pts = [plan.start_xy_m, *locs, meet]
            length = sum(math.dist(a, b) for a, b in zip(pts, pts[1:]))
            assert c == pytest.approx(kw["t_m_s"] * sum(cs) + length, rel=1e-9)


def test_one_robot_first_location_on_the_line_and_better_than_brute_force():
    s0, x, kw = (5.0, 0.0), (0.0, 0.0), dict(sigma_rad=1.0, lambda_d=4.0, t_m_s=0.1)
    plan = O.one_robot(s0, x, **kw)
    (s1, s2), (n1, n2) = plan.locations[0], plan.counts[0]
    assert abs(s1[1]) < 1e-12 and 0 < s1[0] < 5  # Lemma 6.3: on the line s0 -> x*
    # no two-location plan on a fine grid with the same counts is cheaper and feasible
    r1 = np.linspace(0.01, 1.5, 150)[:, None, None]
    px = np.linspace(-0.3, 1.5, 150)[None, :, None]
    py = np.linspace(0.002, 1.2, 150)[None, None, :]

    def info(sx, sy, n):  # Eq 6.1 terms of n bearings from (sx, sy), target at the origin, sigma 1
        r2 = sx * sx + sy * sy
        return n * sy * sy / r2**2, -n * sx * sy / r2**2, n * sx * sx / r2**2

    a1, b1, c1 = info(r1, 0.0 * r1, n1)
    a2, b2, c2 = info(px, py, n2)
    a, b, c = a1 + a2, b1 + b2, c1 + c2
    lam_min = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    cost = 0.1 * (n1 + n2) + np.abs(5 - r1) + np.hypot(px - r1, py)
    assert plan.cost_s <= float(np.min(np.where(lam_min >= 4.0, cost, np.inf))) + 1e-9
    assert plan.cost_s > 0.1 * (n1 + n2) + 5 - math.sqrt(n1 / 4.0)  # the lower bound it enumerates by


def test_two_robots_symmetric_on_the_tangent_circle():
    plan = O.two_robots((140.0, 0.0), (0.0, 0.0), **THESIS)
    (u,), (v,) = plan.locations
    assert u[0] == pytest.approx(v[0]) and u[1] == pytest.approx(-v[1]) and u[1] > 0  # Lemma 6.4
    n = plan.counts[0][0]
    r_lam = 0.5 * math.sqrt(2 * n / (THESIS["lambda_d"] * THESIS["sigma_rad"] ** 2))
    assert math.hypot(u[0], u[1] - r_lam) == pytest.approx(r_lam, rel=1e-9)  # Eq 6.19's circle
    d, rl2 = 140.0, n / (2 * THESIS["lambda_d"] * THESIS["sigma_rad"] ** 2)
    assert plan.cost_s == pytest.approx(math.sqrt(d * d + rl2) - math.sqrt(rl2) + n * THESIS["t_m_s"])  # Eq 6.20


def test_theorem_6_1_is_algorithm_6_2_with_sigma_over_sqrt_k():
    four = O.n_robots((140.0, 0.0), (0.0, 0.0), 4, **THESIS)
    pair = O.two_robots((140.0, 0.0), (0.0, 0.0), **dict(THESIS, sigma_rad=THESIS["sigma_rad"] / math.sqrt(2)))
    assert four.locations[0] == pair.locations[0] and four.locations[2] == pair.locations[0]
    assert four.cost_s == pytest.approx(pair.cost_s)
    assert four.cost_s < O.two_robots((140.0, 0.0), (0.0, 0.0), **THESIS).cost_s


@pytest.mark.parametrize("s0, x, kw", CASES)
def test_algorithm_6_3_tends_to_6_2(s0, x, kw):
    free = O.two_robots(s0, x, **kw)
    sep = math.dist(*(p[0] for p in free.locations))
    for rc in (math.inf, 1e12, 1.01 * sep):  # anything above the pair's separation changes nothing
        cc = O.communication_constrained(s0, x, rc, **kw)
        assert cc.counts == free.counts
        assert cc.cost_s == pytest.approx(free.cost_s, rel=1e-9)
        for a, b in zip(cc.locations, free.locations):
            assert math.dist(a[0], b[0]) < 1e-6 * max(1.0, math.dist(s0, x))


@pytest.mark.parametrize("s0, x, kw", CASES)
def test_theorem_6_2_within_twice_the_unconstrained_cost(s0, x, kw):
    free = O.two_robots(s0, x, **kw)
    sep = math.dist(*(p[0] for p in free.locations))
    costs = []
    for frac in (0.9, 0.5, 0.1, 1e-3):
        cc = O.communication_constrained(s0, x, frac * sep, **kw)
        assert free.cost_s <= cc.cost_s + 1e-9 < 2 * free.cost_s
        (mu,), (mv,) = cc.rendezvous_xy_m[0:1], cc.rendezvous_xy_m[1:2]
        assert math.dist(mu, mv) <= frac * sep * (1 + 1e-9)  # they end within range
        costs.append(cc.cost_s)
    assert costs == sorted(costs) and costs[-1] > costs[0]  # a shorter link costs more


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="sigma_rad"):
        O.two_robots((1, 0), (0, 0), sigma_rad=0.0, lambda_d=1, t_m_s=1)
    with pytest.raises(ValueError, match="even"):
        O.n_robots((1, 0), (0, 0), 3, sigma_rad=1, lambda_d=1, t_m_s=1)
    with pytest.raises(ValueError, match="comm_range_m"):
        O.communication_constrained((1, 0), (0, 0), 0.0, sigma_rad=1, lambda_d=1, t_m_s=1)

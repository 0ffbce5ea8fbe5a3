"""Pure planners of the executive: coverage lanes, sensing circles, energy budget."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import LineString, Polygon

from twin.missions import coverage as C
from twin.missions.circles import fit_circle, fit_disc_detections, prior_from_circle
from twin.missions.energy import EnergyBudget, OdometerVehicle
from twin.physics.navigation import WaterMap

LAKE = Polygon([(0, 0), (1000, 0), (1000, 700), (0, 700)], holes=[[(400, 250), (600, 250), (600, 450), (400, 450)]])


# ------------------------------------------------------------------ coverage
def test_lane_spacing_and_count():
    assert C.lane_spacing_m(100.0, 0.0) == 200.0
    assert C.lane_spacing_m(80.0, 0.25) == pytest.approx(120.0)
    with pytest.raises(ValueError):
        C.lane_spacing_m(0.0)
    lanes = C.lanes(LAKE, 100.0, angle_rad=0.0)
    ys = sorted({round(l.start_xy[1], 6) for l in lanes})
    assert len(ys) == 7  # 700 m tall, 100 m apart: 7 lines, 50 m from each shore
    assert ys[0] == pytest.approx(50.0) and ys[-1] == pytest.approx(650.0)
    assert np.allclose(np.diff(ys), 100.0)


def test_lanes_go_around_the_island_and_cover_the_lake():
    inner = WaterMap(LAKE, clearance_m=10.0).water  # as the executive plans: off the shores
    lanes = C.lanes(inner, 100.0, angle_rad=0.0)
    island = Polygon([(400, 250), (600, 250), (600, 450), (400, 450)])
    for l in lanes:
        seg = LineString([l.start_xy, l.end_xy])
        assert seg.intersection(island.buffer(-1e-3)).length < 1e-6  # no lane crosses the island
        assert LAKE.buffer(1e-6).contains(seg)
    split = [l for l in lanes if 240 < l.start_xy[1] < 460]
    assert len(split) == 2 * len({round(l.start_xy[1]) for l in split})  # those lines are cut in two
    wm = WaterMap(LAKE)
    tour = C.plan_tour(lanes, (20, 20), wm.route_length, 200.0)
    assert len(tour) == len(lanes)
    assert C.covered_fraction(LAKE, tour, 50.0 + 15.0) > 0.98  # spacing / 2 (+ the shore margin): all but corners
    on, off = C.tour_length_m(tour, (20, 20), wm.route_length)
    assert on == pytest.approx(sum(l.length_m for l in lanes))
    assert off < 0.5 * on


def test_sweep_angle_follows_the_long_side():
    long_ns = Polygon([(0, 0), (200, 0), (200, 900), (0, 900)])
    assert abs(math.cos(C.sweep_angle_rad(long_ns))) < 1e-6  # lanes north-south
    lanes = C.lanes(long_ns, 100.0)
    assert len(lanes) == 2


def test_regions_restrict_the_lanes():
    region = [(0, 0), (300, 0), (300, 300), (0, 300)]
    lanes = C.region_lanes(LAKE, [region], 100.0, 0.0)
    assert lanes and all(max(l.start_xy[0], l.end_xy[0]) <= 300 + 1e-6 for l in lanes)


# ------------------------------------------------------------------ circles
def test_circle_through_three_and_four_points():
    c, r = np.array([10.0, -5.0]), 80.0
    ang = np.array([0.3, 1.9, 4.0])
    pts = c + r * np.column_stack([np.cos(ang), np.sin(ang)])
    f = fit_circle(pts)
    assert f.method == "least-squares"
    assert np.allclose(f.center_xy_m, c, atol=1e-6) and f.radius_m == pytest.approx(r)
    rng = np.random.default_rng(1)
    ang = np.array([0.1, 1.7, 3.2, 4.8])
    noisy = c + r * np.column_stack([np.cos(ang), np.sin(ang)]) + rng.normal(0, 1.0, (4, 2))
    f = fit_circle(noisy)
    assert math.dist(f.center_xy_m, c) < 3.0 and abs(f.radius_m - r) < 3.0


def test_diameter_cases_and_errors():
    f = fit_circle([(0, 0), (100, 0)])  # 8.2.2 case 1: Y halfway along X A'
    assert f.method == "diameter" and f.center_xy_m == (50.0, 0.0) and f.radius_m == 50.0
    f = fit_circle([(0, 0), (40, 0), (100, 0), (0.1, 0)])  # on one line
    assert f.method == "diameter" and f.radius_m == pytest.approx(50.0)
    with pytest.raises(ValueError):
        fit_circle([(1, 1), (1.2, 1.1)])  # one distinct point


def test_prior_is_the_circle_as_three_sigma():
    f = fit_circle([(100, 0), (0, 100), (-100, 0)])
    m, P = prior_from_circle(f)
    assert np.allclose(m, 0, atol=1e-9)
    assert np.allclose(P, (100.0 / 3) ** 2 * np.eye(2))
    _, P = prior_from_circle(f, min_sigma_m=50.0)
    assert P[0, 0] == pytest.approx(2500.0)


def test_soft_disc_fit_recovers_a_fuzzy_disc():
    rng = np.random.default_rng(3)
    c, r = np.array([300.0, 200.0]), 90.0
    pts = c + rng.uniform(-200, 200, (400, 2))
    d = np.hypot(*(pts - c).T)
    p = 0.01 + 0.96 / (1 + np.exp((d - r) / 8.0))
    heard = rng.random(len(pts)) < p
    init = fit_circle([c + (r + 30) * np.array([1, 0]), c + (r - 20) * np.array([0, 1]), c - r * np.array([1, 0])])
    f = fit_disc_detections(pts[heard], pts[~heard], init)
    assert math.dist(f.center_xy_m, c) < 8.0 and abs(f.radius_m - r) < 8.0


def test_soft_disc_gradient_and_hessian_are_the_likelihoods():
    """``_disc_nll``'s gradient and Hessian are the central differences of its cost and
    gradient (heard and unheard dwells, inside, on and outside the edge)."""
    from twin.missions.circles import _disc_nll

    rng = np.random.default_rng(4)
    P = rng.uniform(-150, 150, (120, 2))
    heard = rng.random(120) < 0.5
    x = np.array([10.0, -5.0, 80.0])
    sgn = np.where(heard, -1.0, 1.0)
    f, g, H = _disc_nll(P, heard, sgn, *x, 8.0, 0.01, 0.96)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-4
        fp, gp, _ = _disc_nll(P, heard, sgn, *(x + e), 8.0, 0.01, 0.96)
        fm, gm, _ = _disc_nll(P, heard, sgn, *(x - e), 8.0, 0.01, 0.96)
        assert g[i] == pytest.approx((fp - fm) / 2e-4, rel=1e-6, abs=1e-9)
        assert np.allclose(H[i], (gp - gm) / 2e-4, rtol=1e-5, atol=1e-8)
    assert np.array_equal(H, H.T)


# ------------------------------------------------------------------ energy
def test_budget_learns_consumption_and_guards_the_reserve():
    wm = WaterMap(LAKE)
    b = EnergyBudget(wm, (20, 20), reserve_soc=0.15, speed_mps=1.0, duration_s=21600.0, margin=1.0)
    a_true, b_true = 4e-5, 2.2e-5  # soc per metre, per second
    rng = np.random.default_rng(0)
    for _ in range(40):
        d, t = rng.uniform(0, 300), rng.uniform(50, 400)
        b.observe(d, t, a_true * d + b_true * t)
    a, bb = b.rates
    assert a == pytest.approx(a_true, rel=0.02) and bb == pytest.approx(b_true, rel=0.02)
    far = (980.0, 40.0)  # straight home along the south shore
    home = b.home_cost(far)
    assert home.distance_m == pytest.approx(math.dist(far, (20, 20)), rel=1e-6)
    assert home.soc == pytest.approx(home.distance_m * (a + bb), rel=0.02)
    assert b.check(0.9, 0.0, far) is None
    why = b.check(0.15 + 0.5 * home.soc, 0.0, far)
    assert why and why.startswith("battery reserve")
    assert b.check(0.9, 21000.0, far).startswith("duration limit")
    assert b.check(0.9, 0.0, (500, 350)) == "home unreachable from there"  # on the island, no way off


def test_budget_rates_follow_every_change_of_its_equations():
    b = EnergyBudget(WaterMap(LAKE), (20, 20), reserve_soc=0.15, speed_mps=1.0, duration_s=21600.0)

    def solved():
        a, c = np.linalg.solve(b._A, b._y)
        return max(float(a), 0.0), max(float(c), 0.0)

    first = b.rates
    assert first == solved() and b.rates is first  # asked again: not solved again
    b.observe(100.0, 200.0, 0.04)
    assert b.rates == solved() != first
    A, y = b._A.copy(), b._y.copy()
    b.observe(300.0, 10.0, 0.05)
    b._A, b._y = A, y  # as a resumed executive puts them back
    assert b.rates == solved()


def test_odometer_counts_goto_distances():
    import simpy

    from twin.devices import GotoResult

    env = simpy.Environment()

    class V:
        def goto(self, x, y):
            return env.timeout(10, value=GotoResult(True, "", 12.5))

        def stop(self):
            return env.timeout(0)

        def pose(self):
            return None

    odo = OdometerVehicle(V())

    def drive():
        yield odo.goto(1, 2)
        yield odo.goto(3, 4)

    env.process(drive())
    env.run()
    assert odo.odometer_m == 25.0

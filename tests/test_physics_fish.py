"""Tag motion models (twin.physics.fish): streams, speed cap, drift, diurnal, the water."""

from __future__ import annotations

import numpy as np
import shapely

from twin.physics.fish import FishMotion
from twin.rng import stream

LAKE = shapely.Polygon([(0, 0), (1000, 0), (1000, 600), (0, 600)])
HOUR = 3600.0


def fish(model="random_walk", **kw) -> FishMotion:
    return FishMotion((500.0, 300.0), LAKE, model, kw.pop("sigma", 0.05), 60.0, stream(5, "fish", "t"), **kw)


def test_uncapped_random_walk_draws_what_it_always_drew():
    """The pre-existing walk, reimplemented: same stream, same knots bit for bit."""
    rng, xy, knots = stream(5, "fish", "t"), np.array([500.0, 300.0]), []
    for _ in range(200):
        v = rng.normal(0.0, 0.05, 2) * 60.0
        nxt = xy + v
        if not shapely.contains_xy(LAKE, *nxt):
            nxt = xy - v if shapely.contains_xy(LAKE, *(xy - v)) else xy
        xy = nxt
        knots.append(xy)
    got = fish().positions_at(np.arange(1, 201) * 60.0)
    assert np.array_equal(got, np.array(knots))


def test_speed_cap_binds_and_holds():
    steps = np.diff(fish(sigma=0.2, max_speed_mps=0.1).positions_at(np.arange(0, 500) * 60.0), axis=0)
    speed = np.hypot(*steps.T) / 60.0
    assert speed.max() <= 0.1 + 1e-12
    assert np.mean(speed > 0.0999) > 0.5  # sigma 0.2 m/s per axis: the cap is usually what limits
    free = np.diff(fish(sigma=0.2).positions_at(np.arange(0, 500) * 60.0), axis=0)
    assert (np.hypot(*free.T) / 60.0).max() > 0.2


def test_drift_gathers_at_the_nearest_site():
    f = fish("drift", sites=[(850.0, 450.0), (100.0, 50.0)], cruise_mps=0.1, sigma=0.02)
    late = f.positions_at(np.arange(3, 6, 0.1) * HOUR)  # ~500 m to go at 0.1 m/s: there after ~1.4 h
    assert np.hypot(*(late - (850.0, 450.0)).T).max() < 25.0
    walk = fish(sigma=0.02).positions_at(np.arange(3, 6, 0.1) * HOUR)
    assert np.hypot(*(walk - (850.0, 450.0)).T).min() > 100.0


def test_diurnal_moves_between_day_and_night_sites():
    day, night = (200.0, 300.0), (800.0, 300.0)
    f = fish("diurnal", sites=[day, night], cruise_mps=0.2, sigma=0.01, day_start_h=6.0, night_start_h=18.0)
    at = lambda h: f.position_at(h * HOUR)  # noqa: E731
    for d in (0, 1, 2):
        assert np.hypot(*(at(24 * d + 4.0) - night)) < 15.0  # nights: at the night site
        assert np.hypot(*(at(24 * d + 12.0) - day)) < 15.0  # days: at the day site


def test_every_model_stays_in_the_water():
    shore = [(999.0, 599.0), (1.0, 1.0)]  # sites on the shore pull the fish against it
    for f in (fish(sigma=0.5), fish("drift", sites=shore[:1], cruise_mps=0.5),
              fish("diurnal", sites=shore, cruise_mps=0.5, sigma=0.3)):
        xy = f.positions_at(np.arange(0, 2000) * 60.0)
        assert shapely.contains_xy(LAKE, xy[:, 0], xy[:, 1]).all()


def evader(strategy="away", robot=(450.0, 300.0), **kw) -> FishMotion:
    return FishMotion((500.0, 300.0), LAKE, "evader", kw.pop("sigma", 0.0), 60.0, stream(5, "fish", "e"),
                      cruise_mps=kw.pop("cruise_mps", 0.1), strategy=strategy,
                      robots_xy=lambda t: np.array([robot]), **kw)


def test_evader_swims_away_from_the_nearest_robot_at_its_cruise_speed():
    xy = evader(flee_range_m=200.0).positions_at(np.arange(0, 20) * 60.0)
    dist = np.hypot(*(xy - (450.0, 300.0)).T)
    assert np.allclose(np.diff(dist), 6.0)  # 0.1 m/s x 60 s, straight away from the robot
    assert np.allclose(xy[:, 1], 300.0)
    far = evader(flee_range_m=200.0).positions_at(np.arange(0, 40) * 60.0)
    assert np.allclose(np.diff(np.hypot(*(far - (450.0, 300.0)).T))[26:], 0.0)  # beyond 200 m it stops fleeing


def test_evader_speed_cap_and_jitter():
    steps = np.diff(evader(sigma=0.2, cruise_mps=0.3, max_speed_mps=0.15, flee_range_m=1e4)
                    .positions_at(np.arange(0, 300) * 60.0), axis=0)
    speed = np.hypot(*steps.T) / 60.0
    assert speed.max() <= 0.15 + 1e-12 and np.mean(speed > 0.1499) > 0.8


def test_perpendicular_evader_circles_the_robot_in_one_sense():
    xy = evader("perpendicular", flee_range_m=1e4).positions_at(np.arange(0, 30) * 60.0)
    ang = np.unwrap(np.arctan2(xy[:, 1] - 300.0, xy[:, 0] - 450.0))
    assert np.all(np.diff(ang) > 0.05)  # the bearing from the robot turns every step, the same way
    dist = np.hypot(*(xy - (450.0, 300.0)).T)
    assert np.all(np.diff(dist) > 0) and dist[-1] < 80.0  # across the line: the range grows only slowly


def test_cornered_evader_slides_along_the_shore():
    f = evader(robot=(900.0, 300.0), cruise_mps=0.2, flee_range_m=1e4, sigma=0.05)
    f.xy0 = f._knots[0] = np.array([960.0, 300.0])  # between the robot and the east shore
    xy = f.positions_at(np.arange(0, 300) * 60.0)
    assert shapely.contains_xy(LAKE, xy[:, 0], xy[:, 1]).all()
    assert np.hypot(*(xy[-1] - (900.0, 300.0))) > 250.0  # it got past the shore, not stuck against it


def test_an_evader_needs_the_robots_and_a_known_strategy():
    import pytest

    with pytest.raises(ValueError, match="robots"):
        FishMotion((500.0, 300.0), LAKE, "evader", rng=stream(5, "fish", "e"))
    with pytest.raises(ValueError, match="strategy"):
        evader("zigzag")


def test_random_walk_q_is_the_walks_diffusion():
    """Position variance over 30 min against q dt (the tracker's process noise), capped and not."""
    from twin.physics.fish import random_walk_q

    for sigma, cap in ((0.05, None), (0.1, 0.08)):
        d = []
        for seed in range(300):
            f = FishMotion((500.0, 300.0), LAKE, "random_walk", sigma, 60.0, stream(seed, "fish", "q"),
                           max_speed_mps=cap)
            d.append(f.position_at(1800.0) - (500.0, 300.0))
        var = np.var(np.array(d), axis=0).mean()
        q = random_walk_q(sigma, 60.0, cap)
        assert 0.8 < var / (q * 1800.0) < 1.2, (sigma, cap, var, q * 1800.0)
    assert random_walk_q(0.1, 60.0, 0.08) < random_walk_q(0.1, 60.0)


def test_positions_at_any_times_are_each_time_alone():
    """Positions interpolate the knots around each time, whatever else was asked before
    (in any order, times far apart, past the knots drawn so far): bit for bit each time
    alone, and the linear interpolation of the knots."""
    ts = np.array([3000.0, 10.0, 59.999, 60.0, 7777.7, 125.0, 0.0])
    ts = np.concatenate([ts, np.random.default_rng(1).uniform(0.0, 20000.0, 300)])
    f, g = fish("random_walk"), fish("random_walk")
    many = f.positions_at(ts)
    for t, p in zip(ts, many):
        assert np.array_equal(g.position_at(t), p)
    knots = np.asarray(f._knots)
    u = ts / 60.0
    k = np.floor(u).astype(int)
    frac = (u - k)[:, None]
    assert np.array_equal(many, knots[k] * (1 - frac) + knots[k + 1] * frac)

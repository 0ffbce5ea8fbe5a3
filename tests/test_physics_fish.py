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

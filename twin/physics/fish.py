"""Tagged-fish motion that stays in the water: fixed, a random walk, a drift toward an
aggregation site, or a diurnal movement between two sites.

Every model but ``fixed`` redraws a velocity every ``step_s`` seconds: a Gaussian
(``speed_sigma_mps`` per axis), plus for ``drift`` a pull of ``cruise_mps`` toward the
nearest of ``sites`` and for ``diurnal`` toward ``sites[0]`` by day (``day_start_h`` to
``night_start_h`` of simulated time, hours from t = 0) and ``sites[1]`` by night (the
pull never overshoots the site in one step); ``max_speed_mps`` caps the speed. Positions
are linear between knots, generated lazily in time order from the tag's own random
stream, so any query pattern sees the same trajectory. A knot that would land outside
the water reverses the step (reflection), and if that fails too the fish stays put for
that step. The random walk without a speed cap draws exactly what it always drew.
"""

from __future__ import annotations

import numpy as np
import shapely


class FishMotion:
    def __init__(self, xy_m, water=None, model: str = "fixed", speed_sigma_mps: float = 0.05,
                 step_s: float = 60.0, rng: np.random.Generator | None = None, max_speed_mps: float | None = None,
                 sites=(), cruise_mps: float = 0.05, day_start_h: float = 6.0, night_start_h: float = 18.0) -> None:
        self.model = model
        self.step_s = float(step_s)
        self.sigma = float(speed_sigma_mps)
        self.max_speed = max_speed_mps
        self.sites = [np.asarray(x, dtype=float) for x in sites]
        self.cruise = float(cruise_mps)
        self.day_h = (float(day_start_h), float(night_start_h))
        self._rng = rng
        self._water = water
        self._knots = [np.asarray(xy_m, dtype=float)]
        self.xy0 = self._knots[0].copy()

    def _extend(self, k: int) -> None:
        while len(self._knots) <= k:
            last = self._knots[-1]
            v = self._step(len(self._knots) - 1, last)
            nxt = last + v
            if not shapely.contains_xy(self._water, nxt[0], nxt[1]):
                nxt = last - v
                if not shapely.contains_xy(self._water, nxt[0], nxt[1]):
                    nxt = last
            self._knots.append(nxt)

    def site_at(self, k: int, xy) -> np.ndarray | None:
        """The site the fish heads for during step ``k`` from ``xy`` (None: no site)."""
        if self.model == "drift":
            return min(self.sites, key=lambda c: float(np.hypot(*(c - xy))))
        if self.model == "diurnal":
            hour = (k * self.step_s / 3600.0) % 24.0
            return self.sites[0] if self.day_h[0] <= hour < self.day_h[1] else self.sites[1]
        return None

    def _step(self, k: int, last) -> np.ndarray:
        """Displacement (m) over step ``k``."""
        v = self._rng.normal(0.0, self.sigma, 2)
        site = self.site_at(k, last)
        if site is not None:
            to = site - last
            n = float(np.hypot(*to))
            if n > 0.0:
                v = v + to / n * min(self.cruise, n / self.step_s)
        if self.max_speed is not None:
            speed = float(np.hypot(*v))
            if speed > self.max_speed:
                v = v * (self.max_speed / speed)
        return v * self.step_s

    def positions_at(self, t_s) -> np.ndarray:
        """(N, 2) true positions at times ``t_s`` (s), metres."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if self.model == "fixed" or t.size == 0:
            return np.broadcast_to(self.xy0, (t.size, 2)).copy()
        u = np.maximum(t, 0.0) / self.step_s
        k = np.floor(u).astype(int)
        self._extend(int(k.max()) + 1)
        knots = np.asarray(self._knots)
        frac = (u - k)[:, None]
        return knots[k] * (1 - frac) + knots[k + 1] * frac

    def position_at(self, t_s: float) -> np.ndarray:
        if self.model == "fixed":
            return self.xy0
        return self.positions_at([t_s])[0]

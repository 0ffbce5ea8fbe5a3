"""Tagged-fish motion that stays in the water: fixed, a random walk, a drift toward an
aggregation site, a diurnal movement between two sites, or an evader fleeing the robots.

Every model but ``fixed`` redraws a velocity every ``step_s`` seconds: a Gaussian
(``speed_sigma_mps`` per axis), plus for ``drift`` a pull of ``cruise_mps`` toward the
nearest of ``sites`` and for ``diurnal`` toward ``sites[0]`` by day (``day_start_h`` to
``night_start_h`` of simulated time, hours from t = 0) and ``sites[1]`` by night (the
pull never overshoots the site in one step); ``max_speed_mps`` caps the speed. Positions
are linear between knots, generated lazily in time order from the tag's own random
stream, so any query pattern sees the same trajectory. A knot that would land outside
the water reverses the step (reflection), and if that fails too the fish stays put for
that step. The random walk without a speed cap draws exactly what it always drew.

``evader`` (an adversarial tag): at the start of each step the fish looks at the robots'
true positions (``robots_xy(t)``, (N, 2) m) and, when the nearest is within
``flee_range_m``, swims at ``cruise_mps`` away from it (``strategy="away"``) or across
the line to it (``"perpendicular"``, keeping the sense it last swam in), plus the
Gaussian jitter, under the speed cap; farther away it walks at random. A knot that
would leave the water turns the step by up to 90 degrees each way (30 degree steps,
nearest first) before it reverses or stays, so a fish cornered on the shore slides
along it. The world decides each step at its start (``twin.world``); a step asked for
ahead of time (the receiver computing a drive's pulses ahead) sees the robots where
their motion plans put them then.

``random_walk_q`` is the process noise of a position-only tracker for these walks.
"""

from __future__ import annotations

import math

import numpy as np
import shapely

STRATEGIES = ("away", "perpendicular")


def random_walk_q(speed_sigma_mps: float, step_s: float, max_speed_mps: float | None = None) -> float:
    """Diffusion q (m^2/s per axis) of the walk: position variance grows by q dt over dt
    well above ``step_s``.

    A velocity drawn N(0, sigma^2) per axis, held ``step_s``, adds sigma^2 step_s^2 per
    axis per step, i.e. q = sigma^2 step_s. Under a speed cap c the speed is Rayleigh
    clipped at c: E[min(R, c)^2] = 2 sigma^2 (1 - exp(-c^2 / (2 sigma^2))), half of it
    per axis, so q = sigma^2 (1 - exp(-c^2 / (2 sigma^2))) step_s."""
    var = float(speed_sigma_mps) ** 2
    if max_speed_mps is not None and var > 0.0:
        var *= -math.expm1(-float(max_speed_mps) ** 2 / (2.0 * var))
    return var * float(step_s)


class FishMotion:
    def __init__(self, xy_m, water=None, model: str = "fixed", speed_sigma_mps: float = 0.05,
                 step_s: float = 60.0, rng: np.random.Generator | None = None, max_speed_mps: float | None = None,
                 sites=(), cruise_mps: float = 0.05, day_start_h: float = 6.0, night_start_h: float = 18.0,
                 strategy: str = "away", flee_range_m: float = 100.0, robots_xy=None) -> None:
        self.model = model
        self.step_s = float(step_s)
        self.sigma = float(speed_sigma_mps)
        self.max_speed = max_speed_mps
        self.sites = [np.asarray(x, dtype=float) for x in sites]
        self.cruise = float(cruise_mps)
        self.day_h = (float(day_start_h), float(night_start_h))
        self.strategy = strategy
        self.flee_range = float(flee_range_m)
        self._robots_xy = robots_xy  # t -> (N, 2) true robot positions (evader)
        self._sense = 1.0  # evader: the side it last fled to (perpendicular)
        if model == "evader" and robots_xy is None:
            raise ValueError("an evader needs the robots' positions (robots_xy)")
        if model == "evader" and strategy not in STRATEGIES:
            raise ValueError(f"unknown evader strategy {strategy!r} (known: {', '.join(STRATEGIES)})")
        self._rng = rng
        self._water = water
        self._knots = [np.asarray(xy_m, dtype=float)]
        self.xy0 = self._knots[0].copy()

    def _extend(self, k: int) -> None:
        while len(self._knots) <= k:
            last = self._knots[-1]
            v = self._step(len(self._knots) - 1, last)
            self._knots.append(self._in_water(last, v))

    def _in_water(self, last, v) -> np.ndarray:
        """The knot after ``last`` for displacement ``v`` (m), kept in the water."""
        nxt = last + v
        if shapely.contains_xy(self._water, nxt[0], nxt[1]):
            return nxt
        if self.model == "evader":  # slide along the shore rather than swim back to the robot
            for deg in (30, -30, 60, -60, 90, -90):
                c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
                turned = last + np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
                if shapely.contains_xy(self._water, turned[0], turned[1]):
                    return turned
        nxt = last - v
        if shapely.contains_xy(self._water, nxt[0], nxt[1]):
            return nxt
        return last

    def site_at(self, k: int, xy) -> np.ndarray | None:
        """The site the fish heads for during step ``k`` from ``xy`` (None: no site)."""
        if self.model == "drift":
            return min(self.sites, key=lambda c: float(np.hypot(*(c - xy))))
        if self.model == "diurnal":
            hour = (k * self.step_s / 3600.0) % 24.0
            return self.sites[0] if self.day_h[0] <= hour < self.day_h[1] else self.sites[1]
        return None

    def _flee(self, t_s: float, xy) -> np.ndarray:
        """The evader's strategy velocity (m/s) at ``t_s`` from ``xy``: zero when no robot
        is within ``flee_range_m``."""
        robots = np.asarray(self._robots_xy(t_s), dtype=float).reshape(-1, 2)
        if robots.size == 0:
            return np.zeros(2)
        d = xy - robots
        dist = np.hypot(d[:, 0], d[:, 1])
        i = int(np.argmin(dist))
        if dist[i] > self.flee_range or dist[i] == 0.0:
            return np.zeros(2)
        away = d[i] / dist[i]
        if self.strategy == "perpendicular":
            across = np.array([-away[1], away[0]]) * self._sense
            if len(self._knots) > 1 and float(np.dot(across, xy - self._knots[-2])) < 0.0:
                self._sense = -self._sense  # keep the sense it last swam in
                across = -across
            return across * self.cruise
        return away * self.cruise

    def _step(self, k: int, last) -> np.ndarray:
        """Displacement (m) over step ``k``."""
        v = self._rng.normal(0.0, self.sigma, 2)
        if self.model == "evader":
            v = v + self._flee(k * self.step_s, last)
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
        lo, hi = int(k.min()), int(k.max()) + 1
        self._extend(hi)
        knots = np.asarray(self._knots[lo : hi + 1])  # the knots these times lie between, not all so far
        frac = (u - k)[:, None]
        return knots[k - lo] * (1 - frac) + knots[k - lo + 1] * frac

    def position_at(self, t_s: float) -> np.ndarray:
        """(2,) true position at ``t_s`` (s), metres: ``positions_at`` of one time, bit for bit."""
        if self.model == "fixed":
            return self.xy0
        u = max(float(t_s), 0.0) / self.step_s
        k = math.floor(u)
        self._extend(k + 1)
        frac = u - k
        return self._knots[k] * (1 - frac) + self._knots[k + 1] * frac

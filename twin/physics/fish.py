"""Tagged-fish motion: fixed, or a random walk that stays in the water.

The walk redraws a Gaussian velocity (``speed_sigma_mps`` per axis) every ``step_s``
seconds; positions are linear between knots, generated lazily in time order from the
tag's own random stream, so any query pattern sees the same trajectory. A knot that
would land outside the water reverses the velocity (reflection), and if that fails too
the fish stays put for that step.
"""

from __future__ import annotations

import numpy as np
import shapely


class FishMotion:
    def __init__(self, xy_m, water=None, model: str = "fixed", speed_sigma_mps: float = 0.05,
                 step_s: float = 60.0, rng: np.random.Generator | None = None) -> None:
        self.model = model
        self.step_s = float(step_s)
        self.sigma = float(speed_sigma_mps)
        self._rng = rng
        self._water = water
        self._knots = [np.asarray(xy_m, dtype=float)]
        self.xy0 = self._knots[0].copy()

    def _extend(self, k: int) -> None:
        while len(self._knots) <= k:
            last = self._knots[-1]
            v = self._rng.normal(0.0, self.sigma, 2) * self.step_s
            nxt = last + v
            if not shapely.contains_xy(self._water, nxt[0], nxt[1]):
                nxt = last - v
                if not shapely.contains_xy(self._water, nxt[0], nxt[1]):
                    nxt = last
            self._knots.append(nxt)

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

"""Simulated GPS + compass: the error process sampled on a fixed time grid.

The Gauss-Markov error model draws sequentially; sampling it only at grid knots
(``grid_s`` apart, 5 s: a twelfth of its 60 s correlation time; linear in between)
makes every query pattern see the same error, so recording a run (more pose queries)
never changes its outcome.
"""

from __future__ import annotations

import math

from twin.devices import GpsFix


class GridGps:
    def __init__(self, env, body, model, grid_s: float = 2.0) -> None:
        self.env, self.body, self.model, self.grid_s = env, body, model, float(grid_s)
        self._knots: list[tuple[float, float, bool, float]] = []

    def _knot(self, k: int) -> tuple[float, float, bool, float]:
        while len(self._knots) <= k:
            t = len(self._knots) * self.grid_s
            ex, ey, fix = self.model.sample(t)
            self._knots.append((float(ex), float(ey), bool(fix), float(self.model.heading_error(t))))
        return self._knots[k]

    def error_at(self, t_s: float) -> tuple[float, float, bool, float]:
        """(east error m, north error m, fix, heading error rad) at ``t_s``."""
        u = max(t_s, 0.0) / self.grid_s
        k = int(math.floor(u))
        a, b = self._knot(k), self._knot(k + 1)
        f = u - k
        return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2], a[3] + f * (b[3] - a[3]))

    def fix(self) -> GpsFix | None:
        now = self.env.now
        ex, ey, fix, _ = self.error_at(now)
        if not fix:
            return None
        xy = self.body.position_at(now)
        return GpsFix(float(xy[0] + ex), float(xy[1] + ey), float(now))

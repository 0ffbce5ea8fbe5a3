"""Simulated GPS + compass: the error process sampled on a fixed time grid.

The Gauss-Markov error model draws sequentially; sampling it only at grid knots
(``grid_s`` apart, 2 s: a thirtieth of its 60 s correlation time; linear in between)
makes every query pattern see the same error, so recording a run (more pose queries)
never changes its outcome.
"""

from __future__ import annotations

from twin.devices import GpsFix


class GridGps:
    def __init__(self, env, body, model, grid_s: float = 2.0) -> None:
        self.env, self.body, self.model, self.grid_s = env, body, model, float(grid_s)
        self._knots: list[tuple[float, float, bool, float]] = []

    BLOCK = 64  # knots drawn at once (128 s): the model draws in sequence, so the same values

    def _knot(self, k: int) -> tuple[float, float, bool, float]:
        knots = self._knots
        if len(knots) <= k:
            n = len(knots)
            knots.extend(self.model.sample_headings([i * self.grid_s for i in range(n, max(k + 1, n + self.BLOCK))]))
        return knots[k]

    def error_at(self, t_s: float) -> tuple[float, float, bool, float]:
        """(east error m, north error m, fix, heading error rad) at ``t_s``."""
        u = max(t_s, 0.0) / self.grid_s
        k = int(u)  # floor: u >= 0
        knots = self._knots
        if k + 1 < len(knots):
            (ax, ay, fix, ah), (bx, by, _, bh) = knots[k], knots[k + 1]
        else:
            (ax, ay, fix, ah), (bx, by, _, bh) = self._knot(k), self._knot(k + 1)
        f = u - k
        return (ax + f * (bx - ax), ay + f * (by - ay), fix, ah + f * (bh - ah))

    def fix(self) -> GpsFix | None:
        now = self.env.now
        ex, ey, fix, _ = self.error_at(now)
        if not fix:
            return None
        xy = self.body.position_at(now)
        return GpsFix(float(xy[0] + ex), float(xy[1] + ey), float(now))

"""Battery reserve and time bookkeeping for the executive: can the robot still get home?

The robot only knows its gauge (``battery.state().soc``), its own distance driven and
the clock. ``EnergyBudget`` learns the consumption as soc used = a * metres + b *
seconds by least squares over every action so far (driving and standing, bearings
included), starting from a prior (``prior_soc_per_m``, ``prior_soc_per_s``) that counts
as ``prior_weight`` (metres, seconds) of data. The cost of getting home from a point is
the water route to home (``WaterMap.route_length``, around islands) at cruise speed:
soc a L + b L / v, times ``margin``. An action is affordable when, after it, the soc
left minus the trip home stays above the reserve, and the robot can be home before the
mission's duration limit (``time_margin_s`` to spare).

Units: metres, seconds, soc as a fraction (0..1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twin.physics.navigation import Unreachable


@dataclass(frozen=True)
class HomeCost:
    distance_m: float  # water route to home (inf: unreachable)
    soc: float  # soc the trip needs, with the margin
    time_s: float  # time it takes, with the margin


class EnergyBudget:
    def __init__(self, water, home_xy, reserve_soc: float, speed_mps: float, duration_s: float,
                 prior_soc_per_m: float = 1.0 / 20000.0, prior_soc_per_s: float = 1.0 / 40000.0,
                 prior_weight: tuple[float, float] = (300.0, 600.0), margin: float = 1.25,
                 time_margin_s: float = 120.0, inner_water=None) -> None:
        self.water = water
        self.inner_water = inner_water  # a WaterMap with more clearance, to step off the shore from
        self.home_xy = (float(home_xy[0]), float(home_xy[1]))
        self.reserve_soc = float(reserve_soc)
        self.speed_mps = float(speed_mps)
        self.duration_s = float(duration_s)
        self.margin = float(margin)
        self.time_margin_s = float(time_margin_s)
        wm, ws = prior_weight
        # normal equations of soc = a d + b t with the prior as pseudo-observations
        self._A = np.array([[wm * wm, 0.0], [0.0, ws * ws]])
        self._y = np.array([wm * wm * prior_soc_per_m, ws * ws * prior_soc_per_s])
        self._mark: tuple[float, float, float] | None = None
        self.samples = 0
        self._solved: tuple[bytes, tuple[float, float]] | None = None  # (normal equations, their rates)

    # ----------------------------------------------------------------- learning
    def observe(self, d_m: float, dt_s: float, dsoc: float) -> None:
        """One action: ``d_m`` metres driven, ``dt_s`` seconds, ``dsoc`` soc used (>= 0)."""
        if dt_s <= 0 and d_m <= 0:
            return
        x = np.array([max(d_m, 0.0), max(dt_s, 0.0)])
        self._A += np.outer(x, x)
        self._y += x * max(dsoc, 0.0)
        self.samples += 1

    def mark(self, soc: float, odometer_m: float, t_s: float) -> None:
        """Remember the state before an action (see ``observe_since_mark``)."""
        self._mark = (soc, odometer_m, t_s)

    def observe_since_mark(self, soc: float, odometer_m: float, t_s: float) -> None:
        if self._mark is not None:
            s0, d0, t0 = self._mark
            self.observe(odometer_m - d0, t_s - t0, s0 - soc)
        self._mark = (soc, odometer_m, t_s)

    @property
    def rates(self) -> tuple[float, float]:
        """(soc per metre, soc per second), least squares, clipped at >= 0 (solved again
        only when the normal equations changed: a check asks three times)."""
        key = self._A.tobytes() + self._y.tobytes()
        if self._solved is None or self._solved[0] != key:
            a, b = np.linalg.solve(self._A, self._y)
            self._solved = (key, (max(float(a), 0.0), max(float(b), 0.0)))
        return self._solved[1]

    # ----------------------------------------------------------------- costs
    def route_m(self, from_xy, to_xy=None) -> float:
        """Water route length (m); inf if there is none. A position estimate on the shore
        side of the navigable edge (GPS error) is first joined to the nearest point of
        ``inner_water`` (a route from the edge itself may find no way out)."""
        goal = to_xy or self.home_xy
        try:
            return float(self.water.route_length(from_xy, goal))
        except Unreachable:
            if self.inner_water is None:
                return math.inf
        q = self.inner_water.nearest_water_point(from_xy)
        try:
            return math.dist(from_xy, q) + float(self.water.route_length(q, goal))
        except Unreachable:
            return math.inf

    def action_soc(self, d_m: float, dt_s: float) -> float:
        a, b = self.rates
        return self.margin * (a * d_m + b * dt_s)

    def home_cost(self, from_xy) -> HomeCost:
        L = self.route_m(from_xy)
        if not math.isfinite(L):
            return HomeCost(L, math.inf, math.inf)
        t = L / self.speed_mps
        return HomeCost(L, self.action_soc(L, t), self.margin * t + 30.0)

    def check(self, soc: float, now_s: float, end_xy, d_m: float = 0.0, dt_s: float = 0.0,
              slack_s: float = 0.0) -> str | None:
        """None if an action of ``d_m`` metres and ``dt_s`` seconds (besides the driving)
        ending at ``end_xy`` still leaves the way home within the reserve and the
        duration limit; otherwise the reason. ``slack_s``: seconds of driving to keep in
        hand on top (the stretch until the next check)."""
        home = self.home_cost(end_xy)
        if not math.isfinite(home.distance_m):
            return "home unreachable from there"
        t_drive = d_m / self.speed_mps
        slack = self.action_soc(self.speed_mps * slack_s, slack_s)
        left = soc - self.action_soc(d_m, dt_s + t_drive) - home.soc - slack
        if left < self.reserve_soc:
            what = "the next step, " if d_m > 0 or dt_s > 0 else ""
            return (f"battery reserve: {100 * soc:.0f}% now, {100 * left:.0f}% would be left after {what}the "
                    f"{home.distance_m:.0f} m home and {slack_s / 60:.0f} min in hand "
                    f"(reserve {100 * self.reserve_soc:.0f}%)")
        if now_s + dt_s + t_drive + home.time_s + slack_s > self.duration_s - self.time_margin_s:
            return (f"duration limit: home by {self.duration_s:.0f} s needs "
                    f"{home.time_s:.0f} s from there")
        return None


class OdometerVehicle:
    """A ``Vehicle`` proxy that adds up ``GotoResult.distance_m`` (the robot's own
    odometry), so the budget can learn consumption per metre from every drive."""

    def __init__(self, vehicle) -> None:
        self._v = vehicle
        self.odometer_m = 0.0
        self.pose = vehicle.pose  # asked thousands of times a run: no proxy call in between

    def goto(self, x_m: float, y_m: float):
        ev = self._v.goto(x_m, y_m)
        ev.callbacks.append(self._count)
        return ev

    def _count(self, ev) -> None:
        if ev.ok and ev.value is not None:
            self.odometer_m += float(getattr(ev.value, "distance_m", 0.0))

    def stop(self):
        return self._v.stop()

    def __getattr__(self, name):
        return getattr(self._v, name)

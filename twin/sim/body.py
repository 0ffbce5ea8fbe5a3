"""The truth of one simulated robot: where it is and points, what it draws, what is left.

Motion is a ``MotionPlan`` evaluated analytically at any time (no ticks); power is a set
of named loads integrated lazily at each change (piecewise-constant draw), so the
battery knows the exact time it would reach cut-off at the present draw.
"""

from __future__ import annotations

import math

import numpy as np

from twin.devices import BatteryState
from twin.physics.vehicle import MotionPlan


class Body:
    def __init__(self, env, name: str, xy_m, heading_rad: float, battery, power) -> None:
        self.env = env
        self.name = name
        self._rest_xy = np.asarray(xy_m, dtype=float)
        self._rest_heading = float(heading_rad)
        self.plan: MotionPlan | None = None
        self.battery = battery
        self.power = power  # twin.physics.battery.PowerModel
        self.loads: dict[str, float] = {}
        self._t_power = float(env.now)
        self.odometer_m = 0.0
        self.empty_at_s: float | None = None

    # -- motion ----------------------------------------------------------------------
    def position_at(self, t_s: float) -> np.ndarray:
        if self.plan is not None and t_s >= self.plan.t0:
            return np.asarray(self.plan.position_at(t_s), dtype=float)
        return self._rest_xy

    def positions_at(self, t_s: np.ndarray) -> np.ndarray:
        if self.plan is not None:
            return np.asarray(self.plan.positions_at(t_s), dtype=float)
        return np.broadcast_to(self._rest_xy, (len(t_s), 2))

    def heading_at(self, t_s: float) -> float:
        if self.plan is not None and t_s >= self.plan.t0:
            return float(self.plan.heading_at(t_s))
        return self._rest_heading

    def pose_at(self, t_s: float) -> tuple[float, float, float]:
        """``(x_m, y_m, heading_rad)`` at ``t_s`` in plain floats: ``position_at`` and
        ``heading_at`` from one evaluation of the plan."""
        plan = self.plan
        if plan is not None and t_s >= plan.t0:
            x, y, h, _, _ = plan._at(float(t_s))  # ``MotionPlan.state_at``'s evaluation
            return x, y, h
        x, y = self._rest_xy.tolist()  # the two floats at once
        return x, y, self._rest_heading

    def start_plan(self, plan: MotionPlan) -> None:
        self.settle()
        self.plan = plan

    def settle(self, t_s: float | None = None) -> None:
        """End any motion at ``t_s`` (default now): the robot rests where the plan put it."""
        if self.plan is None:
            return
        t = self.env.now if t_s is None else t_s
        t = min(t, self.plan.t_end)
        self.odometer_m += float(self.plan.distance_until(t))
        self._rest_xy = np.asarray(self.plan.position_at(t), dtype=float)
        self._rest_heading = float(self.plan.heading_at(t))
        self.plan = None

    @property
    def true_xy(self) -> np.ndarray:
        return self.position_at(self.env.now)

    # -- power -----------------------------------------------------------------------
    def integrate(self) -> None:
        """Charge the battery for the draw since the last change, up to ``env.now``."""
        now = float(self.env.now)
        dt = now - self._t_power
        if dt > 0:
            b = self.battery
            b.draw(self.total_power_w, dt)
            if b.empty and self.empty_at_s is None:
                self.empty_at_s = now
        self._t_power = now

    @property
    def total_power_w(self) -> float:
        return sum(self.loads.values())

    def set_load(self, name: str, watts: float) -> None:
        self.integrate()
        self.loads[name] = float(watts)

    def time_left_s(self, extra_w: float = 0.0) -> float:
        """Seconds until cut-off at the present draw plus ``extra_w`` (inf when idle-free)."""
        self.integrate()
        if self.battery.empty:
            return 0.0
        return float(self.battery.time_to_cutoff(self.total_power_w + extra_w))

    def battery_state(self) -> BatteryState:
        """Battery reading at ``env.now`` without integrating (see ``SimBattery.state``)."""
        return BatteryState(*self.battery_reading())

    def battery_reading(self) -> tuple[float, float, float, float, bool]:
        """``battery_state``'s fields as a tuple: (soc, voltage_v, power_w, energy_used_wh,
        empty); the draw since the last change, ``total_power_w`` (piecewise constant), is
        charged up to ``env.now`` or the cut-off, whichever comes first."""
        b, p = self.battery, self.total_power_w
        if b.empty:
            return float(b.soc), float(b.voltage(p)), p, float(b.energy_used_wh), True
        pending_s = float(self.env.now) - self._t_power
        dt = min(pending_s, b.time_to_cutoff(p)) if p > 0 else 0.0
        used_wh = p * dt / 3600.0
        soc = b.soc - used_wh / b.capacity_wh
        return float(soc), float(b.voltage(p, soc=soc)), p, float(b.energy_used_wh + used_wh), dt < pending_s

    @property
    def empty(self) -> bool:
        self.integrate()
        return bool(self.battery.empty)

    def distance_m(self) -> float:
        if self.plan is None:
            return self.odometer_m
        return self.odometer_m + float(self.plan.distance_until(min(self.env.now, self.plan.t_end)))


def wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi

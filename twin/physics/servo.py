"""Servo that turns the antenna: speed, step, settle time and the cable-wrap limits.

Thesis ch 2: the antenna sits on a pan servo and is sampled every 15 deg. The antenna
cable forbids endless rotation, so the servo has hard limits and a sweep runs from the
end nearest the antenna to the other end; the next sweep comes back (back and forth).

Defaults (engineering assumptions, Dynamixel-class pan servo carrying a loop): 60 deg/s
under load, 0.5 s to let the antenna stop swinging, limits -180 .. +165 deg relative to
the robot's heading: 24 distinct orientations 15 deg apart covering the full circle
without the two ends pointing the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SPEED_RAD_S = math.radians(60.0)
STEP_RAD = math.radians(15.0)
SETTLE_S = 0.5
MIN_ANGLE_RAD = -math.pi
MAX_ANGLE_RAD = math.pi - STEP_RAD


def sweep_angles(current_rad: float, min_angle_rad: float, max_angle_rad: float,
                 step_rad: float = STEP_RAD) -> list[float]:
    """Servo angles (rad, relative to the heading) of one sweep: from the limit nearest
    ``current_rad`` to the other, every ``step_rad``. With limits -180..165 deg and 15 deg
    that is 24 angles; a span not a multiple of the step ends short of the far limit."""
    if step_rad <= 0:
        raise ValueError("step_rad must be positive")
    span = max_angle_rad - min_angle_rad
    n = int(math.floor(span / step_rad + 1e-9)) + 1
    angles = [min_angle_rad + i * step_rad for i in range(n)]
    if abs(current_rad - max_angle_rad) < abs(current_rad - min_angle_rad):
        angles.reverse()
    return angles


@dataclass(frozen=True)
class ServoModel:
    speed_rad_s: float = SPEED_RAD_S
    step_rad: float = STEP_RAD
    settle_s: float = SETTLE_S
    min_angle_rad: float = MIN_ANGLE_RAD
    max_angle_rad: float = MAX_ANGLE_RAD

    def __post_init__(self) -> None:
        if self.speed_rad_s <= 0 or self.step_rad <= 0 or self.settle_s < 0:
            raise ValueError("speed_rad_s and step_rad must be positive, settle_s >= 0")
        if self.max_angle_rad <= self.min_angle_rad:
            raise ValueError("max_angle_rad must exceed min_angle_rad")

    def clamp(self, angle_rad: float) -> float:
        """The angle the servo can reach: within the limits, never wrapped."""
        return min(max(angle_rad, self.min_angle_rad), self.max_angle_rad)

    def travel_time(self, a0_rad: float, a1_rad: float) -> float:
        """Seconds turning from ``a0`` to ``clamp(a1)``, the long way if the cable says so."""
        return abs(self.clamp(a1_rad) - a0_rad) / self.speed_rad_s

    def move_time(self, a0_rad: float, a1_rad: float) -> float:
        """Seconds until settled at ``clamp(a1)``: travel plus settle (0 if already there)."""
        t = self.travel_time(a0_rad, a1_rad)
        return t + self.settle_s if t > 0 else 0.0

    def angle_at(self, t_s, t_start_s: float, a0_rad: float, a1_rad: float):
        """Angle (rad) at time(s) ``t_s`` of a move that started at ``t_start_s`` from
        ``a0`` towards ``a1`` at constant speed (the antenna is at ``a1`` once there)."""
        a1 = self.clamp(a1_rad)
        frac = (np.asarray(t_s, dtype=float) - t_start_s) / max(self.travel_time(a0_rad, a1), 1e-12)
        return a0_rad + (a1 - a0_rad) * np.clip(frac, 0.0, 1.0)

    def sweep_angles(self, current_rad: float, step_rad: float | None = None) -> list[float]:
        return sweep_angles(current_rad, self.min_angle_rad, self.max_angle_rad, step_rad or self.step_rad)

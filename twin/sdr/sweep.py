"""The antenna turning as in a bearing, for a recording (``twin iq synth --sweep``).

``twin.bearing.measure_bearing`` steps the servo from the limit nearest its angle to the
other, every ``step`` (24 angles of 15 deg between -180 and 165 deg), and listens
``dwell_s`` at each; a move takes ``ServoModel.move_time`` (travel at the servo's speed,
then its settle time). ``ServoSweep`` is that timeline from ``t0_s`` on, sweep after
sweep (each starting from the limit the last one ended at, as the next bearing would):
the dwells (start, end, servo angle) and the servo angle at any time, linear in a move
and still while it settles and dwells. Angles in rad from the bow, times in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Dwell:
    sweep: int  # 0, 1, ... in the recording
    index: int  # the angle's place in its sweep
    t0_s: float
    t1_s: float
    servo_rad: float


class ServoSweep:
    def __init__(self, servo_model, step_rad: float, dwell_s: float, start_rad: float, t0_s: float, t_end_s: float):
        if not (dwell_s > 0 and step_rad > 0):
            raise ValueError("a sweep needs a positive dwell and step")
        self.dwells: list[Dwell] = []
        knots_t, knots_a = [t0_s], [float(servo_model.clamp(start_rad))]
        t, angle, k = t0_s, knots_a[0], 0
        while t < t_end_s:
            for i, target in enumerate(servo_model.sweep_angles(angle, step_rad)):
                move = servo_model.move_time(angle, target)
                travel = max(0.0, move - servo_model.settle_s) if move > 0 else 0.0
                knots_t += [t + travel, t + move]
                knots_a += [target, target]
                t += move
                self.dwells.append(Dwell(k, i, t, t + dwell_s, target))
                t += dwell_s
                knots_t.append(t)
                knots_a.append(target)
                angle = target
                if t >= t_end_s:
                    break
            k += 1
        self._t, self._a = np.asarray(knots_t), np.asarray(knots_a)

    @classmethod
    def for_robot(cls, robot_config, t0_s: float, t_end_s: float, start_rad: float = 0.0) -> "ServoSweep":
        """The sweeps ``robot_config`` (a scenario robot) would make: its servo (speed,
        settle, limits) and its bearing procedure (step, dwell: ``BearingParams.for_robot``)."""
        from twin.bearing import BearingParams
        from twin.sim import kinds

        bp = BearingParams.for_robot(robot_config)
        return cls(kinds.servo(robot_config), math.radians(bp.step_deg), bp.dwell_s, start_rad, t0_s, t_end_s)

    def angle_at(self, t_s) -> np.ndarray:
        """Servo angle (rad from the bow) at times ``t_s`` (array)."""
        return np.interp(np.asarray(t_s, dtype=float), self._t, self._a)

    def sweep_s(self) -> float:
        """Length of the first sweep: its moves and dwells (s)."""
        first = [d for d in self.dwells if d.sweep == 0]
        return first[-1].t1_s - self._t[0]

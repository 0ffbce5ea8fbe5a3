"""Simulated antenna servo: timed moves within the cable-wrap limits."""

from __future__ import annotations

import simpy

from twin.physics.servo import ServoModel


class SimServo:
    def __init__(self, env, body, model: ServoModel, moving_w: float) -> None:
        self.env, self.body, self.model, self.moving_w = env, body, model, moving_w
        self.min_angle_rad = model.min_angle_rad
        self.max_angle_rad = model.max_angle_rad
        self._angle = 0.0

    def angle(self) -> float:
        return self._angle

    def rotate_to(self, angle_rad: float) -> simpy.Event:
        return self.env.process(self._move(float(angle_rad)))

    def _move(self, target: float):
        target = self.model.clamp(target)
        t = self.model.move_time(self._angle, target)
        if t > 0:
            self.body.set_load("servo", self.moving_w)
            yield self.env.timeout(t)
            self.body.set_load("servo", 0.0)
        self._angle = target
        return target

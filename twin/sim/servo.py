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
        """One timeout event for the move and settle; the servo draws its moving power
        until it fires. Value: the angle reached (rad)."""
        target = self.model.clamp(float(angle_rad))
        t = self.model.move_time(self._angle, target)
        done = self.env.timeout(t, value=target)
        if t > 0:
            self.body.set_load("servo", self.moving_w)
            done.callbacks.append(self._arrived)
        else:
            self._angle = target
        return done

    def _arrived(self, ev) -> None:
        self.body.set_load("servo", 0.0)
        self._angle = ev.value

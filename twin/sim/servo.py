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
        self._speed, self._settle = model.speed_rad_s, model.settle_s

    def angle(self) -> float:
        return self._angle

    def rotate_to(self, angle_rad: float) -> simpy.Event:
        """One timeout event for the move and settle; the servo draws its moving power
        until it fires. Value: the angle reached (rad). (``ServoModel.clamp`` and
        ``move_time``, inline: a sweep asks 24 times.)"""
        target = min(max(float(angle_rad), self.min_angle_rad), self.max_angle_rad)
        t = abs(target - self._angle) / self._speed
        if t > 0:
            t += self._settle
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

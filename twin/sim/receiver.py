"""Simulated receiver: pulses of the tags on the tuned frequency, from the radio physics.

No event per pulse: a dwell computes which pulses of each tag fall in its window
(``twin.physics.radio.listen``) with the robot's true positions and the antenna's world
angle at those times. Each pulse's noise is keyed by the pulse (``twin.sim.pulses``), so
it does not depend on how time is cut into dwells (HIL emulator, resumed missions).
"""

from __future__ import annotations

import simpy

from twin.devices import Listening, Pulse
from twin.sim.pulses import KeyedListener, stream_key


class SimReceiver:
    def __init__(self, env, body, servo, sources, antenna, propagation, model, rng, frequencies_mhz) -> None:
        self.env, self.body, self.servo = env, body, servo
        self.sources = sources  # list of (TagRadio, FishMotion, depth_m)
        self.antenna, self.propagation, self.model = antenna, propagation, model
        self.rng = rng
        self.frequencies_mhz = tuple(frequencies_mhz)
        self._tuned: float | None = None
        self._in_passband: dict[float, list] = {}
        self.keyed = KeyedListener(stream_key(rng), model)

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        """One timeout event (tuning, if the frequency changes, then the dwell) whose value
        is filled in when it fires: what was heard is computed once the window is over."""
        f, dwell_s = float(frequency_mhz), float(dwell_s)
        tune = self.model.tune_s if self._tuned != f else 0.0
        self._tuned = f
        t0 = float(self.env.now) + tune
        done = self.env.timeout(tune + dwell_s)
        done.callbacks.append(lambda ev: setattr(ev, "_value", self._heard(f, t0, dwell_s, float(self.env.now))))
        return done

    def _heard(self, f: float, t0: float, dwell_s: float, t1: float) -> Listening:
        body = self.body
        servo_angle = self.servo.angle()
        heard = self._in_passband.get(f)
        if heard is None:  # the tags this frequency hears, once per frequency
            heard = self._in_passband[f] = [src for src in self.sources if self.model.hears(f, src[0].frequency_mhz)]
        if body.plan is None:  # at rest: one position and heading for the whole window
            rx = body.position_at(t0)
            alpha = body.heading_at(t0) + servo_angle
        else:
            track = _Track(body.plan, servo_angle)
            rx, alpha = track.positions, track.angles
        sources = [(tag, fish.position_at(0.5 * (t0 + t1)), depth) for tag, fish, depth in heard]
        t, rssi = self.keyed.listen(f, t0, t1, sources, rx, alpha, self.antenna, self.propagation)
        pulses = tuple(Pulse(float(a), float(b)) for a, b in zip(t.tolist(), rssi.tolist()))
        return Listening(f, t0, dwell_s, pulses, self.model.noise_floor_dbm)


class _Track:
    """A moving robot's true positions and loop angles at a tag's pulse times: the plan is
    evaluated once for both (``MotionPlan.poses_at``), for the times last asked."""

    def __init__(self, plan, servo_angle: float) -> None:
        self.plan, self.servo_angle = plan, servo_angle
        self._t = self._xy = self._h = None

    def _poses(self, t):
        if t is not self._t:
            self._t = t
            self._xy, self._h = self.plan.poses_at(t)
        return self._xy, self._h

    def positions(self, t):
        return self._poses(t)[0]

    def angles(self, t):
        return self._poses(t)[1] + self.servo_angle

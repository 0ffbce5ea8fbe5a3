"""Simulated receiver: pulses of the tags on the tuned frequency, from the radio physics.

No event per pulse: a dwell computes which pulses of each tag fall in its window
(``twin.physics.radio.listen``) with the robot's true positions and the antenna's world
angle at those times. Each pulse's noise is keyed by the pulse (``twin.sim.pulses``), so
it does not depend on how time is cut into dwells (HIL emulator, resumed missions).
"""

from __future__ import annotations

import math

import simpy

from twin.devices import Listening, Pulse
from twin.sim.pulses import KeyedListener, stream_key


class _Foreseen:
    """The windows ``(f, t0, t1, servo_rad)`` of listens on ``freqs`` in turn from ``t_s``
    (over and over with ``repeat``), each ``dwell_s`` after tuning when the frequency
    changes, at the times their timeouts will fire. ``servo``: the ``SimServo``, whose
    present angle the first pass listens at; ``angles``: the servo angles (rad) of the
    passes in turn, the first the present pass's: between passes the servo turns to the
    next one as ``SimServo.rotate_to`` would (when more than 1e-3 rad away, as
    ``drive_and_scan`` does), its move time spent first. Empty: the servo stays."""

    def __init__(self, freqs, dwell_s: float, repeat: bool, t_s: float, tuned, tune_s: float,
                 servo=None, angles=()) -> None:
        self.freqs, self.dwell_s = freqs, dwell_s
        self._it = self._windows(repeat, t_s, tuned, tune_s, servo.model if servo is not None else None,
                                 servo.angle() if servo is not None else 0.0,
                                 tuple(angles) if servo is not None else ())

    def __iter__(self):
        return self._it  # one generator: a loop that breaks off leaves the rest to the next

    def _windows(self, repeat, now, tuned, tune_s, servo, angle, angles):
        freqs, dwell_s, n = self.freqs, self.dwell_s, len(self.freqs)
        i = 0
        while n and (repeat or i < n):
            if i and i % n == 0 and len(angles) > 1:  # a new pass: the servo turns first
                want = angles[(i // n) % len(angles)]
                if abs(angle - want) > 1e-3:
                    target = servo.clamp(float(want))
                    now = now + servo.move_time(angle, target)
                    angle = target
            f = freqs[i % n]
            i += 1
            tune = tune_s if tuned != f else 0.0
            tuned = f
            t0, now = now + tune, now + (tune + dwell_s)
            yield f, t0, now, angle


class SimReceiver:
    AHEAD = 32  # windows computed together (but at the plan's end): two passes of 15 tags, or a drive on one

    def __init__(self, env, body, servo, sources, antenna, propagation, model, rng, frequencies_mhz) -> None:
        self.env, self.body, self.servo = env, body, servo
        self.sources = sources  # list of (TagRadio, FishMotion, depth_m)
        self.antenna, self.propagation, self.model = antenna, propagation, model
        self.rng = rng
        self.frequencies_mhz = tuple(frequencies_mhz)
        self._tuned: float | None = None
        self._in_passband: dict[float, list] = {}
        self.keyed = KeyedListener(stream_key(rng), model)
        self._ahead: dict = {}  # (f, t0, t1) -> (plan, servo angle, dwell, [tag pulses]): see ``expect``
        self._foreseen = None  # the listens ``expect`` foresees: an iterator of (f, t0, t1, servo)

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        """One timeout event (tuning, if the frequency changes, then the dwell) whose value
        is filled in when it fires: what was heard is computed once the window is over."""
        f, dwell_s, t0, done = self._dwell(frequency_mhz, dwell_s)
        done.callbacks.append(lambda ev: setattr(ev, "_value", self._heard(f, t0, dwell_s, float(self.env.now))))
        return done

    def scan(self, frequency_mhz: float, dwell_s: float) -> "_SimScan":
        """``twin.devices.Receiver.scan``: the windows heard at rest are computed together
        when the sweep asks for its results (``KeyedListener.listen_at_rest``)."""
        return _SimScan(self, float(frequency_mhz), float(dwell_s))

    def expect(self, frequencies_mhz, dwell_s: float, repeat: bool = False, servo_angles_rad=()) -> None:
        """A hint (``drive_and_scan``): the next listens are one per frequency, in order,
        from now (``repeat``: the list over and over; ``servo_angles_rad``: the servo turns
        to these angles pass by pass, the first the present one's, see ``_Foreseen``).
        A listen while the robot drives
        that finds its window foreseen but not yet computed computes it together with the
        foreseen windows after it (``AHEAD`` in all, never past the plan's end: fewer on a
        plan's first batch cost more, ``bench_moving``; from 24 to 64 cost the same, a
        quarter of the windows computed never heard in the 20-tag deployment, a drive
        stopped by a detection: their false alarms are drawn only when heard),
        on the present plan and the foreseen servo angles, in one vectorized call
        (``KeyedListener.listen_moving``); a later listen takes its window's pulses only
        if it comes as foreseen (frequency, window, plan, servo angle), else it hears its
        own. The same Listenings either way (tested)."""
        freqs = tuple(float(f) for f in frequencies_mhz)
        self._foreseen = _Foreseen(freqs, float(dwell_s), repeat, float(self.env.now), self._tuned, self.model.tune_s,
                                   self.servo, servo_angles_rad)
        if len(self._ahead) > 4 * self.AHEAD:
            now = float(self.env.now)
            self._ahead = {k: v for k, v in self._ahead.items() if k[1] >= now}

    def _compute_ahead(self, f: float, t0: float, t1: float, dwell_s: float, plan, servo: float):
        """The foreseen windows from ``(f, t0, t1)`` at servo angle ``servo`` on, computed
        together (see ``expect``); the entry of this one, or None when it was not foreseen."""
        foreseen = self._foreseen
        if foreseen is None:
            return None
        for w in foreseen:  # listens come in order: skip what was passed over
            if w[1] >= t0:
                break
        else:
            w = None
        if w != (f, t0, t1, servo) or dwell_s != foreseen.dwell_s:
            self._foreseen = None
            return None
        windows, servos = [(f, t0, t1, self._sources(f, t0, t1))], [servo]
        size, t_end, it = self.AHEAD, plan.t_end, iter(foreseen)
        while len(windows) < size:  # (the window after a full batch stays foreseen, for the next)
            fw, a, b, sv = next(it, (None, math.inf, None, None))
            if a >= t_end:
                break
            windows.append((fw, a, b, self._sources(fw, a, b)))
            servos.append(sv)
        if len(windows) < 2:  # a drive about to end: one window costs less alone
            return None
        got = self.keyed.listen_moving(windows, plan, servos, self.antenna, self.propagation, false_alarms=False)
        if got is None:
            self._foreseen = None
            return None
        ahead = self._ahead
        for (fw, a, b, _), sv, heard in zip(windows, servos, got):
            ahead[(fw, a, b)] = (plan, sv, dwell_s, heard)
        return ahead.pop((f, t0, t1))

    def _dwell(self, frequency_mhz: float, dwell_s: float):
        """``(f, dwell_s, t0, event)``: the timeout of one listen, tuning first if the
        frequency changes; ``t0`` is the start of its listening window."""
        f, dwell_s = float(frequency_mhz), float(dwell_s)
        tune = self.model.tune_s if self._tuned != f else 0.0
        self._tuned = f
        return f, dwell_s, float(self.env.now) + tune, self.env.timeout(tune + dwell_s)

    def _sources(self, f: float, t0: float, t1: float) -> list:
        """The tags this frequency hears (found once per frequency), with the fish's
        positions at the middle of the window."""
        heard = self._in_passband.get(f)
        if heard is None:
            heard = self._in_passband[f] = [src for src in self.sources if self.model.hears(f, src[0].frequency_mhz)]
        return [(tag, fish.position_at(0.5 * (t0 + t1)), depth) for tag, fish, depth in heard]

    def _listening(self, f: float, t0: float, dwell_s: float, t, rssi) -> Listening:
        pulses = tuple(map(Pulse, t.tolist(), rssi.tolist())) if t.size else ()
        return Listening(f, t0, dwell_s, pulses, self.model.noise_floor_dbm)

    def _heard(self, f: float, t0: float, dwell_s: float, t1: float) -> Listening:
        body = self.body
        plan = body.plan
        servo_angle = self.servo.angle()
        if plan is not None and (self._ahead or self._foreseen is not None):
            got = self._ahead.pop((f, t0, t1), None)
            if got is None or got[0] is not plan or got[1] != servo_angle or got[2] != dwell_s:
                got = self._compute_ahead(f, t0, t1, dwell_s, plan, servo_angle)
            if got is not None:  # the tags' pulses foreseen, with the window's false alarms
                return self._listening(f, t0, dwell_s, *self.keyed.with_false_alarms(f, t0, t1, got[3]))
        if plan is None:  # at rest: one position and heading for the whole window
            rx = body.position_at(t0)
            alpha = body.heading_at(t0) + servo_angle
        else:
            track = _Track(plan, servo_angle)
            rx, alpha = track.positions, track.angles
        t, rssi = self.keyed.listen(f, t0, t1, self._sources(f, t0, t1), rx, alpha, self.antenna, self.propagation)
        return self._listening(f, t0, dwell_s, t, rssi)


class _SimScan:
    """A simulated sweep on one frequency (``SimReceiver.scan``): each listen takes the
    time ``SimReceiver.listen`` takes and notes, when its window is over, what a listen
    would have read then (the fish's positions, the robot's position and loop angle);
    ``results()`` computes every window heard at rest in one batch. A window heard while
    the robot moved is computed as it ends, as by ``listen``. Same Listenings as
    ``listen`` dwell by dwell, bit for bit (tested)."""

    def __init__(self, receiver: SimReceiver, frequency_mhz: float, dwell_s: float) -> None:
        self.receiver, self.frequency_mhz, self.dwell_s = receiver, frequency_mhz, dwell_s
        self._done: list = []  # a Listening (heard moving) or the window's (t0, t1, sources, rx, alpha)

    def listen(self) -> simpy.Event:
        rec = self.receiver
        f, dwell_s, t0, done = rec._dwell(self.frequency_mhz, self.dwell_s)
        done.callbacks.append(lambda ev: self._done.append(self._window(f, t0, dwell_s, float(rec.env.now))))
        return done

    def _window(self, f: float, t0: float, dwell_s: float, t1: float):
        rec = self.receiver
        body = rec.body
        if body.plan is not None:
            return rec._heard(f, t0, dwell_s, t1)
        rx = body.position_at(t0)
        return (t0, t1, rec._sources(f, t0, t1), (float(rx[0]), float(rx[1])), body.heading_at(t0) + rec.servo.angle())

    def results(self) -> list[Listening]:
        rec = self.receiver
        rest = [w for w in self._done if not isinstance(w, Listening)]
        heard = iter(rec.keyed.listen_at_rest(self.frequency_mhz, rest, rec.antenna, rec.propagation))
        out = []
        for w in self._done:
            if not isinstance(w, Listening):
                t, rssi = next(heard)
                w = rec._listening(self.frequency_mhz, w[0], self.dwell_s, t, rssi)
            out.append(w)
        self._done = []
        return out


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

"""What is on the air at one simulated robot's antenna: the twin's tags as a ``Scene``.

The true pulses come from the same physics and keyed noise as the analytic receiver
(``twin.sim.pulses.KeyedListener.true_pulses``: schedule, propagation, shadowing, loop
gain with the site's multipath at the servo angle, fading), so the IQ chain and the
analytic chain hear the same pulses; only the receiver differs.
"""

from __future__ import annotations

from .synth import Scene, TruePulse


def receiver_scene(receiver, t0_s: float, t1_s: float, center_mhz: float, half_band_hz: float,
                   names: dict[float, str] | None = None, servo_rad: float | None = None) -> Scene:
    """The pulses a ``twin.sim.receiver.SimReceiver``'s antenna gets over ``[t0_s, t1_s)``
    from the tags within ``half_band_hz`` of ``center_mhz``, with the robot where it is
    (moving or not) and the servo where it is now (or at ``servo_rad``, rad from the
    bow, or at ``servo_rad(t)`` for pulse times t: a turning antenna,
    ``twin.sdr.sweep.ServoSweep.angle_at``). ``names``: tag name per frequency."""
    from twin.sim.receiver import _Track

    body = receiver.body
    if callable(servo_rad):
        if body.plan is None:
            rx, heading = body.position_at(t0_s), body.heading_at(t0_s)

            def alpha(ts):
                return heading + servo_rad(ts)
        else:
            plan = body.plan

            def rx(ts):
                return plan.poses_at(ts)[0]

            def alpha(ts):
                return plan.poses_at(ts)[1] + servo_rad(ts)
        return _scene(receiver, t0_s, t1_s, center_mhz, half_band_hz, names, rx, alpha)
    servo_angle = receiver.servo.angle() if servo_rad is None else float(servo_rad)
    if body.plan is None:
        rx = body.position_at(t0_s)
        alpha = body.heading_at(t0_s) + servo_angle
    else:
        track = _Track(body.plan, servo_angle)
        rx, alpha = track.positions, track.angles
    return _scene(receiver, t0_s, t1_s, center_mhz, half_band_hz, names, rx, alpha)


def _scene(receiver, t0_s, t1_s, center_mhz, half_band_hz, names, rx, alpha) -> Scene:
    mid = 0.5 * (t0_s + t1_s)
    sources = [(tag, fish.position_at(mid), depth) for tag, fish, depth in receiver.sources
               if abs(tag.frequency_mhz - center_mhz) * 1e6 <= half_band_hz]
    pulses = []
    for tag, ts, ps in receiver.keyed.true_pulses(t0_s, t1_s, sources, rx, alpha, receiver.antenna,
                                                   receiver.propagation):
        name = (names or {}).get(tag.frequency_mhz, f"{tag.frequency_mhz:.4f}")
        w = tag.schedule.width_s
        pulses.extend(TruePulse(name, tag.frequency_mhz, float(t), w, float(p)) for t, p in zip(ts.tolist(), ps.tolist()))
    pulses.sort(key=lambda q: q.t_s)
    return Scene(pulses)

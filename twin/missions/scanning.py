"""Drive while the receiver scans a frequency list (thesis 8.1: "during the search phase,
we simply wait for a detection of a non-zero RSSI value").

``drive_and_scan`` is a SimPy process over the device interfaces: it starts
``vehicle.goto`` and, while the vehicle drives, dwells on each frequency in turn
(``receiver.listen``); after every dwell it asks ``on_listen`` whether to stop (a
detection, a lost signal, the battery reserve). The antenna is held at one servo angle
per pass over the list, cycling through ``servo_angles_rad``: a loop has nulls along its
axis, so one fixed orientation hears some directions 25 dB worse; two orthogonal
orientations bound that loss to 3 dB.

Units: metres, seconds, radians (servo angle relative to the heading; 0 = loop plane
along the heading, pi/2 = across it, most sensitive abeam).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

from twin.devices import GotoResult, Robot


@dataclass(slots=True)
class Dwell:
    """One listen while scanning: what was heard, and the pose estimate mid-dwell (a plain
    record, not frozen: a search builds thousands, and a frozen init costs twice as much)."""

    frequency_mhz: float
    t_s: float  # middle of the dwell
    xy_m: tuple[float, float]  # estimated position, mean of the dwell's start and end
    n_pulses: int
    rssi_dbm: float | None  # strongest pulse
    servo_rad: float
    noise_floor_dbm: float | None = None

    @property
    def snr_db(self) -> float:
        """Strongest pulse above the noise floor, dB (-inf when nothing was heard)."""
        if self.rssi_dbm is None or self.noise_floor_dbm is None:
            return -math.inf
        return self.rssi_dbm - self.noise_floor_dbm


@dataclass
class DriveScan:
    """How ``drive_and_scan`` ended: the goto's result and why it stopped early."""

    goto: GotoResult
    stopped_by: str | None  # what ``on_listen`` returned, None if the goal was reached
    dwells: list[Dwell] = field(default_factory=list)
    end_xy_m: tuple[float, float] = (0.0, 0.0)


def drive_and_scan(env, robot: Robot, goal_xy, frequencies: Callable[[], Sequence[float]], dwell_s: float,
                   on_listen: Callable[[Dwell], str | None], servo_angles_rad: Sequence[float] = (math.pi / 2,),
                   keep_dwells: bool = False):
    """SimPy process: drive to ``goal_xy`` scanning ``frequencies()`` (re-read each pass).

    Returns a ``DriveScan``; the vehicle is stopped when ``on_listen`` returns a reason
    (a string). With an empty list the drive is a plain ``goto``."""
    servo, pose, listen = robot.servo, robot.vehicle.pose, robot.receiver.listen
    move = robot.vehicle.goto(float(goal_xy[0]), float(goal_xy[1]))
    dwells: list[Dwell] = []
    reason = None
    k = 0
    last = None  # the pose at the end of the previous dwell: the start of the next one
    expect = getattr(robot.receiver, "expect", None)  # a receiver that computes a pass ahead (simulated)
    expected = None  # the list the receiver was told to expect, pass after pass
    while not move.triggered and reason is None:
        freqs = list(frequencies())
        if not freqs:
            break
        want = servo_angles_rad[k % len(servo_angles_rad)]
        k += 1
        if abs(servo.angle() - want) > 1e-3:
            yield servo.rotate_to(want)
        if expect is not None and freqs != expected:  # told once while the list stays the same: the
            n = len(servo_angles_rad)  # same list again pass after pass, the servo turning between them
            expect(freqs, dwell_s, repeat=True, servo_angles_rad=[servo_angles_rad[(k - 1 + i) % n] for i in range(n)])
            expected = freqs
        for f in freqs:
            if move.triggered:
                break
            p0 = last if last is not None and last.t_s == env.now else pose()
            heard = yield listen(f, dwell_s)
            p1 = last = pose()
            pulses = heard.pulses
            d = Dwell(float(f), 0.5 * (p0.t_s + p1.t_s), (0.5 * (p0.x_m + p1.x_m), 0.5 * (p0.y_m + p1.y_m)),
                      len(pulses), max([p.rssi_dbm for p in pulses]) if pulses else None, servo.angle(),
                      heard.noise_floor_dbm)
            if keep_dwells:
                dwells.append(d)
            reason = on_listen(d)
            if reason is not None:
                break
    if reason is not None and not move.triggered:
        yield robot.vehicle.stop()
    res = yield move
    end = pose()
    return DriveScan(res, reason, dwells, (end.x_m, end.y_m))


def scan_here(env, robot: Robot, frequencies: Sequence[float], dwell_s: float,
              servo_angles_rad: Sequence[float] = (0.0, math.pi / 2), min_pulses: int = 1):
    """SimPy process: at rest, listen to every frequency at each servo angle; value:
    {frequency: strongest RSSI} of those with at least ``min_pulses`` pulses in all (two
    pulses make a chance interference pulse, ~0.002 /s, an unlikely "tag")."""
    best: dict[float, float] = {}
    count: dict[float, int] = {}
    for a in servo_angles_rad:
        if abs(robot.servo.angle() - a) > 1e-3:
            yield robot.servo.rotate_to(a)
        for f in frequencies:
            heard = yield robot.receiver.listen(f, dwell_s)
            if heard.pulses:
                r = max(p.rssi_dbm for p in heard.pulses)
                best[f] = max(best.get(f, -math.inf), r)
                count[f] = count.get(f, 0) + len(heard.pulses)
    return {f: r for f, r in best.items() if count[f] >= min_pulses}

"""Boat and rover kinematics along a polyline, as a closed-form motion plan.

Model (engineering assumption, matching the thesis' waypoint navigation, ch 2): at each
waypoint the vehicle stops and turns in place to the next leg's heading at
``turn_rate_rad_s``, then drives the leg with a trapezoidal speed profile (accelerate at
``accel_mps2`` to the cruise speed, cruise, brake at the same rate to stop on the
waypoint), triangular when the leg is too short to reach cruise speed. Collinear legs are
merged (no stop between them). A plan is a table of phases with constant acceleration and
constant turn rate, so every query is closed-form after one binary search: O(log n) per
time, vectorized over many times (``positions_at``) for the radio receiver.

Units: metres, seconds, radians counter-clockwise from +x (east), m/s, m/s^2.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import Sequence

import numpy as np

TURN, DRIVE = 0, 1  # phase kinds


@dataclass(frozen=True)
class KinematicLimits:
    """Speed, acceleration and turn-rate limits of a chassis, and its cruise speed."""

    max_speed_mps: float
    accel_mps2: float  # also the braking rate; math.inf: instant speed changes
    turn_rate_rad_s: float  # turning in place; math.inf: instant turns
    cruise_speed_mps: float = 1.0


# QBoat: 2 m, ~1 m/s average (thesis ch 2); 1.5 m/s max with laptop and analyzer aboard
# (assumption). 0.25 m/s^2: ~15 N of spare thrust on a ~45 kg hull plus added mass, 4 s
# to cruise (assumption). 20 deg/s: differential thrust turning in place (assumption).
BOAT = KinematicLimits(max_speed_mps=1.5, accel_mps2=0.25,
                       turn_rate_rad_s=math.radians(20.0), cruise_speed_mps=1.0)
# Husky A100: < 2 m/s max, 1 m/s typical (thesis ch 2). Clearpath's controller allows
# 3 m/s^2 and 2 rad/s (husky_control/config/control.yaml), but on ice rubber friction
# mu ~ 0.1 bounds a <= mu*g ~ 1 m/s^2: 0.5 m/s^2 without wheel slip, and a skid-steer
# turn in place of 0.6 rad/s (~35 deg/s) (assumptions).
ROVER = KinematicLimits(max_speed_mps=1.9, accel_mps2=0.5, turn_rate_rad_s=0.6,
                        cruise_speed_mps=1.0)


def wrap_angle(a):
    """Angle(s), radians, wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def _dedupe(points) -> list[tuple[float, float]]:
    p = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    if not p:
        raise ValueError("plan_motion needs at least one point")
    keep = [tuple(p[0])]
    for x, y in p[1:]:
        if math.hypot(x - keep[-1][0], y - keep[-1][1]) > 1e-9:
            keep.append((x, y))
    return keep


def _merge_collinear(keep: list) -> list[tuple[float, float]]:
    """Drop waypoints that lie on a straight same-direction continuation."""
    out = [keep[0]]
    for i in range(1, len(keep) - 1):
        (ax, ay), (bx, by), (cx, cy) = out[-1], keep[i], keep[i + 1]
        ux, uy, vx, vy = bx - ax, by - ay, cx - bx, cy - by
        cross = ux * vy - uy * vx
        if abs(cross) <= 1e-12 * math.hypot(ux, uy) * math.hypot(vx, vy) and ux * vx + uy * vy > 0:
            continue  # b lies on the straight leg a-c
        out.append(keep[i])
    if len(keep) > 1:
        out.append(keep[-1])
    return out


class _Column:
    """A column of a ``MotionPlan``'s phase table as an array, built (all of them) on first
    use: most plans (a truncation, a short leg) are only ever queried one time at a time."""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, plan, owner=None):
        if plan is None:
            return self
        plan._columns()
        return plan.__dict__[self.name]


class MotionPlan:
    """Closed-form trajectory: a table of constant-acceleration, constant-turn-rate phases.

    Before ``t0`` the vehicle is at the start; from ``t_end`` on at ``end``, at rest.
    ``waypoints``: the planned points (repeats dropped).
    """

    _FIELDS = ("t", "dur", "kind", "s0", "v0", "a", "h0", "w", "ox", "oy", "ux", "uy", "sl")
    _t, _dur, _kind, _s0, _v0, _a, _h0, _w, _ox, _oy, _ux, _uy, _sl = (_Column() for _ in _FIELDS)
    _pose_rows, _t_next = _Column(), _Column()  # the table as one array (a halved), its phase starts but the first

    def __init__(self, rows: list[tuple], t0_s: float, start_xy, heading0_rad: float,
                 accel_mps2: float, waypoints: np.ndarray):
        self.t0 = float(t0_s)
        self.accel_mps2 = float(accel_mps2)
        self.waypoints = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        self.start = (float(start_xy[0]), float(start_xy[1]))
        if not rows:  # at rest: one empty turn phase
            rows = [(self.t0, 0.0, TURN, 0.0, 0.0, 0.0, heading0_rad, 0.0,
                     self.start[0], self.start[1], 0.0, 0.0, 0.0)]
        self._rows = rows  # Python floats (kind: int); the columns as arrays on first vector use
        self._tl = [float(r[0]) for r in rows]  # for scalar bisect
        last = rows[-1]
        self.t_end = float(last[0] + last[1])
        x, y, h, _, s = self._eval_scalar(len(rows) - 1, last[1])
        self.end = (x, y)
        self.end_heading = h
        self.distance_m = s
        self.heading0 = float(heading0_rad)

    def _set_end(self, end_xy, distance_m: float) -> None:
        """Pin the end state to exact values (removes float round-off of the last leg)."""
        self.end = (float(end_xy[0]), float(end_xy[1]))
        self.distance_m = float(distance_m)

    def _columns(self) -> None:
        """The phase table's columns as arrays (``_t``, ``_dur``, ... of ``_FIELDS``)."""
        tab = np.array(self._rows, dtype=float)
        d = self.__dict__
        for field, col in zip(self._FIELDS, tab.T.copy()):  # each column contiguous
            d["_" + field] = col
        d["_kind"] = d["_kind"].astype(int)
        tab[:, 5] *= 0.5  # a -> a / 2 (exact): for poses_at, all columns of a time's row in one take
        d["_pose_rows"] = tab
        d["_t_next"] = tab[1:, 0].copy()  # searchsorted on it: the phase index, >= 0

    # ------------------------------------------------------------------ scalar queries
    def _eval_scalar(self, k: int, dt: float):
        t, dur, kind, s0, v0, a, h0, w, ox, oy, ux, uy, sl = self._rows[k]
        s = s0 + v0 * dt + 0.5 * a * dt * dt
        return (ox + ux * (s - sl), oy + uy * (s - sl),
                (h0 + w * dt + math.pi) % (2 * math.pi) - math.pi, v0 + a * dt, s)

    def _locate(self, t: float) -> tuple[int, float]:
        """Phase index and time into it, for t0 <= t < t_end."""
        k = max(bisect_right(self._tl, t) - 1, 0)
        return k, max(t - self._tl[k], 0.0)

    def _at(self, t: float):
        """(x, y, heading, speed, distance) at ``t``: ``_eval_scalar`` of its phase."""
        if t >= self.t_end:
            return self.end[0], self.end[1], self.end_heading, 0.0, self.distance_m
        tl = self._tl
        k = bisect_right(tl, t) - 1
        if k < 0:
            k, dt = 0, 0.0
        else:
            dt = t - tl[k]
        return self._eval_scalar(k, dt)

    def state_at(self, t_s: float) -> tuple[float, float, float, float]:
        """(x_m, y_m, heading_rad, speed_mps) at time ``t_s``."""
        return self._at(float(t_s))[:4]

    def position_at(self, t_s: float) -> tuple[float, float]:
        """(x, y) metres at ``t_s``."""
        x, y, _, _, _ = self._at(float(t_s))
        return x, y

    def heading_at(self, t_s: float) -> float:
        """Heading, rad in [-pi, pi), at ``t_s``."""
        return self._at(float(t_s))[2]

    def speed_at(self, t_s: float) -> float:
        """Speed over ground, m/s, at ``t_s``."""
        return self._at(float(t_s))[3]

    def distance_until(self, t_s: float) -> float:
        """Distance driven from ``t0`` to ``t_s``, metres."""
        return self._at(float(t_s))[4]

    # ------------------------------------------------------------------ vector queries
    def _eval(self, t_s):
        t = np.asarray(t_s, dtype=float)
        k = np.minimum(np.maximum(np.searchsorted(self._t, t, side="right") - 1, 0), len(self._t) - 1)
        dt = np.minimum(np.maximum(t - self._t[k], 0.0), self._dur[k])  # np.clip is slow on small arrays
        s = self._s0[k] + self._v0[k] * dt + 0.5 * self._a[k] * dt * dt
        return k, dt, s

    def positions_at(self, t_s) -> np.ndarray:
        """Positions (..., 2) metres at an array of times (any order)."""
        k, dt, s = self._eval(t_s)
        d = s - self._sl[k]
        after = np.asarray(t_s) >= self.t_end
        x = np.where(after, self.end[0], self._ox[k] + self._ux[k] * d)
        y = np.where(after, self.end[1], self._oy[k] + self._uy[k] * d)
        return np.stack([x, y], axis=-1)

    def headings_at(self, t_s) -> np.ndarray:
        """Headings, rad in [-pi, pi), at an array of times."""
        k, dt, _ = self._eval(t_s)
        h = (self._h0[k] + self._w[k] * dt + math.pi) % (2 * math.pi) - math.pi
        return np.where(np.asarray(t_s) >= self.t_end, self.end_heading, h)

    def poses_at(self, t_s) -> tuple[np.ndarray, np.ndarray]:
        """``(positions_at(t_s), headings_at(t_s))`` for a 1-D array of times, bit for bit;
        a few times (a dwell's pulses) are evaluated one by one in plain floats, faster
        than the array code on tiny arrays."""
        t = np.asarray(t_s, dtype=float)
        if t.size > 8:  # _eval's arithmetic on each time's row of the table, taken at once
            r = self._pose_rows.take(np.searchsorted(self._t_next, t, side="right"), axis=0)
            dt = np.minimum(np.maximum(t - r[:, 0], 0.0), r[:, 1])
            d = r[:, 3] + r[:, 4] * dt + r[:, 5] * dt * dt - r[:, 12]  # s - sl
            xy = r[:, 8:10] + r[:, 10:12] * d[:, None]  # (ox, oy) + (ux, uy) d
            h = (r[:, 6] + r[:, 7] * dt + math.pi) % (2 * math.pi) - math.pi
            after = t >= self.t_end
            if after.any():
                xy[after] = self.end
                h[after] = self.end_heading
            return xy, h
        states = [self._at(x) for x in t.tolist()]
        return (np.array([(s[0], s[1]) for s in states], dtype=float).reshape(-1, 2),
                np.array([s[2] for s in states], dtype=float))

    def speeds_at(self, t_s) -> np.ndarray:
        """Speeds, m/s, at an array of times."""
        k, dt, _ = self._eval(t_s)
        return np.where(np.asarray(t_s) >= self.t_end, 0.0, self._v0[k] + self._a[k] * dt)

    def time_at_distance(self, s_m):
        """Earliest time(s) at which the driven distance reaches ``s_m`` metres
        (clipped to [0, distance_m])."""
        s = np.clip(np.asarray(s_m, dtype=float), 0.0, self.distance_m)
        drive = np.flatnonzero(self._kind == DRIVE)
        if len(drive) == 0:
            return np.full(s.shape, self.t0)[()] if s.ndim else self.t0
        send = self._s0[drive] + self._v0[drive] * self._dur[drive] \
            + 0.5 * self._a[drive] * self._dur[drive] ** 2
        k = drive[np.clip(np.searchsorted(send, s, side="left"), 0, len(drive) - 1)]
        ds = np.maximum(s - self._s0[k], 0.0)
        v0, a = self._v0[k], self._a[k]
        root = np.sqrt(np.maximum(v0 * v0 + 2 * a * ds, 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            tau = np.where(ds > 0, 2 * ds / (v0 + root), 0.0)  # stable quadratic root
        out = np.where(s > 0, self._t[k] + np.minimum(tau, self._dur[k]), self.t0)
        return float(out) if out.ndim == 0 else out

    @property
    def arrival_times_s(self) -> np.ndarray:
        """Time of (first) arrival at each of ``waypoints``, seconds."""
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.waypoints, axis=0).T))])
        return np.atleast_1d(self.time_at_distance(cum))

    # ------------------------------------------------------------------ energy
    def speed_integrals(self, t_from_s: float | None = None, t_to_s: float | None = None):
        """Exact integrals over [t_from, t_to] (default: the whole plan) for power models:
        ``np.array([turning_s, moving_s, int v dt (m), int v^2 dt (m^2/s),
        int v^3 dt (m^3/s^2)])``. ``moving_s`` counts drive phases (speed > 0 inside).
        A plan of a few phases (a leg: four) is integrated row by row in floats and summed
        as numpy sums (``_np_sum``): the same values as the array code, without its overhead."""
        ta = self.t0 if t_from_s is None else float(t_from_s)
        tb = self.t_end if t_to_s is None else float(t_to_s)
        if len(self._rows) > 16:
            return self._speed_integrals(ta, tb)
        turn, td, i1, i2, i3 = [], [], [], [], []
        for t, dur, kind, _, v0, a, _, _, _, _, _, _, _ in self._rows:
            end = t + dur
            lo, hi = min(max(ta, t), end), min(max(tb, t), end)
            T = max(hi - lo, 0.0)
            if kind != DRIVE:
                turn.append(T)
                T = 0.0
            va, vb = v0 + a * (lo - t), v0 + a * (hi - t)
            td.append(T)
            i1.append(T * (va + vb) / 2)
            i2.append(T * (va * va + va * vb + vb * vb) / 3)
            i3.append(T * (va + vb) * (va * va + vb * vb) / 4)
        return np.array([_np_sum(turn), _np_sum(td), _np_sum(i1), _np_sum(i2), _np_sum(i3)])

    def _speed_integrals(self, ta: float, tb: float) -> np.ndarray:
        ends = self._t + self._dur
        lo = np.minimum(np.maximum(ta, self._t), ends)  # np.clip, which is slow on small arrays
        hi = np.minimum(np.maximum(tb, self._t), ends)
        T = np.maximum(hi - lo, 0.0)
        va = self._v0 + self._a * (lo - self._t)
        vb = self._v0 + self._a * (hi - self._t)
        drive = self._kind == DRIVE
        Td = np.where(drive, T, 0.0)
        return np.array([
            T[~drive].sum(),
            Td.sum(),
            (Td * (va + vb) / 2).sum(),
            (Td * (va * va + va * vb + vb * vb) / 3).sum(),
            (Td * (va + vb) * (va * va + vb * vb) / 4).sum(),
        ])

    @property
    def moving_time_s(self) -> float:
        """Time spent driving (drive phases), seconds."""
        return float(self._dur[self._kind == DRIVE].sum())

    @property
    def turning_time_s(self) -> float:
        """Time spent turning in place, seconds."""
        return float(self._dur[self._kind == TURN].sum())

    @property
    def phases(self) -> dict[str, np.ndarray]:
        """The phase table: start ``t_s``, ``duration_s``, ``kind`` (0 turn, 1 drive),
        speed at start ``v0_mps`` and ``accel_mps2`` (speed is linear within a phase)."""
        return {"t_s": self._t.copy(), "duration_s": self._dur.copy(),
                "kind": self._kind.copy(), "v0_mps": self._v0.copy(),
                "accel_mps2": self._a.copy()}

    # ------------------------------------------------------------------ editing
    def truncate(self, t_s: float, brake: bool = False) -> "MotionPlan":
        """The plan stopped at ``t_s``: motion frozen there (``brake=False``: e.g. the
        battery died) or braking at ``accel_mps2`` from ``t_s`` along the current leg
        (``brake=True``: a stop command; never overshoots the next waypoint)."""
        t = float(t_s)
        if t >= self.t_end:
            return self
        if t <= self.t0:
            rows = []
        else:
            k, dt = self._locate(t)
            rows = list(self._rows[:k])
            row = self._rows[k]
            x, y, h, v, s = self._eval_scalar(k, dt)
            rows.append((row[0], dt) + row[2:])
            if brake and row[2] == DRIVE and v > 0 and math.isfinite(self.accel_mps2):
                rows.append((row[0] + dt, v / self.accel_mps2, DRIVE, s, v,
                             -self.accel_mps2) + row[6:])
        return MotionPlan(rows, self.t0, self.start, self.heading0, self.accel_mps2,
                          self.waypoints)


def _np_sum(x: list, lo: int = 0, n: int | None = None) -> float:
    """``float(np.sum(np.array(x)))`` bit for bit: numpy's pairwise summation of a float64
    array (sequential below 8 terms, eight partial sums up to 128, halves above), from 0."""
    if n is None:
        return 0.0 + _np_sum(x, 0, len(x))
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += x[i]
        return res
    if n <= 128:
        r = x[lo:lo + 8]
        m = n - n % 8
        for i in range(lo + 8, lo + m, 8):
            for j in range(8):
                r[j] += x[i + j]
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for i in range(lo + m, lo + n):
            res += x[i]
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _np_sum(x, lo, n2) + _np_sum(x, lo + n2, n - n2)


def plan_motion(points: Sequence[Sequence[float]], heading0_rad: float | None = None,
                speed_mps: float | None = None, limits: KinematicLimits = BOAT,
                t0_s: float = 0.0) -> MotionPlan:
    """Plan driving ``points`` [(x, y), ...] (the first is the start) from rest at ``t0_s``.

    ``heading0_rad``: initial heading (None: already facing the first leg).
    ``speed_mps``: cruise speed (None: ``limits.cruise_speed_mps``), capped at
    ``limits.max_speed_mps``.
    """
    wps = _dedupe(points)
    pts = _merge_collinear(wps)
    v = min(limits.cruise_speed_mps if speed_mps is None else float(speed_mps),
            limits.max_speed_mps)
    if v <= 0:
        raise ValueError("speed must be positive")
    acc, rate = float(limits.accel_mps2), float(limits.turn_rate_rad_s)
    if len(pts) > 1 and heading0_rad is None:
        heading0_rad = math.atan2(pts[1][1] - pts[0][1], pts[1][0] - pts[0][0])
    h = float(heading0_rad or 0.0)
    h_start = h
    t, s = float(t0_s), 0.0
    rows = []
    for (ox, oy), (bx, by) in zip(pts[:-1], pts[1:]):
        dx, dy = bx - ox, by - oy
        L = math.hypot(dx, dy)
        ux, uy = dx / L, dy / L
        hd = math.atan2(dy, dx)
        dh = (hd - h + math.pi) % (2 * math.pi) - math.pi
        if dh != 0.0 and math.isfinite(rate):
            dur = abs(dh) / rate
            rows.append((t, dur, TURN, s, 0.0, 0.0, h, math.copysign(rate, dh),
                         ox, oy, ux, uy, s))
            t += dur
        h = hd
        if not math.isfinite(acc):
            prof = [(L / v, v, 0.0)]
        elif L > v * v / acc:  # trapezoid
            ta = v / acc
            prof = [(ta, 0.0, acc), ((L - v * ta) / v, v, 0.0), (ta, v, -acc)]
        else:  # triangle
            vp = math.sqrt(acc * L)
            prof = [(vp / acc, 0.0, acc), (vp / acc, vp, -acc)]
        sl = s
        for dur, v0, aa in prof:
            if dur <= 0.0:
                continue
            rows.append((t, dur, DRIVE, s, v0, aa, hd, 0.0, ox, oy, ux, uy, sl))
            t += dur
            s += v0 * dur + 0.5 * aa * dur * dur
        s = sl + L  # no drift of the arc length across legs
    plan = MotionPlan(rows, t0_s, pts[0], h_start, acc, wps)
    if len(pts) > 1:
        plan._set_end(pts[-1], s)
    return plan

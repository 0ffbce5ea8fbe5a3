"""The turn-based game of thesis 10.1 / 11.1, shared by the open plane and the disc.

Distances in steps (each player moves at most 1 a turn), angles in radians, the arena a
disc of radius ``arena_radius`` centred on the origin c (``math.inf``: the open plane).
A turn t, as in the thesis:

1. the pursuer measures ``b(t) = b*(t) + alpha(t)``; the evader chooses the offset,
   ``|alpha(t)| <= alpha`` (the engine clips an illegal request and counts it);
2. the pursuer moves (step <= 1, inside the arena); if the evader is then within the
   capture radius ``r`` the pursuer wins;
3. the evader moves (step <= 1, inside the arena).

Pursuers expose ``move(p, b) -> p'`` (deterministic, a function of its own past positions
and bearings, the thesis' pi_p(P, B)) and ``clone()``, the copy an evader simulates.
Evaders expose ``start(p, arena_radius) -> e``, ``bearing(p, e, pursuer) -> b`` and
``move(p, e) -> e'``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

_TOL = 1e-9


def angle_of(v) -> float:
    """Orientation of the vector ``v`` (rad)."""
    return math.atan2(float(v[1]), float(v[0]))


def wrap(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def clamp_step(frm, to, arena_radius: float) -> np.ndarray:
    """``to`` moved back to within one step of ``frm`` and inside the arena (a projection
    onto each convex set in turn, so the step stays <= 1)."""
    frm = np.asarray(frm, float)
    to = np.asarray(to, float)
    v = to - frm
    n = float(np.hypot(*v))
    if n > 1.0:
        to = frm + v / n
    rad = float(np.hypot(*to))
    if rad > arena_radius:
        to = to * (arena_radius / rad)
    return to


class GameError(RuntimeError):
    """A player broke the rules (a pursuer stepping more than 1 or leaving the arena)."""


@dataclass
class Game:
    """One played game. Arrays are per turn: ``pursuer``/``evader`` hold the positions at
    the start of each turn plus the final ones (n + 1 rows); ``bearing`` the measurement
    and ``true_bearing`` b* (n rows); ``phase`` the evader's phase label per turn."""

    alpha: float
    arena_radius: float
    capture_radius: float
    pursuer: np.ndarray
    evader: np.ndarray
    bearing: np.ndarray
    true_bearing: np.ndarray
    phase: list[str] = field(default_factory=list)
    winner: str = "evader"
    turns: int = 0
    clipped_offsets: int = 0

    @property
    def separation(self) -> np.ndarray:
        """|p(t) - e(t)| at the start of every turn and at the end (n + 1 values)."""
        return np.hypot(*(self.evader - self.pursuer).T)

    @property
    def max_offset(self) -> float:
        """Largest |b - b*| the evader applied (rad); <= alpha by the rules."""
        if not len(self.bearing):
            return 0.0
        return float(np.max(np.abs([wrap(a - b) for a, b in zip(self.bearing, self.true_bearing)])))


def play(pursuer, evader, turns: int, alpha: float, arena_radius: float = math.inf,
         capture_radius: float = 0.0, pursuer_start=(0.0, 0.0), evader_start=None) -> Game:
    """Play up to ``turns`` turns (the horizon); the evader wins if it is never captured."""
    if turns < 1:
        raise ValueError("turns must be >= 1")
    p = np.asarray(pursuer_start, float)
    e = np.asarray(evader.start(p, arena_radius) if evader_start is None else evader_start, float)
    ps, es, bs, bts, phases = [p], [e], [], [], []
    clipped, winner, n = 0, "evader", turns
    for t in range(turns):
        b_true = angle_of(e - p)
        b = float(evader.bearing(p, e, pursuer))
        off = wrap(b - b_true)
        if abs(off) > alpha + _TOL:
            clipped += 1
            b = b_true + math.copysign(alpha, off)
        phases.append(getattr(evader, "phase", ""))
        p_new = np.asarray(pursuer.move(p, b), float)
        if np.hypot(*(p_new - p)) > 1.0 + 1e-7 or np.hypot(*p_new) > arena_radius + 1e-7:
            raise GameError(f"pursuer {type(pursuer).__name__} moved illegally at turn {t}: {p} -> {p_new}")
        bs.append(b)
        bts.append(b_true)
        p = p_new
        if np.hypot(*(e - p)) <= capture_radius:
            ps.append(p)
            es.append(e)
            winner, n = "pursuer", t + 1
            break
        e = clamp_step(e, evader.move(p, e), arena_radius)
        ps.append(p)
        es.append(e)
    return Game(alpha, arena_radius, capture_radius, np.array(ps), np.array(es), np.array(bs), np.array(bts),
                phases, winner, n, clipped)

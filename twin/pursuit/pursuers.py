"""Deterministic pursuer policies pi_p(P, B) for the open plane (thesis 10.1).

Each moves one step a turn and keeps inside an arena of radius ``arena_radius``
(default the open plane). ``clone()`` is the copy the evader of Algorithm 10.1 simulates.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from .game import clamp_step, unit


class BearingPursuer:
    """Steps 1 along the measured bearing: the equal-speed pursuer's best move with exact
    bearings (it then holds the separation, thesis 10 introduction)."""

    name = "bearing"

    def __init__(self, arena_radius: float = math.inf):
        self.arena_radius = arena_radius

    def heading(self, b: float) -> float:
        return b

    def move(self, p, b: float) -> np.ndarray:
        return clamp_step(p, np.asarray(p, float) + unit(self.heading(b)), self.arena_radius)

    def clone(self):
        return copy.deepcopy(self)


class SmoothedPursuer(BearingPursuer):
    """Steps 1 along an exponentially smoothed bearing: the heading is the direction of
    ``weight * u(h_prev) + (1 - weight) * u(b)`` (a circular running mean, so a bias that
    alternates sides averages out)."""

    name = "smoothed"

    def __init__(self, weight: float = 0.5, arena_radius: float = math.inf):
        if not 0.0 <= weight < 1.0:
            raise ValueError(f"weight must be in [0, 1), got {weight}")
        super().__init__(arena_radius)
        self.weight = weight
        self._h: float | None = None

    def heading(self, b: float) -> float:
        if self._h is None:
            self._h = b
        else:
            v = self.weight * unit(self._h) + (1.0 - self.weight) * unit(b)
            self._h = math.atan2(v[1], v[0]) if np.hypot(*v) > 1e-12 else b
        return self._h


class CenteringPursuer(BearingPursuer):
    """Steps along the bearing turned by half the largest offset toward the side the last
    bearings moved to (it guesses the evader's bias from the bearing's drift)."""

    name = "drift-corrected"

    def __init__(self, alpha: float, arena_radius: float = math.inf):
        super().__init__(arena_radius)
        self.alpha = alpha
        self._last: float | None = None

    def heading(self, b: float) -> float:
        turn = 0.0 if self._last is None else math.remainder(b - self._last, 2 * math.pi)
        self._last = b
        return b + math.copysign(self.alpha / 2, turn) if turn else b


POLICY_NAMES = ("bearing", "smoothed", "drift-corrected")


def make_policy(name: str, alpha: float, arena_radius: float = math.inf):
    """An open-plane policy by name: ``bearing``, ``smoothed`` or ``drift-corrected``."""
    if name == "bearing":
        return BearingPursuer(arena_radius)
    if name == "smoothed":
        return SmoothedPursuer(arena_radius=arena_radius)
    if name == "drift-corrected":
        return CenteringPursuer(alpha, arena_radius)
    raise ValueError(f"unknown pursuer policy {name!r} (bearing, smoothed, drift-corrected)")

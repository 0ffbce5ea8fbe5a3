"""The evader of Algorithm 10.1 (thesis 10.1.1): rounds that grow the separation.

A round starts with the pursuer at p(0), the evader at e(0), d = |p(0) e(0)|, in a frame
with the x axis along p(0) -> e(0). It lasts T = ceil(T_alpha d) turns (Eq 10.1). The
evader simulates the declared (deterministic) pursuer on the bearings
``B(k) = b*(k) - alpha``, b* the orientation from the simulated pursuer to the upper path
``(d + k cos rho, k sin rho)``; if the simulated pursuer ends on or below the x axis it
follows that upper path, else its mirror image, giving the same bearings (Lemma 10.2).

Rounding T up makes the geometry's 2 alpha bound (Eq 10.7) slightly exceeded at the last
turn with the rho of T_alpha; the round here uses rho for the rounded length,
``T_alpha' = T / d`` (Eq 10.2 reconstructed, ``theory.departure_angle``), so every offset
stays within alpha; the separation then grows by eta(T_alpha') per round, slightly less
than with the unrounded T_alpha for small d, never less than Corollary 1's rate over the
round when the pursuer is not at the worst point p*(T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import theory
from .game import angle_of


@dataclass
class RoundPlan:
    """A planned round: the bearings to give, where the (simulated) pursuer will be at the
    start of each turn, and the evader's positions after each of its moves."""

    bearings: list[float]
    pursuer: list[np.ndarray]
    evader: list[np.ndarray]
    k: int = 0

    def done(self) -> bool:
        return self.k >= len(self.bearings)

    def on_track(self, p) -> bool:
        return not self.done() and float(np.hypot(*(np.asarray(p) - self.pursuer[self.k]))) < 1e-7


def plan_round(p0, e0, pursuer, alpha: float) -> RoundPlan:
    """One round of Algorithm 10.1 against a clone of ``pursuer`` (unchanged)."""
    p0 = np.asarray(p0, float)
    e0 = np.asarray(e0, float)
    d = float(np.hypot(*(e0 - p0)))
    T = max(1, math.ceil(theory.round_factor(alpha) * d - 1e-9))
    rho = theory.departure_angle(alpha, T / d)
    ux = (e0 - p0) / d
    uy = np.array([-ux[1], ux[0]])

    def path(k: int, side: float) -> np.ndarray:
        return p0 + (d + k * math.cos(rho)) * ux + side * k * math.sin(rho) * uy

    sim = pursuer.clone()
    ph, bearings, ps = p0, [], []
    for k in range(T):
        ps.append(ph)
        b = angle_of(path(k, 1.0) - ph) - alpha
        bearings.append(b)
        ph = np.asarray(sim.move(ph, b), float)
    side = 1.0 if float(np.dot(ph - p0, uy)) <= 0.0 else -1.0
    return RoundPlan(bearings, ps, [path(k, side) for k in range(1, T + 1)])


class RoundEvader:
    """Repeated rounds of Algorithm 10.1 (Theorem 10.1): the open-plane evader."""

    phase = "round"

    def __init__(self, alpha: float):
        theory.corollary_rate(alpha)  # checks 0 < alpha <= pi/2
        self.alpha = alpha
        self.plan: RoundPlan | None = None
        self.round_starts: list[int] = []  # turn index at which each round began
        self.replans = 0  # rounds abandoned because the pursuer left the simulated path
        self._t = 0

    def start(self, p, arena_radius):
        return np.asarray(p, float) + np.array([2.0, 0.0])

    def bearing(self, p, e, pursuer) -> float:
        if self.plan is None or not self.plan.on_track(p):
            self.replans += self.plan is not None
            self.plan = plan_round(p, e, pursuer, self.alpha)
            self.round_starts.append(self._t)
        self._t += 1
        return self.plan.bearings[self.plan.k]

    def move(self, p, e):
        target = self.plan.evader[self.plan.k]
        self.plan.k += 1
        if self.plan.done():
            self.plan = None
        return target

"""Lion and man in a disc with uncertain bearings (thesis 11.1): the evader's
three-phase strategy (11.1.1, Theorem 11.1), simple evaders, and ``play_lion_man``.

``ThreePhaseEvader`` (home region H of radius R_alpha, Eq 11.4; separation d, Theorem
11.2's d = r / sin(alpha/6) by default):

* wait at R_alpha - 2r, diametrically opposite the pursuer, until the pursuer enters H
  or comes within 2r; then flee straight away from it to the boundary of H;
* Phase 1: rounds of Algorithm 10.1 (``open_plane.plan_round``) until |pe| >= d;
* Phase 2: theta = pi - angle(e p c), the angle of p -> e against c -> p. If theta >
  alpha/3, go to Phase 3. Else, while |pe| > 2d (a pursuer that stayed away: the
  lemmas assume |pe| ~ d), wait with true bearings, C(p) following the pursuer. Else
  wait (true bearings) while the pursuer stays inside C(p),
  the circle through it about c; when it leaves C(p), simulate it for n = floor(d) turns
  on bearings toward the path e -> e+ (offset -alpha), e+- = e + n u(p->e rotated by
  +-alpha) (the same two-path argument as Lemma 10.2, exact at n <= |pe|); if the
  simulated pursuer ends inside C(p) (region III) keep waiting, else go to whichever of
  e+ / e- lies on the other side of the line c e than the simulated pursuer (regions I /
  II, Lemma 11.1), then re-check theta;
* Phase 3: dash at pi/2 + phi from the line c -> p, on the evader's side, phi = theta -
  asin(r / |pe|) (Figure 11.4: perpendicular to the tangent from e to the capture circle,
  Lemma 11.2; true bearings, the perpendicular-bisector argument needs no deception)
  until the point of that line nearest the centre, then Phase 1 again (the game
  "resets"; the wait and the flee come before the first Phase 1 only).

Reconstructions: which of e+ / e- is "e1" is not legible in the converted Figure 11.3;
the side opposite the pursuer is the one that makes theta grow, as Lemma 11.1 requires.
The thesis' evader knows the arena is at least Eq 11.12's radius; in a smaller arena
H is shrunk to fit, R_H = max(2r, R - d (2 + 1/gamma)), the evader starts at 0.9 R
instead of R_H - 2r, and nothing is guaranteed.
"""

from __future__ import annotations

import math

import numpy as np

from . import theory
from .game import Game, angle_of, play, unit, wrap
from .open_plane import RoundPlan, plan_round


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _theta(p, e) -> float:
    """pi - angle(e p c): the angle of p -> e against c -> p (0 when p is the centre)."""
    if float(np.hypot(*p)) < 1e-9:
        return 0.0
    return abs(wrap(angle_of(np.asarray(e) - p) - angle_of(p)))


class ThreePhaseEvader:
    """The evader of Theorem 11.1 (module docstring); ``phase`` names the current phase."""

    def __init__(self, alpha: float, r: float, arena_radius: float, d: float | None = None):
        self.alpha, self.r = alpha, r
        self.d = theory.default_separation(alpha, r) if d is None else d
        gamma = theory.corollary_rate(alpha)
        home = theory.home_radius(alpha, r, self.d)
        self.home = min(home, max(2 * r, arena_radius - self.d * (2 + 1 / gamma)))
        self.start_radius = self.home - 2 * r if self.home == home else 0.9 * arena_radius
        self.phase = "wait"
        self.plan: RoundPlan | None = None
        self.c_radius = 0.0
        self.dash: np.ndarray | None = None
        self.resets = 0  # completed Phase 3 dashes

    def start(self, p, arena_radius):
        P = float(np.hypot(*p))
        away = -np.asarray(p, float) / P if P > 1e-9 else np.array([-1.0, 0.0])
        return away * self.start_radius

    # -- bearing: phase transitions happen at the start of a turn -----------------
    def bearing(self, p, e, pursuer) -> float:
        p, e = np.asarray(p, float), np.asarray(e, float)
        true = angle_of(e - p)
        sep = float(np.hypot(*(e - p)))
        if self.phase == "wait" and (float(np.hypot(*p)) <= self.home or sep <= 2 * self.r):
            self.phase = "flee"
        if self.phase == "phase1" and (self.plan is None or not self.plan.on_track(p)):
            if sep >= self.d:
                self._enter_phase2(p, e)
            else:
                self.plan = plan_round(p, e, pursuer, self.alpha)
        if self.phase == "phase2" and self.plan is not None and not self.plan.on_track(p):
            self.plan = None
            self._enter_phase2(p, e)
        if self.phase == "phase2" and self.plan is None:
            if _theta(p, e) > self.alpha / 3:
                self._enter_phase3(p, e)
            elif sep > 2 * self.d:  # far: let the pursuer come to Phase 1's separation
                self.c_radius = float(np.hypot(*p))
            elif float(np.hypot(*p)) > self.c_radius + 1e-9:
                self._look_ahead(p, e, pursuer)
        if self.plan is not None and self.phase in ("phase1", "phase2"):
            return self.plan.bearings[self.plan.k]
        return true

    def _enter_phase2(self, p, e):
        self.phase = "phase2"
        self.plan = None
        self.c_radius = float(np.hypot(*p))

    def _look_ahead(self, p, e, pursuer):
        n = max(1, math.floor(min(self.d, float(np.hypot(*(e - p))))))
        w = angle_of(e - p)
        sim = pursuer.clone()
        ph, bearings, ps = p, [], []
        for k in range(n):
            ps.append(ph)
            bearings.append(angle_of(e + k * unit(w + self.alpha) - ph) - self.alpha)
            ph = np.asarray(sim.move(ph, bearings[-1]), float)
        if float(np.hypot(*ph)) <= self.c_radius:  # region III
            self.c_radius = float(np.hypot(*p))
            return
        side_p = math.copysign(1.0, _cross(e, ph))
        sign = 1.0 if math.copysign(1.0, _cross(e, unit(w + self.alpha))) != side_p else -1.0
        self.plan = RoundPlan(bearings, ps, [e + k * unit(w + sign * self.alpha) for k in range(1, n + 1)])

    def _enter_phase3(self, p, e):
        self.phase = "phase3"
        self.plan = None
        sep = float(np.hypot(*(e - p)))
        side = math.copysign(1.0, wrap(angle_of(e - p) - angle_of(p)))
        phi = max(0.0, _theta(p, e) - math.asin(min(1.0, self.r / sep)))
        self.dash = unit(angle_of(p) + side * (math.pi / 2 + phi))

    # -- move ------------------------------------------------------------------------
    def move(self, p, e):
        p, e = np.asarray(p, float), np.asarray(e, float)
        if self.phase == "flee":
            away = e - p
            n = float(np.hypot(*away))
            nxt = e + away / n if n > 1e-12 else e + unit(angle_of(e) if np.hypot(*e) else 0.0)
            if float(np.hypot(*nxt)) >= self.home or float(np.hypot(*nxt)) <= float(np.hypot(*e)):
                self.phase = "phase1"
            return nxt
        if self.plan is not None and self.phase in ("phase1", "phase2"):
            target = self.plan.evader[self.plan.k]
            self.plan.k += 1
            if self.plan.done():
                self.plan = None
            return target
        if self.phase == "phase3":
            if float(np.dot(self.dash, e)) >= 0.0:  # nearest the centre along the dash
                self.phase, self.dash = "phase1", None
                self.resets += 1
                return e
            return e + self.dash
        return e  # wait, or Phase 2 waiting


class FleeingEvader:
    """Steps straight away from the pursuer (sliding along the wall), with the constant
    bearing offset ``bias * alpha`` (bias in [-1, 1])."""

    phase = "flee"
    arena = math.inf

    def __init__(self, alpha: float, bias: float = 1.0, start_radius: float = 0.9):
        self.alpha, self.bias, self.start_radius = alpha, bias, start_radius

    def start(self, p, arena_radius):
        self.arena = arena_radius
        return np.array([-self.start_radius * arena_radius, 0.0])

    def bearing(self, p, e, pursuer) -> float:
        return angle_of(np.asarray(e) - p) + self.bias * self.alpha

    def move(self, p, e):
        e = np.asarray(e, float)
        away = e - p
        n = float(np.hypot(*away))
        step = away / n if n > 1e-12 else np.array([1.0, 0.0])
        R = float(np.hypot(*e))
        if R > 1e-9 and float(np.hypot(*(e + step))) > self.arena:  # at the wall: slide along it
            t = np.array([-e[1], e[0]]) / R
            step = t if float(np.dot(t, step)) >= 0 else -t
        return e + step


class RandomEvader:
    """Random unit steps and random offsets in [-alpha, alpha] (a seeded numpy Generator)."""

    phase = "random"

    def __init__(self, alpha: float, rng: np.random.Generator):
        self.alpha, self.rng = alpha, rng

    def start(self, p, arena_radius):
        a = self.rng.uniform(0, 2 * math.pi)
        return unit(a) * self.rng.uniform(0.5, 1.0) * arena_radius

    def bearing(self, p, e, pursuer) -> float:
        return angle_of(np.asarray(e) - p) + self.rng.uniform(-self.alpha, self.alpha)

    def move(self, p, e):
        return np.asarray(e) + unit(self.rng.uniform(0, 2 * math.pi))


def play_lion_man(arena_radius: float, alpha: float, r: float, evader, horizon: int, pursuer=None) -> Game:
    """A lion-and-man game: the 11.1.2 pursuer (default) starts at the centre."""
    from .covering import CoveringPursuer

    pursuer = CoveringPursuer(alpha, r, arena_radius) if pursuer is None else pursuer
    return play(pursuer, evader, horizon, alpha, arena_radius, r)

"""The pursuer of thesis 11.1.2 (lion and man with uncertain bearings): coverage and
progress (Definitions 3-5, Lemma 11.3, Theorem 11.3).

The covered region Omega(p) (Definition 3), for the pursuer at p != c with capture
radius r, in the frame with X along c -> p: the points x with |x| > |p|, |x - p| > r and
|angle(x) - angle(p)| <= atan(r / |p|). Inside that cone the arc |x| = |p| lies within
the capture disc, so the boundary of Omega(p) is the far half of the capture circle
(from the anchor points u(p), v(p) = p +- r perp) and the two cone rays beyond u and v;
``omega_distance`` is the exact distance to that closed set.

Each turn (Definition 5) the evader, known to be in Omega(p), steps (the region dilated
by 1, E'), then the bearing b limits it to the cone b +- alpha from p: F = E' ∩ cone ∩
arena. ``feasible_extremes`` returns the smallest and largest angle about c (relative to
c -> p) over F, from rays sampled in the cone (the cone's edges exactly, then refined
around the extreme rays). The move (Lemma 11.3), with a the extreme of larger |angle| on
side s and b the other:

* Case I   angle(a) <= atan(r / (|p| + 1)): one step straight out (beta = 0);
* Case IIa b on a's side of c -> p: one step sideways toward a (beta = pi/2);
* Case IIb otherwise: the beta in (0, pi/2] that puts u(p') on the line c -> a.

Every move has |p'|^2 >= |p|^2 + 1 (progress). The pursuer first walks to the centre;
from the centre (Omega(c) is the evader's half plane) it steps along the bearing, which
covers every uncaptured evader when alpha <= pi/4 < atan(r) for r >= sqrt(2). Moves are
kept inside the arena; at the wall no further progress is possible and Theorem 11.3 has
the evader inside the capture radius.
"""

from __future__ import annotations

import math

import numpy as np

from .game import angle_of, clamp_step, unit


def _frame(p):
    P = float(np.hypot(*p))
    ux = np.asarray(p, float) / P
    return P, ux, np.array([-ux[1], ux[0]])


def _ray_distance(X, Y, ax, ay, dx, dy):
    t = np.maximum(0.0, (X - ax) * dx + (Y - ay) * dy)
    return np.hypot(X - ax - t * dx, Y - ay - t * dy)


def omega_distance(x, p, r: float) -> np.ndarray:
    """Distance from the points ``x`` (N x 2) to the covered region Omega(p) (0 inside)."""
    P, ux, uy = _frame(p)
    x = np.atleast_2d(np.asarray(x, float))
    X, Y = x @ ux, x @ uy
    th_s = math.atan2(r, P)
    dp = np.hypot(X - P, Y)
    inside = (np.abs(np.arctan2(Y, X)) <= th_s) & (dp >= r) & (np.hypot(X, Y) >= P)
    c, s = math.cos(th_s), math.sin(th_s)
    ray = np.minimum(_ray_distance(X, Y, P, r, c, s), _ray_distance(X, Y, P, -r, c, -s))
    far = (X - P) >= 0.0
    to_anchor = np.minimum(np.hypot(X - P, Y - r), np.hypot(X - P, Y + r))
    arc = np.where(far, np.abs(dp - r), to_anchor)
    return np.where(inside, 0.0, np.minimum(ray, arc))


def covers(p, e, r: float) -> bool:
    """Whether the evader at ``e`` is in Omega(p) (Definition 3)."""
    return bool(float(np.hypot(*p))) and float(omega_distance(np.asarray(e)[None], p, r)[0]) == 0.0


def _ranges(p, r: float, arena_radius: float) -> np.ndarray:
    reach = float(np.hypot(*p)) + (arena_radius if math.isfinite(arena_radius) else 4 * r + 100.0) + 1.0
    near = np.linspace(0.0, min(reach, r + 3.0), 64)
    if reach <= r + 3.0:
        return near
    n = min(1000, math.ceil(math.log(reach / (r + 3.0)) / math.log(1.02)) + 1)
    return np.concatenate([near, np.geomspace(r + 3.0, reach, n)[1:]])


def _feasible(x, p, r: float, arena_radius: float) -> np.ndarray:
    ok = omega_distance(x, p, r) <= 1.0
    if math.isfinite(arena_radius):
        ok &= np.hypot(x[..., 0], x[..., 1]) <= arena_radius
    return ok


def _ray_angles(p, phis, rho, r: float, arena_radius: float, ux, uy):
    """Per ray from p: the angles about c (relative to c -> p) of its first and last
    feasible points, each located by bisection between the sampled ranges ``rho`` (the
    angle about c is monotone along a ray, so these are the ray's extremes)."""
    p = np.asarray(p, float)
    d = np.stack([np.cos(phis), np.sin(phis)], axis=1)
    x = p[None, None, :] + rho[None, :, None] * d[:, None, :]
    ok = _feasible(x.reshape(-1, 2), p, r, arena_radius).reshape(len(phis), len(rho))
    any_ok = ok.any(axis=1)
    first = np.argmax(ok, axis=1)
    last = len(rho) - 1 - np.argmax(ok[:, ::-1], axis=1)

    # bisection of both ends at once: feasible at rho[idx], infeasible at rho[idx + toward]
    idx = np.concatenate([first, last])
    nb = np.clip(idx + np.concatenate([-np.ones_like(first), np.ones_like(last)]), 0, len(rho) - 1)
    dd = np.concatenate([d, d])
    good, bad = rho[idx].copy(), rho[nb].copy()
    edge = nb == idx
    for _ in range(24):
        mid = 0.5 * (good + bad)
        m = _feasible(p[None, :] + mid[:, None] * dd, p, r, arena_radius) & ~edge
        good = np.where(m, mid, good)
        bad = np.where(m | edge, bad, mid)
    pts = p[None, :] + good[:, None] * dd
    th = np.arctan2(pts @ uy, pts @ ux)
    t_first, t_last = th[: len(phis)], th[len(phis):]
    lo = np.where(any_ok, np.minimum(t_first, t_last), np.nan)
    hi = np.where(any_ok, np.maximum(t_first, t_last), np.nan)
    return lo, hi


def feasible_extremes(p, b: float, alpha: float, r: float, arena_radius: float,
                      n_rays: int = 33, n_fine: int = 17):
    """(min, max) angle about c, relative to c -> p (rad), over the feasible region F of
    Definition 5, or None when no sampled point is feasible."""
    P, ux, uy = _frame(p)
    rho = _ranges(p, r, arena_radius)
    phis = b + np.linspace(-alpha, alpha, n_rays)
    lo, hi = _ray_angles(p, phis, rho, r, arena_radius, ux, uy)
    if np.all(np.isnan(lo)):
        return None
    step = 2 * alpha / (n_rays - 1)
    k_hi, k_lo = int(np.nanargmax(hi)), int(np.nanargmin(lo))
    out_lo, out_hi = float(lo[k_lo]), float(hi[k_hi])
    for k, is_max in ((k_hi, True), (k_lo, False)):
        fine = np.clip(phis[k] + np.linspace(-step, step, n_fine), b - alpha, b + alpha)
        flo, fhi = _ray_angles(p, fine, rho, r, arena_radius, ux, uy)
        if not np.all(np.isnan(flo)):
            if is_max:
                out_hi = max(out_hi, float(np.nanmax(fhi)))
            else:
                out_lo = min(out_lo, float(np.nanmin(flo)))
    return out_lo, out_hi


def lemma_11_3_beta(P: float, r: float, ta: float, tb: float) -> float:
    """The step's angle beta from c -> p (toward a's side) of Lemma 11.3, for the pursuer
    at radius P, the feasible region's extremes ta >= |tb| (a's side positive)."""
    if ta <= math.atan2(r, P + 1.0):
        return 0.0  # Case I
    if tb >= 0.0:
        return math.pi / 2  # Case IIa

    def g(beta):  # angle of u(p') about c minus angle(a); increasing in beta
        rad = math.sqrt(P * P + 1.0 + 2.0 * P * math.cos(beta))
        return math.atan2(math.sin(beta), P + math.cos(beta)) + math.atan2(r, rad) - ta

    if g(math.pi / 2) <= 0.0:
        return math.pi / 2
    lo, hi = 0.0, math.pi / 2
    for _ in range(60):  # Case IIb: u(p') on the line c -> a
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(mid) < 0.0 else (lo, mid)
    return hi


class CoveringPursuer:
    """The (alpha, r) pursuer of 11.1.2 (see module): needs 0 < alpha <= pi/4 and
    r >= sqrt(2) (step <= r / sqrt(2), unit steps)."""

    name = "covering"

    def __init__(self, alpha: float, r: float, arena_radius: float):
        if not 0.0 < alpha <= math.pi / 4 + 1e-12:
            raise ValueError(f"alpha must be in (0, pi/4] (Definition 2), got {alpha}")
        if r < math.sqrt(2.0) - 1e-12:
            raise ValueError(f"capture radius must be >= sqrt(2) steps (Lemma 11.3), got {r}")
        self.alpha, self.r, self.arena_radius = alpha, r, arena_radius
        self.centred = False
        self.last_case = ""

    def clone(self):
        c = CoveringPursuer(self.alpha, self.r, self.arena_radius)
        c.centred = self.centred
        return c

    def move(self, p, b: float) -> np.ndarray:
        p = np.asarray(p, float)
        P = float(np.hypot(*p))
        if not self.centred and P < 1e-12:
            self.centred = True  # started at the centre
        if not self.centred:
            if P <= 1.0:
                self.centred = True
                self.last_case = "centre"
                return np.zeros(2)
            self.last_case = "to-centre"
            return p - p / P
        if P < 1e-12:
            self.last_case = "from-centre"
            return clamp_step(p, unit(b), self.arena_radius)
        ext = feasible_extremes(p, b, self.alpha, self.r, self.arena_radius)
        if ext is None:
            beta, s = 0.0, 1.0
        else:
            lo, hi = ext
            s, ta, tb = (1.0, hi, lo) if hi >= -lo else (-1.0, -lo, -hi)
            beta = lemma_11_3_beta(P, self.r, ta, tb)
        self.last_case = "I" if beta == 0.0 else ("IIa" if beta == math.pi / 2 else "IIb")
        return clamp_step(p, p + unit(angle_of(p) + s * beta), self.arena_radius)

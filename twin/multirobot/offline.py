"""Optimal offline measurement plans for a known target (thesis chapter 6).

Problem 1 (3.3): n robots start at ``s0``; robot u visits measurement locations and takes
N_{u,i} bearings (each of time ``t_m_s``, Gaussian noise ``sigma_rad``) at each, so that
the Fisher information of all bearings at the true target x* meets Eq 3.24,
lambda_min F(S, x*) >= lambda_d, at the least cost max_u (N_u t_m + len(S_u) / v)
(Eq 3.23). Units: metres, seconds, radians, lambda in 1/m^2 (lambda_d = 1 / sigma_d^2:
the thesis' 5 m request is 1/25).

Solvers (each returns an ``OfflinePlan`` with the locations, counts, cost and the
lambda_min of Eq 3.24 at the returned counts):

* ``one_robot``: Algorithm 6.1. Lemma 6.2/6.3: two locations, the first at range r1 on
  the line s0 -> x*, the second on the curve of Eq 6.10/6.11 closest to the first; the
  counts N1, N2 are enumerated (N1 + N2 <= d(s0, x*) / (v t_m) + 2) and (r1, alpha2)
  minimize Eq 6.12 for each.
* ``two_robots``: Algorithm 6.2. Lemma 6.4/6.5: one location per robot, mirrored about
  the line s0 -> x*, on the circle of radius r_lambda = 1/2 sqrt(2N / (lambda_d sigma^2))
  tangent to that line at x* (Eq 6.19), the closest point of it to s0; N enumerated
  with the cost of Eq 6.20.
* ``n_robots``: Theorem 6.1. n = 2k robots: ``two_robots`` with sigma' = sigma / sqrt(k),
  k robots on each of the two paths.
* ``communication_constrained``: Algorithm 6.3 (any n = 2k, by Theorem 6.1): the
  symmetric pair may be placed anywhere in the feasible set, paying for the rendezvous
  after measuring (each robot drives max(y - r_c / 2, 0) towards the other, y its
  distance from the line s0 -> x*) in the cost of Eq 6.21.

Reconstructions of the converted thesis (the printed text is garbled or inconsistent
with its own derivation; each was re-derived from Eq 6.1-6.8):

* Eq 6.11 prints the denominator ``N1 lambda_d - lambda_d^2 sigma^4 r1^2``; solving Eq
  6.10 for r2^2 gives ``lambda_d sigma^2 (N1 - lambda_d sigma^2 r1^2)`` (the printed form
  is dimensionally wrong unless sigma = 1, as in Figure 6.3). With a1 = N1 / (r1 sigma)^2
  it is r2^2 = N2 / (lambda_d sigma^2) (sin^2 alpha2 - lambda_d / a1) / (1 - lambda_d / a1),
  feasible for sin^2 alpha2 > lambda_d / a1 and a1 > lambda_d (both eigenvalues of
  Eq 6.8 at least lambda_d need both a1 and a2 above lambda_d).
* Eq 6.12 charges d(s0, x*) - r1 for reaching the first location; here |d(s0, x*) - r1|
  (a start closer than r1 drives out), and every distance is divided by the speed v (the
  thesis assumes unit speed).
* Eq 6.19 only bounds the eigenvalue of Eq 6.2 (sin^2); the one of Eq 6.3 (cos^2) needs
  |alpha| <= 45 deg (Figure 6.6 (b)). The closest point of the tangent circle to a start
  on the line always satisfies it (its alpha is below 45 deg for every d(s0, x*) > 0),
  so Eq 6.20 is exact; the solvers check Eq 3.24 on the returned plan anyway.
* Eq 6.21 prints ``min(r sin alpha - r_c / 2, 0)``, which would pay the robots for being
  apart; the rendezvous a robot must drive is max(r sin alpha - r_c / 2, 0). Algorithm
  6.3's last lines place the robots on a circle of radius r_lambda about the target,
  which is not the circle of Eq 6.19; here the pair is placed in the feasible set of
  Eq 6.19 and 6.3 (the lens between the two tangent circles) where the cost of Eq 6.21
  is least: the cost is convex there, so its minimum is on the lens' boundary arc facing
  s0 or on the line y = r_c / 2, and both are searched.
* N_max: the thesis' d(s0, x*) / t_m + 2, with the speed: ceil(d / (v t_m)) + 2 (one
  measurement at the nearest tangent point costs at most d / v + t_m, so no optimum
  takes more). The two-robot enumeration skips every N whose Eq 6.20 cost (a lower
  bound of Eq 6.21's: the same lens, plus a rendezvous) is above the best found, and
  stops once that bound rises past it (Eq 6.20 is convex in N, section 6.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from twin.estimation.fisher import fisher_information

Point = tuple[float, float]

#: Relative slack on Eq 3.24 for floating point (the plans sit on its boundary).
EIG_RTOL = 1e-7
#: Most measurements a plan may take (N_max grows as d / (v t_m)).
MAX_COUNT = 10_000
#: Zoomed grid rounds of Algorithm 6.1's search over (r1, alpha2): each narrows the cell 5-fold.
_ZOOM_ROUNDS = 9


@dataclass
class OfflinePlan:
    """One offline plan: per robot its locations (world m) and bearings at each, in
    visiting order; ``rendezvous_xy_m`` per robot (Algorithm 6.3; else the last location);
    ``cost_s`` is Eq 3.23 (the slowest robot), ``min_eig`` lambda_min of Eq 3.24 at the
    target with the returned counts."""

    algorithm: str
    start_xy_m: Point
    target_xy_m: Point
    locations: list[list[Point]]
    counts: list[list[int]]
    rendezvous_xy_m: list[Point]
    robot_cost_s: list[float]
    path_m: list[float]
    sigma_rad: float
    lambda_d: float
    t_m_s: float
    speed_mps: float
    comm_range_m: float = math.inf
    min_eig: float = 0.0
    notes: list[str] = field(default_factory=list)

    @property
    def cost_s(self) -> float:
        return max(self.robot_cost_s)

    @property
    def n_measurements(self) -> int:
        return sum(sum(c) for c in self.counts)

    @property
    def meets(self) -> bool:
        """Eq 3.24 holds at the returned counts."""
        return self.min_eig >= self.lambda_d * (1.0 - EIG_RTOL)

    def min_eig_with(self, counts: list[list[int]]) -> float:
        """lambda_min of Eq 3.24 for these locations with other ``counts`` (per robot,
        per location)."""
        return min_eig_at(self.locations, counts, self.target_xy_m, self.sigma_rad)

    def as_dict(self) -> dict:
        return {"algorithm": self.algorithm, "start_xy_m": list(self.start_xy_m),
                "target_xy_m": list(self.target_xy_m),
                "locations_xy_m": [[list(p) for p in locs] for locs in self.locations],
                "counts": [list(c) for c in self.counts],
                "rendezvous_xy_m": [list(p) for p in self.rendezvous_xy_m],
                "cost_s": self.cost_s, "robot_cost_s": list(self.robot_cost_s), "path_m": list(self.path_m),
                "sigma_rad": self.sigma_rad, "lambda_d": self.lambda_d, "t_m_s": self.t_m_s,
                "speed_mps": self.speed_mps,
                "comm_range_m": None if math.isinf(self.comm_range_m) else self.comm_range_m,
                "min_eig": self.min_eig, "meets_eq_3_24": self.meets, "notes": list(self.notes)}


def min_eig_at(locations, counts, target_xy_m, sigma_rad) -> float:
    """lambda_min of the Fisher information of ``counts[u][i]`` bearings from
    ``locations[u][i]`` at ``target_xy_m`` (Eq 3.16, 3.24), 1/m^2."""
    pts, w = [], []
    for locs, cs in zip(locations, counts):
        for p, c in zip(locs, cs):
            if c > 0:
                pts.append(p)
                w.append(c)
    if not pts:
        return 0.0
    sig = sigma_rad / np.sqrt(np.asarray(w, dtype=float))  # c bearings at one spot: c times the information
    F = fisher_information(np.asarray(pts, dtype=float), target_xy_m, sig)
    return float(np.linalg.eigvalsh(F)[0])


def _check(sigma_rad, lambda_d, t_m_s, speed_mps) -> None:
    for name, v in (("sigma_rad", sigma_rad), ("lambda_d", lambda_d), ("t_m_s", t_m_s), ("speed_mps", speed_mps)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite (got {v!r})")


class _Frame:
    """The target-local frame: x* at the origin, the x axis towards s0 (Lemma 6.3)."""

    def __init__(self, s0, target):
        self.s0 = (float(s0[0]), float(s0[1]))
        self.x = (float(target[0]), float(target[1]))
        dx, dy = self.s0[0] - self.x[0], self.s0[1] - self.x[1]
        self.d = math.hypot(dx, dy)
        self.u = (dx / self.d, dy / self.d) if self.d > 0 else (1.0, 0.0)

    def world(self, px: float, py: float) -> Point:
        ux, uy = self.u
        return (self.x[0] + px * ux - py * uy, self.x[1] + px * uy + py * ux)


def _n_max(d_m: float, t_m_s: float, speed_mps: float) -> int:
    n = int(math.ceil(d_m / (speed_mps * t_m_s))) + 2
    if n > MAX_COUNT:
        raise ValueError(f"d(s0, x*) / (v t_m) = {d_m / (speed_mps * t_m_s):.0f}: more than {MAX_COUNT} "
                         "measurements to enumerate (raise t_m or lower the range)")
    return n


# -- Algorithm 6.1 ----------------------------------------------------------------------

def _second_range2(alpha, q, n2, lam_s2):
    """r2^2 on the Eq 6.10/6.11 curve (reconstructed, module docstring); q = lambda_d / a1."""
    s2 = np.sin(alpha) ** 2
    return n2 / lam_s2 * (s2 - q) / (1.0 - q)


def _one_robot_cell(d, n1, n2, lam, sigma, t_m, v):
    """Least Eq 6.12 cost for counts (n1, n2): (cost_s, r1, alpha2, r2) or None."""
    lam_s2 = lam * sigma * sigma
    r1_max = math.sqrt(n1 / lam_s2)  # a1 > lambda_d

    def geometry(r1, t):
        q = lam_s2 * r1 * r1 / n1
        a0 = math.asin(min(math.sqrt(q), 1.0))
        alpha = a0 + t * (0.5 * math.pi - a0)
        r2 = math.sqrt(max(float(_second_range2(alpha, q, n2, lam_s2)), 0.0))
        return alpha, r2

    def cost(r1, t):  # Eq 6.12 on arrays of (r1, t)
        q = lam_s2 * r1 * r1 / n1
        a0 = np.arcsin(np.sqrt(np.minimum(q, 1.0)))
        alpha = a0 + t * (0.5 * np.pi - a0)
        r2 = np.sqrt(np.maximum(_second_range2(alpha, q, n2, lam_s2), 0.0))
        hop = np.sqrt(np.maximum(r2 * r2 + r1 * r1 - 2.0 * r1 * r2 * np.cos(alpha), 0.0))
        return t_m * (n1 + n2) + (np.abs(d - r1) + hop) / v

    # a grid over (r1, t), then zoomed grids about the best cell (vectorized: a scipy
    # optimizer's per-call overhead is most of the budget of a 10 ms solve)
    lo, hi = np.array([1e-6 * r1_max, 1e-9]), np.array([(1 - 1e-9) * r1_max, 1.0])
    centre, half = None, None
    for rnd in range(_ZOOM_ROUNDS):
        if centre is None:
            g0, g1 = np.linspace(lo[0], hi[0], 41), np.linspace(lo[1], hi[1], 41)
        else:
            a, b = np.maximum(centre - half, lo), np.minimum(centre + half, hi)
            g0, g1 = np.linspace(a[0], b[0], 11), np.linspace(a[1], b[1], 11)
        c = cost(g0[:, None], g1[None, :])
        i, j = np.unravel_index(int(np.argmin(c)), c.shape)
        centre = np.array([g0[i], g1[j]])
        half = np.array([g0[1] - g0[0], g1[1] - g1[0]])
    r1, t = float(centre[0]), float(centre[1])
    alpha, r2 = geometry(r1, t)
    return float(c[i, j]), r1, alpha, r2


def one_robot(s0_xy_m, target_xy_m, *, sigma_rad: float, lambda_d: float, t_m_s: float,
              speed_mps: float = 1.0) -> OfflinePlan:
    """Algorithm 6.1: the optimal one-robot plan (two locations, Lemmas 6.2-6.3).

    Enumerates the counts N1, N2 >= 1 with N1 + N2 <= N_max in order of the lower bound
    t_m (N1 + N2) + max(d - sqrt(N1 / (lambda_d sigma^2)), 0) / v (the first location
    must lie within that range) and, for each, minimizes Eq 6.12 over r1 and alpha2 (a
    grid zoomed about its best cell: in place of the finite-difference descent of
    Algorithm 6.1, which needs a start and step size and is no faster)."""
    _check(sigma_rad, lambda_d, t_m_s, speed_mps)
    fr = _Frame(s0_xy_m, target_xy_m)
    d, lam, sig, tm, v = fr.d, lambda_d, sigma_rad, t_m_s, speed_mps
    n_max = _n_max(d, tm, v)
    cells = [(tm * (a + b) + max(d - math.sqrt(a / (lam * sig * sig)), 0.0) / v, a, b)
             for a in range(1, n_max) for b in range(1, n_max - a + 1)]
    cells.sort()
    best = None
    for lb, n1, n2 in cells:
        if best is not None and lb >= best[0]:
            break
        out = _one_robot_cell(d, n1, n2, lam, sig, tm, v)
        if best is None or out[0] < best[0]:
            best = (out[0], n1, n2) + out[1:]
    cost, n1, n2, r1, alpha, r2 = best
    s1 = fr.world(r1, 0.0)
    s2 = fr.world(r2 * math.cos(alpha), r2 * math.sin(alpha))
    path = abs(d - r1) + math.dist(s1, s2)
    plan = OfflinePlan("6.1", fr.s0, fr.x, [[s1, s2]], [[n1, n2]], [s2], [cost], [path], sig, lam, tm, v)
    plan.min_eig = plan.min_eig_with(plan.counts)
    return plan


# -- Algorithm 6.2, Theorem 6.1, Algorithm 6.3 -------------------------------------------

def _tangent_radius(n: int, lam: float, sigma: float) -> float:
    """r_lambda = 1/2 sqrt(2 N / (lambda_d sigma^2)) (Eq 6.19)."""
    return 0.5 * math.sqrt(2.0 * n / (lam * sigma * sigma))


def _closest_on_tangent_circle(d: float, rho: float) -> tuple[float, float]:
    """Closest point to (d, 0) of the disc of radius rho centred at (0, rho) (Eq 6.20)."""
    L = math.hypot(d, rho)
    if L <= rho:  # d = 0: the start is the target
        return 0.0, 0.0
    return rho * d / L, rho - rho * rho / L


def _constrained_point(d: float, rho: float, half_rc: float, v: float) -> tuple[float, float, float]:
    """Least |s0 - p| / v + max(p_y - r_c/2, 0) / v over the lens of Eq 6.19 and 6.3 (upper
    robot): (drive_s, px, py). Searched on the lens' arc facing s0 and on y = r_c / 2."""
    px, py = _closest_on_tangent_circle(d, rho)
    if py <= half_rc:
        return math.hypot(d - px, py) / v, px, py

    def g_arc(t):
        x, y = rho * math.cos(t), rho + rho * math.sin(t)
        return (math.hypot(d - x, y) + max(y - half_rc, 0.0)) / v

    tg = np.linspace(-0.5 * math.pi, 0.0, 65)
    xs, ys = rho * np.cos(tg), rho + rho * np.sin(tg)
    vals = (np.hypot(d - xs, ys) + np.maximum(ys - half_rc, 0.0)) / v
    k = int(np.argmin(vals))
    lo, hi = tg[max(k - 1, 0)], tg[min(k + 1, len(tg) - 1)]
    res = minimize_scalar(g_arc, bounds=(float(lo), float(hi)), method="bounded", options={"xatol": 1e-10})
    t = float(res.x) if res.fun <= vals[k] else float(tg[k])
    best = (g_arc(t), rho * math.cos(t), rho + rho * math.sin(t))
    if half_rc < rho:  # the segment of y = r_c / 2 inside the lens: no rendezvous, nearest x
        xlo = rho - math.sqrt(rho * rho - half_rc * half_rc)
        xhi = math.sqrt(2.0 * rho * half_rc - half_rc * half_rc)
        x = min(max(d, xlo), xhi)
        seg = math.hypot(d - x, half_rc) / v
        if seg < best[0]:
            best = (seg, x, half_rc)
    return best


def _pair_plan(algorithm, s0, target, sigma, lam, tm, v, k, comm_range_m) -> OfflinePlan:
    fr = _Frame(s0, target)
    d = fr.d
    sig_k = sigma / math.sqrt(k)  # Theorem 6.1
    half_rc = 0.5 * comm_range_m
    n_max = int(math.ceil(d / (v * tm))) + 2
    best = None
    prev_free = math.inf
    for n in range(1, n_max + 1):
        rho = _tangent_radius(n, lam, sig_k)
        free = n * tm + (math.hypot(d, rho) - rho) / v  # Eq 6.20: a lower bound of Eq 6.21 at this N
        if best is not None and free >= best[0]:
            if free > prev_free:
                break  # Eq 6.20 is convex in N (6.5): no larger N can do better
            prev_free = free
            continue
        prev_free = free
        drive, px, py = _constrained_point(d, rho, half_rc, v)
        c = n * tm + drive
        if best is None or c < best[0]:
            best = (c, n, px, py)
    cost, n, px, py = best
    up, down = fr.world(px, py), fr.world(px, -py)
    meet_y = min(py, half_rc)
    meet_up, meet_down = fr.world(px, meet_y), fr.world(px, -meet_y)
    locations, counts, meets, paths = [], [], [], []
    for u in range(2 * k):  # robots 0, 2, 4, ... above the line s0 -> x*, 1, 3, 5, ... below
        above = u % 2 == 0
        locations.append([up if above else down])
        counts.append([n])
        meets.append(meet_up if above else meet_down)
        paths.append(math.dist(fr.s0, up) + (py - meet_y))
    plan = OfflinePlan(algorithm, fr.s0, fr.x, locations, counts, meets, [n * tm + p / v for p in paths], paths,
                       sigma, lam, tm, v, comm_range_m)
    plan.min_eig = plan.min_eig_with(plan.counts)
    return plan


def two_robots(s0_xy_m, target_xy_m, *, sigma_rad: float, lambda_d: float, t_m_s: float,
               speed_mps: float = 1.0) -> OfflinePlan:
    """Algorithm 6.2: two robots from ``s0_xy_m``, one location each, mirrored about the
    line s0 -> x* on the tangent circles of Eq 6.19; N by enumeration of Eq 6.20."""
    _check(sigma_rad, lambda_d, t_m_s, speed_mps)
    return _pair_plan("6.2", s0_xy_m, target_xy_m, sigma_rad, lambda_d, t_m_s, speed_mps, 1, math.inf)


def n_robots(s0_xy_m, target_xy_m, n: int, *, sigma_rad: float, lambda_d: float, t_m_s: float,
             speed_mps: float = 1.0) -> OfflinePlan:
    """Theorem 6.1: n = 2k robots; Algorithm 6.2 with sigma' = sigma / sqrt(k), k robots
    at each of its two locations (even-numbered robots above the line s0 -> x*)."""
    _check(sigma_rad, lambda_d, t_m_s, speed_mps)
    if n < 2 or n % 2:
        raise ValueError(f"Theorem 6.1 needs an even number of robots (got {n})")
    return _pair_plan("theorem-6.1" if n > 2 else "6.2", s0_xy_m, target_xy_m, sigma_rad, lambda_d, t_m_s,
                      speed_mps, n // 2, math.inf)


def communication_constrained(s0_xy_m, target_xy_m, comm_range_m: float, *, sigma_rad: float, lambda_d: float,
                              t_m_s: float, speed_mps: float = 1.0, n: int = 2) -> OfflinePlan:
    """Algorithm 6.3: two robots (or n = 2k by Theorem 6.1) that can talk only within
    ``comm_range_m``: the symmetric pair placed to minimize Eq 6.21 (measuring in range
    against a rendezvous after; reconstruction in the module docstring). Each robot's
    ``rendezvous_xy_m`` is where it meets its mirror (r_c apart, or where it measured)."""
    _check(sigma_rad, lambda_d, t_m_s, speed_mps)
    if not comm_range_m > 0:
        raise ValueError(f"comm_range_m must be positive (got {comm_range_m!r})")
    if n < 2 or n % 2:
        raise ValueError(f"Algorithm 6.3 needs an even number of robots (got {n})")
    return _pair_plan("6.3", s0_xy_m, target_xy_m, sigma_rad, lambda_d, t_m_s, speed_mps, n // 2,
                      float(comm_range_m))

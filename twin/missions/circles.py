"""Sensing circles (thesis 8.2): fit a circle through loss points, and the prior it gives.

The local search assumes tag X sits at the centre of a sensing circle C_X of unknown
radius r; the points where the robot stops hearing X lie on C_X. ``fit_circle`` solves
for the centre and r:

* three or more points not on a line: algebraic least squares (Kasa: x^2 + y^2 + D x +
  E y + F = 0, linear in D, E, F), refined by Gauss-Newton on the geometric residuals
  ||p_i - c|| - r (the least-squares fit the thesis uses when four points are found,
  8.2.2 case 3; exact through three points, case 2);
* two points, or points on one line: the circle with the farthest pair as diameter
  (case 1: the path ran through the centre, so Y is halfway along X A').

``prior_from_circle`` turns a fit into the Gaussian prior of 8.4: mean = centre, the
circle as the ``n_sigma`` (3) uncertainty bound, i.e. covariance (r / 3)^2 I.

Units: metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass(frozen=True)
class CircleFit:
    """A fitted sensing circle: centre (m), radius (m), RMS geometric residual (m)."""

    center_xy_m: tuple[float, float]
    radius_m: float
    rms_m: float
    n_points: int
    method: str  # "least-squares", "diameter"


def _dedupe(p: np.ndarray, tol_m: float) -> np.ndarray:
    """The points with every later one closer than ``tol_m`` to a kept one dropped."""
    if len(p) < 2:
        return p
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    keep = np.ones(len(p), dtype=bool)
    for i in range(len(p)):
        if keep[i]:
            keep[i + 1:] &= d[i, i + 1:] > tol_m
    return p[keep]


def _diameter(p: np.ndarray, n: int) -> CircleFit:
    d = np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    c = 0.5 * (p[i] + p[j])
    r = 0.5 * float(d[i, j])
    res = np.hypot(*(p - c).T) - r
    return CircleFit((float(c[0]), float(c[1])), r, float(np.sqrt(np.mean(res**2))), n, "diameter")


def fit_circle(points: Sequence[Sequence[float]], dedupe_m: float = 0.5,
               collinear_ratio: float = 0.02, refine_iter: int = 10) -> CircleFit:
    """Circle through loss points (n, 2) m; see the module docstring.

    Points closer than ``dedupe_m`` count once. The points are "on a line" when the
    smaller singular value of the centred points is below ``collinear_ratio`` times the
    larger. Raises ValueError with fewer than two distinct points."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(p)
    q = _dedupe(p, dedupe_m)
    if len(q) < 2:
        raise ValueError(f"a circle needs two distinct points, got {len(q)}")
    if len(q) == 2:
        return _diameter(q, n)
    m = q.mean(axis=0)
    sv = np.linalg.svd(q - m, compute_uv=False)
    if sv[1] < collinear_ratio * sv[0]:
        return _diameter(q, n)
    # Kasa on all points (duplicates weigh as measured), centred for conditioning
    z = p - m
    A = np.column_stack([z[:, 0], z[:, 1], np.ones(n)])
    b = -(z[:, 0] ** 2 + z[:, 1] ** 2)
    D, E, F = np.linalg.solve(A.T @ A, A.T @ b)  # normal equations: 3 x 3, well posed here
    c = np.array([-D / 2.0, -E / 2.0])
    r = math.sqrt(max(c @ c - F, 1e-12))
    J = np.empty((n, 3))  # the Jacobian, filled in place (``np.column_stack``'s layout)
    J[:, 2] = -1.0
    for _ in range(refine_iter):  # Gauss-Newton on ||z_i - c|| - r
        diff = z - c
        dist = np.hypot(diff[:, 0], diff[:, 1])
        if (dist < 1e-9).any():
            break
        J[:, 0] = -diff[:, 0] / dist
        J[:, 1] = -diff[:, 1] / dist
        res = dist - r
        try:
            step = np.linalg.solve(J.T @ J, -(J.T @ res))
        except np.linalg.LinAlgError:
            break
        c = c + step[:2]
        r = r + step[2]
        if abs(step[0]) + abs(step[1]) + abs(step[2]) < 1e-6:
            break
    r = abs(r)
    res = np.hypot(*(z - c).T) - r
    cc = c + m
    return CircleFit((float(cc[0]), float(cc[1])), float(r), float(np.sqrt(np.mean(res**2))), n, "least-squares")


def prior_from_circle(fit: CircleFit, n_sigma: float = 3.0, min_sigma_m: float = 0.0,
                      inflate_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian prior (mean (2,) m, covariance (2, 2) m^2) from a sensing circle (8.4):
    the circle, grown by ``inflate_m``, is the ``n_sigma`` bound, so sigma =
    max((r + inflate) / n_sigma, min_sigma_m) in every direction."""
    if n_sigma <= 0:
        raise ValueError("n_sigma must be positive")
    sigma = max((fit.radius_m + inflate_m) / n_sigma, min_sigma_m)
    return np.array(fit.center_xy_m, dtype=float), sigma * sigma * np.eye(2)


def _disc_nll(P, heard, sgn, c0: float, c1: float, r: float, width_m: float, p_out: float, dp: float):
    """Negative log-likelihood of the heard / not heard dwells ``P`` (n, 2) m under the soft
    disc (centre (c0, c1), radius r, m), its gradient (3,) and Hessian (3, 3) in (c0, c1, r).
    ``sgn``: -1 where ``heard``, else 1.
    With t_i = |P_i - c| - r: d nll / dc = sum G_i n_i, d nll / dr = -sum G_i, and the Hessian
    sum K_i [n_i; -1][n_i; -1]' + G_i (I - n_i n_i') / |P_i - c| on the centre block."""
    dx, dy = c0 - P[:, 0], c1 - P[:, 1]
    d = np.maximum(np.hypot(dx, dy), 1e-9)
    s = 1.0 / (1.0 + np.exp(np.minimum(np.maximum((d - r) / width_m, -50.0), 50.0)))  # np.clip, faster
    p = p_out + dp * s
    q = np.where(heard, p, 1.0 - p)  # the probability of what happened
    dpt = -dp * s * (1.0 - s) / width_m  # dp/dt
    G = sgn * dpt / q
    K = G * G - sgn * (dpt * (1.0 - 2.0 * s) / width_m) / q
    nx, ny = dx / d, dy / d
    Gd = G / d
    Kx, Ky = K * nx, K * ny
    hxy = float(np.dot(Kx - Gd * nx, ny))
    hx2, hy2 = -float(Kx.sum()), -float(Ky.sum())  # (the sums np.sum takes)
    H = np.array([[float(np.dot(Kx, nx) + np.dot(Gd, ny * ny)), hxy, hx2],
                  [hxy, float(np.dot(Ky, ny) + np.dot(Gd, nx * nx)), hy2],
                  [hx2, hy2, float(K.sum())]])
    return -float(np.log(q).sum()), np.array([np.dot(G, nx), np.dot(G, ny), -G.sum()]), H


def fit_disc_detections(hits_xy, misses_xy, init: CircleFit | None = None, width_m: float = 8.0,
                        p_in: float = 0.97, p_out: float = 0.01, min_radius_m: float = 1.0,
                        max_iter: int = 100) -> CircleFit | None:
    """Sensing disc from every dwell of the search paths, not only the loss points.

    Maximum likelihood of heard / not heard at each dwell position under a soft disc:
    P(heard at distance d from the centre c) = p_out + (p_in - p_out) / (1 + exp((d - R) /
    width_m)), over (c, R). A fuzzy range edge (fading, shadowing, a pulse lost now and
    then) moves a loss point by tens of metres but the fit only a little: every sample
    counts. Starts from ``init`` (the loss-point circle) or from the hits' centroid;
    Newton steps on the analytic Hessian (``_disc_nll``; shifted to positive definite
    where it is not), at most a quarter of the radius long and halved until they lower
    the cost, until the gradient is below 1e-6 per radius (the optimum scipy's BFGS found
    before, to a micrometre, 3x faster and without importing scipy.optimize). ``rms_m``
    of the result holds the final negative log-likelihood. Returns None without hits."""
    H = np.asarray(hits_xy, dtype=float).reshape(-1, 2)
    M = np.asarray(misses_xy, dtype=float).reshape(-1, 2)
    if len(H) == 0:
        return None
    P = np.vstack([H, M])
    heard = np.arange(len(P)) < len(H)
    if init is not None:
        x = np.array([init.center_xy_m[0], init.center_xy_m[1], max(init.radius_m, min_radius_m)])
    else:
        c = H.mean(axis=0)
        x = np.array([c[0], c[1], max(float(np.max(np.hypot(*(H - c).T))), min_radius_m)])
    scale = max(float(x[2]), 10.0)
    args = (width_m, p_out, p_in - p_out)
    sgn = np.where(heard, -1.0, 1.0)
    eye = np.eye(3)
    f, g, Hm = _disc_nll(P, heard, sgn, *x, *args)
    for _ in range(max_iter):
        if float(np.max(np.abs(g))) * scale <= 1e-6:
            break
        lo, top = np.linalg.eigvalsh(Hm)[[0, -1]]  # shifted to positive definite where it is not
        step = np.linalg.solve(Hm + max(0.0, 1e-6 * abs(top) - lo) * eye, -g)
        step *= min(1.0, 0.25 * scale / max(float(np.sqrt(step @ step)), 1e-300))
        for _ in range(40):  # halved until it lowers the cost
            fn, gn, Hn = _disc_nll(P, heard, sgn, *(x + step), *args)
            if fn <= f:
                break
            step *= 0.5
        else:
            break  # no step lowers the cost: a minimum to rounding
        x, f, g, Hm = x + step, fn, gn, Hn
    cx, cy, r = x
    r = max(abs(float(r)), min_radius_m)
    return CircleFit((float(cx), float(cy)), r, float(f), len(P), "detections")

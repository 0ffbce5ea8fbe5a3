"""The uncertainty of localizing a target from two bearings (thesis 9.1.1).

``U_sigma(s1, s2, w) = d(s1, w) d(s2, w) / |sin(angle s1 w s2)| * pi sigma^2`` (Eq 9.4):
the area (m^2) of the 1-sigma error ellipse, pi / sqrt(det I), of the Fisher information
of two bearings of standard deviation ``sigma`` (rad) taken at ``s1`` and ``s2`` of a
target at ``w`` (Eq 9.2-9.3). ``U_sigma(S, w)`` is the best pair of a set ``S``.
Positions are metres; every function takes arrays and broadcasts.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree


def pair_uncertainty(s1, s2, w, sigma_rad: float) -> np.ndarray:
    """Eq 9.4 for arrays of points (..., 2); ``inf`` where the two bearings are parallel
    (or a sensor sits on the target)."""
    a = np.asarray(s1, dtype=float) - np.asarray(w, dtype=float)
    b = np.asarray(s2, dtype=float) - np.asarray(w, dtype=float)
    # d1 d2 / |sin| = d1 d2 / (|a x b| / (d1 d2)) = (d1 d2)^2 / |a x b|
    d1d2_sq = np.einsum("...i,...i->...", a, a) * np.einsum("...i,...i->...", b, b)
    cross = np.abs(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(cross > 0.0, d1d2_sq / cross, np.inf) * math.pi * sigma_rad**2
    return u


def set_uncertainty(sensors, points, sigma_rad: float, nearest: int = 9) -> np.ndarray:
    """``U_sigma(S, w)`` = the smallest Eq 9.4 over pairs of ``sensors`` (n, 2), for each
    of ``points`` (m, 2). Only each point's ``nearest`` sensors are paired: a pair's
    uncertainty grows with the product of its distances, so far sensors never win where
    near ones are well spread (the covering of Algorithm 9.1 puts three within 2R + R')."""
    sensors = np.asarray(sensors, dtype=float).reshape(-1, 2)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(sensors) < 2:
        return np.full(len(points), np.inf)
    k = min(nearest, len(sensors))
    _, idx = cKDTree(sensors).query(points, k=k)
    idx = np.asarray(idx).reshape(len(points), k)
    i, j = np.triu_indices(k, 1)
    u = pair_uncertainty(sensors[idx[:, i]], sensors[idx[:, j]], points[:, None, :], sigma_rad)
    return u.min(axis=1)


def covering_radius_m(u_star_m2: float, sigma_rad: float) -> float:
    """``R = sqrt(U* / (pi sigma^2))`` of Algorithm 9.1, m."""
    return math.sqrt(u_star_m2 / (math.pi * sigma_rad**2))


__all__ = ["covering_radius_m", "pair_uncertainty", "set_uncertainty"]

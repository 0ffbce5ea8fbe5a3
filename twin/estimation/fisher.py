"""Fisher information, CRLB, error ellipses and NEES (thesis Eq 3.12, 3.15-3.22, 9.4).

Information matrices are in 1/m^2, covariances in m^2, angles in radians (math
convention), positions in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .measurement import MIN_RANGE2_M2


def fisher_information(sensors_xy_m, target_xy_m, sigma_rad) -> np.ndarray:
    """FIM of bearings from ``sensors_xy_m`` (N, 2) of a target at ``target_xy_m``:
    F = sum_i H_i^T H_i / sigma_i^2 (Eq 3.16-3.19).  ``sigma_rad`` scalar or (N,).
    Zero sensors give the zero matrix."""
    S = np.asarray(sensors_xy_m, dtype=float).reshape(-1, 2)
    x = np.asarray(target_xy_m, dtype=float).reshape(2)
    dx = x[0] - S[:, 0]
    dy = x[1] - S[:, 1]
    r2 = np.maximum(dx * dx + dy * dy, MIN_RANGE2_M2)
    w = 1.0 / np.broadcast_to(np.asarray(sigma_rad, dtype=float), dx.shape) ** 2
    h0 = -dy / r2
    h1 = dx / r2
    f00 = float(np.dot(w, h0 * h0))
    f01 = float(np.dot(w, h0 * h1))
    f11 = float(np.dot(w, h1 * h1))
    return np.array([[f00, f01], [f01, f11]])


def fisher_information_polar(r_m, alpha_rad, sigma_rad) -> np.ndarray:
    """FIM from sensors at ranges ``r_m`` and angles ``alpha_rad`` in the target-centred
    polar frame (Eq 3.20): sum 1/(r^2 sigma^2) [[sin^2, -sin cos], [-sin cos, cos^2]]."""
    r = np.atleast_1d(np.asarray(r_m, dtype=float))
    a = np.atleast_1d(np.asarray(alpha_rad, dtype=float))
    w = 1.0 / (np.maximum(r * r, MIN_RANGE2_M2)
               * np.broadcast_to(np.asarray(sigma_rad, dtype=float), r.shape) ** 2)
    s, c = np.sin(a), np.cos(a)
    f00 = float(np.dot(w, s * s))
    f01 = float(-np.dot(w, s * c))
    f11 = float(np.dot(w, c * c))
    return np.array([[f00, f01], [f01, f11]])


def information_update(info, sensor_xy_m, at_xy_m, sigma_rad) -> np.ndarray:
    """Extended information filter step (Eq 3.12): info + H^T H / sigma^2 with H the
    bearing Jacobian from ``sensor_xy_m`` linearized at ``at_xy_m``."""
    return np.asarray(info, dtype=float) + fisher_information(
        np.asarray(sensor_xy_m, dtype=float).reshape(1, 2), at_xy_m, sigma_rad)


def sym2_eig(M) -> tuple[float, float, float]:
    """Closed-form eigenvalues of a symmetric 2x2 matrix: (lam_max, lam_min,
    theta_rad), theta the direction of the lam_max eigenvector (CCW from +x,
    in [-pi/2, pi/2])."""
    a, b, c = float(M[0, 0]), 0.5 * (float(M[0, 1]) + float(M[1, 0])), float(M[1, 1])
    half_tr = 0.5 * (a + c)
    d = math.hypot(0.5 * (a - c), b)
    return half_tr + d, half_tr - d, 0.5 * math.atan2(2.0 * b, a - c)


def min_eig(M) -> float:
    """Smallest eigenvalue of a symmetric 2x2 matrix (closed form)."""
    return sym2_eig(M)[1]


def min_eig_information(sensors_xy_m, target_xy_m, sigma_rad) -> float:
    """Minimum eigenvalue of the FIM, underline-lambda F(S, x*) (Eq 3.22), 1/m^2:
    the information constraint of the active-localization problem (Eq 3.24)."""
    return min_eig(fisher_information(sensors_xy_m, target_xy_m, sigma_rad))


def crlb(sensors_xy_m, target_xy_m, sigma_rad, rank_rtol: float = 1e-9) -> np.ndarray:
    """Cramer-Rao lower bound C = F^-1 (Eq 3.17-3.19), m^2.

    If F is rank-deficient (smallest eigenvalue <= ``rank_rtol`` times the largest),
    no unbiased estimator has finite variance: the result is then a matrix of +inf.
    """
    F = fisher_information(sensors_xy_m, target_xy_m, sigma_rad)
    lmax, lmin, _ = sym2_eig(F)
    if not (lmax > 0.0 and lmin > rank_rtol * lmax):
        return np.full((2, 2), math.inf)
    det = F[0, 0] * F[1, 1] - F[0, 1] ** 2
    return np.array([[F[1, 1], -F[0, 1]], [-F[0, 1], F[0, 0]]]) / det


def confidence_scale(probability: float, dof: int = 2) -> float:
    """Scale k such that the k-sigma ellipse holds ``probability`` of a Gaussian in
    ``dof`` dimensions: k = sqrt(chi2.ppf(p, dof)); for dof = 2, sqrt(-2 ln(1 - p))."""
    if not 0.0 < probability < 1.0:
        raise ValueError("probability must be in (0, 1)")
    if dof == 2:
        return math.sqrt(-2.0 * math.log1p(-probability))
    from scipy.stats import chi2

    return math.sqrt(float(chi2.ppf(probability, dof)))


@dataclass(frozen=True)
class EllipseAxes:
    """Error ellipse: semi-axes in metres and the major axis direction (radians, CCW
    from east, in [-pi/2, pi/2])."""

    semi_major_m: float
    semi_minor_m: float
    orientation_rad: float


def ellipse_axes(cov_m2, n_sigma: float = 1.0, probability: float | None = None
                 ) -> EllipseAxes:
    """Semi-axes and orientation of the error ellipse of a covariance (Eq 3.5):
    n_sigma * sqrt(eigenvalues).  ``probability`` (e.g. 0.95) overrides ``n_sigma``
    with the 2-D confidence scale.  Tiny negative eigenvalues are clamped to 0."""
    k = confidence_scale(probability) if probability is not None else float(n_sigma)
    lmax, lmin, theta = sym2_eig(np.asarray(cov_m2, dtype=float))
    return EllipseAxes(k * math.sqrt(max(lmax, 0.0)), k * math.sqrt(max(lmin, 0.0)), theta)


def ellipse_area(cov_m2, n_sigma: float = 1.0, probability: float | None = None) -> float:
    """Area of the error ellipse, m^2: pi k^2 sqrt(det Sigma) = pi k^2 / sqrt(l1 l2) of
    the information (Eq 9.3-9.4)."""
    k = confidence_scale(probability) if probability is not None else float(n_sigma)
    C = np.asarray(cov_m2, dtype=float)
    det = float(C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0])
    return math.pi * k * k * math.sqrt(max(det, 0.0))


def two_bearing_uncertainty(s1_xy_m, s2_xy_m, target_xy_m, sigma_rad) -> float:
    """U_sigma(s1, s2, w) = d(s1, w) d(s2, w) / |sin angle s1 w s2| * pi sigma^2 (Eq 9.4):
    the 1-sigma ellipse area (m^2) of two bearings; +inf when collinear."""
    w = np.asarray(target_xy_m, dtype=float)
    a = np.asarray(s1_xy_m, dtype=float) - w
    b = np.asarray(s2_xy_m, dtype=float) - w
    d1, d2 = math.hypot(a[0], a[1]), math.hypot(b[0], b[1])
    sin_ang = abs(a[0] * b[1] - a[1] * b[0]) / max(d1 * d2, 1e-300)
    if sin_ang == 0.0:
        return math.inf
    return d1 * d2 / sin_ang * math.pi * sigma_rad ** 2


def nees(error_xy_m, cov_m2) -> float:
    """Normalized estimation error squared e^T P^-1 e (dimensionless; chi-square with 2
    degrees of freedom for a consistent estimator).  Singular P gives +inf."""
    e = np.asarray(error_xy_m, dtype=float).reshape(2)
    P = np.asarray(cov_m2, dtype=float)
    det = float(P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0])
    if not det > 0.0:
        return math.inf
    return float((P[1, 1] * e[0] ** 2 - (P[0, 1] + P[1, 0]) * e[0] * e[1]
                  + P[0, 0] * e[1] ** 2) / det)


def nees_interval(n_runs: int, probability: float = 0.95, dof: int = 2
                  ) -> tuple[float, float]:
    """Two-sided ``probability`` interval for the average NEES of ``n_runs`` independent
    runs of a consistent estimator: chi2.ppf((1 -/+ p)/2, n dof) / n."""
    from scipy.stats import chi2

    a = 0.5 * (1.0 - probability)
    k = n_runs * dof
    return float(chi2.ppf(a, k)) / n_runs, float(chi2.ppf(1.0 - a, k)) / n_runs

"""The beta-cautious strategy (thesis Algorithm 5.1) as pure functions, and its abstract setting.

``next_measurement_location`` is the planning step shared by the SimPy controller and
``simulate_abstract``: from the estimate (mean, covariance) it returns the closer of the
two points at range r = sigma_major / sqrt(sigma_beta^2 - sigma_s^2) (Eq 5.7) from the
mean, perpendicular to the major axis.  ``simulate_abstract`` runs the whole algorithm in
the thesis' abstract setting (section 5.5): pure geometry, Gaussian bearing noise,
ambiguous {z, z + pi} readings, straight-line travel at constant speed, t_m per
measurement, and reports the time next to its Theorem 5.1 bound.

Conventions: metres, seconds, radians CCW from +x; bearings are world-frame.

Choices where Algorithm 5.1 leaves room (all documented in the thesis' sense):

* Stop rule: stop when the larger standard deviation is <= gamma * sigma_0 with sigma_0
  the larger prior standard deviation (Lemma 5.3's sigma_x,N <= gamma sigma_x,0), i.e.
  both eigenvalues are <= gamma^2 lambda_max(Sigma_0); or, with ``precision_m``, when it
  is <= precision_m (an absolute request).
* Isotropic covariance (eigenvalues equal within ``isotropic_rtol``): every direction is
  principal; the major axis is taken perpendicular to the robot's direction, so the
  measurement point lies on the line from the mean towards the robot (the closest
  point at range r).  This makes ||s_0 - s_1|| = |hat r_0 - r_1| for isotropic priors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import bounds as B

_TWO_PI = 2.0 * math.pi


def _wrap(a: float) -> float:
    return a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)


def _eig2(p00: float, p01: float, p11: float) -> tuple[float, float, float, float]:
    """Eigen-decomposition of a symmetric 2x2: (lambda_max, lambda_min, ux, uy) with
    (ux, uy) the unit major eigenvector."""
    tr = 0.5 * (p00 + p11)
    dd = 0.5 * (p00 - p11)
    rad = math.hypot(dd, p01)
    lmax, lmin = tr + rad, tr - rad
    if rad == 0.0:
        return lmax, lmin, 1.0, 0.0
    ang = 0.5 * math.atan2(2.0 * p01, p00 - p11)
    return lmax, lmin, math.cos(ang), math.sin(ang)


@dataclass(frozen=True)
class PlanInfo:
    """Why ``next_measurement_location`` chose its point (units in the names)."""

    range_m: float  # r_i of Eq 5.7
    sigma_major_m: float
    sigma_minor_m: float
    major_axis: tuple[float, float]  # unit vector of the largest eigenvalue
    candidates_xy_m: tuple[tuple[float, float], tuple[float, float]]  # mean +- r * minor axis
    chosen: int  # index of the closer candidate
    isotropic: bool  # eigenvalues equal: axis chosen towards the robot
    sigma_beta_rad: float
    expected_S_rad2: float  # innovation variance from the chosen point (= sigma_beta^2)


def next_measurement_location(
    est_mean,
    est_cov,
    robot_xy,
    beta: float,
    sigma_rad: float,
    isotropic_rtol: float = 1e-6,
) -> tuple[np.ndarray, PlanInfo]:
    """Algorithm 5.1, one step: the next measurement point (2,) m and a ``PlanInfo``.

    The point is at range r = sigma_major / sqrt(sigma_beta^2 - sigma_s^2) (Eq 5.7) from
    ``est_mean`` along the minor axis (alpha = pi/2 w.r.t. the major axis), the closer
    to ``robot_xy`` of the two candidates.  A bearing from there has innovation variance
    S = sigma_beta^2 (Lemma 5.1), so P(target behind the sensor) <= beta."""
    mx, my = float(est_mean[0]), float(est_mean[1])
    P = np.asarray(est_cov, dtype=float)
    lmax, lmin, ux, uy = _eig2(float(P[0, 0]), 0.5 * float(P[0, 1] + P[1, 0]), float(P[1, 1]))
    if not lmin > 0.0:
        raise ValueError("covariance must be positive definite")
    sb = B.sigma_beta_rad(beta)
    r = B.range_constraint_m(math.sqrt(lmax), beta, sigma_rad)
    rx, ry = float(robot_xy[0]) - mx, float(robot_xy[1]) - my
    iso = (lmax - lmin) <= isotropic_rtol * lmax
    if iso:
        d = math.hypot(rx, ry)
        if d > 0.0:  # minor axis towards the robot, major perpendicular to it
            vx, vy = rx / d, ry / d
            ux, uy = vy, -vx
    vx, vy = -uy, ux  # minor axis
    c0 = (mx + r * vx, my + r * vy)
    c1 = (mx - r * vx, my - r * vy)
    d0 = (c0[0] - robot_xy[0]) ** 2 + (c0[1] - robot_xy[1]) ** 2
    d1 = (c1[0] - robot_xy[0]) ** 2 + (c1[1] - robot_xy[1]) ** 2
    k = 0 if d0 <= d1 else 1
    xy = np.array(c0 if k == 0 else c1)
    S = lmax / (r * r) + sigma_rad * sigma_rad
    info = PlanInfo(r, math.sqrt(lmax), math.sqrt(lmin), (ux, uy), (c0, c1), k, iso, sb, S)
    return xy, info


def target_sigma_m(prior_cov, gamma: float, precision_m: float | None = None) -> float:
    """The requested larger standard deviation (m): gamma * sigma_0 (Lemma 5.3), or
    ``precision_m`` when given."""
    lmax = _eig2(float(prior_cov[0][0]), float(prior_cov[0][1]), float(prior_cov[1][1]))[0]
    if precision_m is not None:
        if precision_m <= 0.0:
            raise ValueError("precision_m must be > 0")
        return float(precision_m)
    B._check_gamma(gamma)
    return gamma * math.sqrt(lmax)


def stop_reached(est_cov, target_sigma: float, rtol: float = 1e-9) -> bool:
    """True when both eigenvalues of ``est_cov`` are <= target_sigma^2 (loop test of
    Algorithm 5.1 with the Lemma 5.3 objective)."""
    lmax = _eig2(float(est_cov[0][0]), float(est_cov[0][1]), float(est_cov[1][1]))[0]
    return math.sqrt(max(lmax, 0.0)) <= target_sigma * (1.0 + rtol)


@dataclass
class AbstractResult:
    """One abstract-setting run of beta-cautious (SI units, radians)."""

    time_s: float  # n t_m + travel / v
    travel_m: float
    n_measurements: int
    d_s0_s1_m: float
    bound_s: float  # Theorem 5.1 with the exact D(s_0, s_1)
    bound_ok: bool
    bound_n: int  # N of Lemma 5.3 used in the bound
    final_mean: np.ndarray
    final_cov: np.ndarray
    final_error_m: float
    initial_error_m: float  # ||hat x_0 - x*||
    r_star_m: float  # ||s_0 - x*||
    T_lower_offline_s: float  # Theorem 5.2 for this x*
    locations_xy_m: np.ndarray  # (n, 2)
    bearings_rad: np.ndarray  # (n,) reported (ambiguous: in [0, pi))
    estimates_xy_m: np.ndarray  # (n + 1, 2), planning filter, prior first
    errors_by_filter: dict = field(default_factory=dict)  # name -> (n + 1,) errors, m
    same_hypothesis: bool | None = None  # MH-EKF heaviest == planning filter's halves
    stopped: str = "precision"  # or "max_measurements"

    @property
    def final_error_by_filter(self) -> dict:
        return {k: float(v[-1]) for k, v in self.errors_by_filter.items()}


def _make(name: str, prior_mean, prior_cov, sigma_rad: float, params: dict | None):
    from ..estimation import make_estimator

    kw = {"gate_nis": None}  # section 5.5: no gating (and no merging) in the comparison
    kw.update(params or {})
    return make_estimator(name, prior_mean=prior_mean, prior_cov=prior_cov, sigma_rad=sigma_rad, **kw)


def simulate_abstract(
    rng: np.random.Generator,
    target_xy,
    prior_mean,
    prior_cov,
    robot_xy,
    beta: float,
    gamma: float,
    sigma_rad: float,
    t_m_s: float = 120.0,
    speed_mps: float = 1.0,
    estimator: str = "ekf",
    *,
    ambiguous: bool = True,
    precision_m: float | None = None,
    compare: tuple[str, ...] = (),
    omniscient: bool = False,
    estimator_params: dict | None = None,
    max_measurements: int = 64,
) -> AbstractResult:
    """Run Algorithm 5.1 against a target at ``target_xy`` (the thesis' section 5.5 setup).

    Each bearing is atan2(x* - s) + N(0, sigma_rad^2); with ``ambiguous`` it is reported
    modulo pi (the symmetric antenna's line) and the filters receive ``ambiguous=True``.
    ``estimator`` (a ``make_estimator`` name) plans the measurements; filters named in
    ``compare`` (e.g. "mhekf", "gsf") receive the same locations and readings, and
    ``omniscient`` adds an EKF fed the true, unambiguous bearings ("omniscient", Fig
    5.8).  Gating is off unless ``estimator_params`` sets ``gate_nis``.  Time is
    n t_m + travel / speed; ``bound_s`` is Theorem 5.1 with N from Lemma 5.3 (for gamma,
    or precision_m / sigma_0) and the exact distance to the first measurement point."""
    target = np.asarray(target_xy, dtype=float)
    m0 = np.asarray(prior_mean, dtype=float)
    P0 = np.asarray(prior_cov, dtype=float)
    if P0.shape == ():
        P0 = float(P0) * np.eye(2)
    robot = np.asarray(robot_xy, dtype=float).copy()
    start = robot.copy()
    sig_t = target_sigma_m(P0, gamma, precision_m)
    sigma0 = math.sqrt(_eig2(P0[0, 0], P0[0, 1], P0[1, 1])[0])
    gamma_eff = sig_t / sigma0

    plan = _make(estimator, m0, P0, sigma_rad, estimator_params)
    others = {name: _make(name, m0, P0, sigma_rad, None) for name in compare}
    omni = _make("ekf", m0, P0, sigma_rad, None) if omniscient else None

    locs, zs, ests = [], [], [m0.copy()]
    errs: dict[str, list[float]] = {estimator: [float(np.linalg.norm(m0 - target))]}
    for name in others:
        errs[name] = [errs[estimator][0]]
    if omni is not None:
        errs["omniscient"] = [errs[estimator][0]]
    travel = 0.0
    d01 = None
    stopped = "precision"
    while not stop_reached(plan.covariance(), sig_t):
        if len(locs) >= max_measurements:
            stopped = "max_measurements"
            break
        s, _ = next_measurement_location(plan.estimate(), plan.covariance(), robot, beta, sigma_rad)
        step = float(math.hypot(s[0] - robot[0], s[1] - robot[1]))
        travel += step
        if d01 is None:
            d01 = step
        robot = s
        z_true = _wrap(math.atan2(target[1] - s[1], target[0] - s[0]) + float(rng.normal(0.0, sigma_rad)))
        z = z_true % math.pi if ambiguous else z_true
        locs.append(s)
        zs.append(z)
        plan.update(z, s, ambiguous=ambiguous)
        ests.append(plan.estimate())
        errs[estimator].append(float(np.linalg.norm(ests[-1] - target)))
        for name, f in others.items():
            f.update(z, s, ambiguous=ambiguous)
            errs[name].append(float(np.linalg.norm(f.estimate() - target)))
        if omni is not None:
            omni.update(z_true, s, ambiguous=False)
            errs["omniscient"].append(float(np.linalg.norm(omni.estimate() - target)))

    n = len(locs)
    d01 = 0.0 if d01 is None else d01
    bn = B.n_measurements(beta, gamma_eff, sigma_rad) if gamma_eff < 1.0 else 0
    bound = bn * t_m_s + (B.c_dist(beta, min(gamma_eff, 1.0 - 1e-12), sigma_rad) * sigma0 + d01) / speed_mps
    time_s = n * t_m_s + travel / speed_mps
    same = None
    mh = others.get("mhekf")
    if mh is not None and n and ambiguous:
        top = mh.hypotheses()[0].z_used_rad
        used = [b.z_rad for b in plan.measurements]
        same = all(abs(_wrap(a - b)) < 0.5 * math.pi for a, b in zip(top, used))
    r_star = float(np.linalg.norm(target - start))
    return AbstractResult(
        time_s=time_s,
        travel_m=travel,
        n_measurements=n,
        d_s0_s1_m=d01,
        bound_s=bound,
        bound_ok=bool(time_s <= bound * (1.0 + 1e-12)),
        bound_n=bn,
        final_mean=plan.estimate(),
        final_cov=plan.covariance(),
        final_error_m=errs[estimator][-1],
        initial_error_m=errs[estimator][0],
        r_star_m=r_star,
        T_lower_offline_s=B.t_lower_offline_s(r_star, sigma0, min(gamma_eff, 1.0 - 1e-12), sigma_rad, t_m_s, speed_mps),
        locations_xy_m=np.array(locs).reshape(-1, 2),
        bearings_rad=np.array(zs),
        estimates_xy_m=np.array(ests),
        errors_by_filter={k: np.array(v) for k, v in errs.items()},
        same_hypothesis=same,
        stopped=stopped,
    )

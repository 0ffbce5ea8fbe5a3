"""Closed-form bounds of the thesis: beta-cautious (chapter 5) and local search (section 8.2).

Symbols follow the thesis; units are SI and radians:

* ``beta``       risk: max. probability that the target is "behind" the sensor (Lemma 5.1)
* ``gamma``      requested reduction of the (larger) standard deviation,
                 ``sigma_x,N <= gamma * sigma_x,0`` (Lemma 5.3), dimensionless, 0 < gamma < 1
* ``sigma_rad``  bearing noise sigma_s (rad; thesis 15 deg = pi/12)
* ``sigma0_m``   sqrt of the larger eigenvalue of the prior covariance Sigma_0 (m)
* ``r0_m``       hat r_0: range from the robot's start s_0 to the prior mean (m)
* ``r_star_m``   r*: range from s_0 to the true target (m; offline bound only)
* ``t_m_s``      time per bearing measurement (s; thesis ~120)
* ``speed_mps``  robot speed (m/s).  The thesis assumes unit speed; every distance term
                 is divided by the speed here, and C3 carries a 1/speed (see ``c3``).

The thesis text is a Markdown conversion of the PDF; a few printed equations are garbled
or inconsistent with their own derivation.  Every reconstruction is stated in the
docstring of the function concerned.  Reproduced thesis numbers: C3 ~ 6e-4 (section
5.4.2), ratio 5.439 of Eq 5.18/5.19, ~19 min local search (section 8.2.3).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from statistics import NormalDist

_STD_NORMAL = NormalDist()

#: Table 5.1 / section 5.5 simulation parameters (the CLI defaults).
TABLE_5_1 = dict(
    beta=0.1,
    gamma=0.1,
    sigma_rad=math.pi / 12.0,  # 15 degrees
    sigma0_m=100.0,
    r0_m=220.0,
    t_m_s=120.0,
    speed_mps=1.0,
)

#: Section 8.2.3: wintertime system, v ~ 2 m/s, sensing radius r ~ 100 m.
LOCAL_SEARCH_DEFAULTS = dict(r_m=100.0, speed_mps=2.0, eps_s=0.0)

LOCAL_SEARCH_STRATEGIES = ("single", "four-path", "twelve-path")

_INT_TOL = 1e-9


def _check_beta_sigma(beta: float, sigma_rad: float) -> float:
    if not 0.0 < beta < 1.0:
        raise ValueError(f"beta must be in (0, 1), got {beta}")
    if sigma_rad <= 0.0:
        raise ValueError(f"sigma_rad must be > 0, got {sigma_rad}")
    sb = sigma_beta_rad(beta)
    if sb <= sigma_rad:
        raise ValueError(
            f"sigma_beta = {sb:.4g} rad must exceed sigma_s = {sigma_rad:.4g} rad "
            "(Lemma 5.1); raise beta or lower the bearing noise"
        )
    return sb


def _check_gamma(gamma: float) -> None:
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must be in (0, 1), got {gamma}")


# --------------------------------------------------------------------------- Lemma 5.1
def sigma_beta_rad(beta: float) -> float:
    """sigma_beta = pi / (2 Phi^-1(1 - beta/2)) (Lemma 5.1, Eq 5.2), radians.

    The largest innovation standard deviation sqrt(S) for which the probability mass
    beyond +-pi/2 (the "backward" ray) is at most beta."""
    if not 0.0 < beta < 1.0:
        raise ValueError(f"beta must be in (0, 1), got {beta}")
    return math.pi / (2.0 * _STD_NORMAL.inv_cdf(1.0 - beta / 2.0))


def min_range_m(var_x_m2: float, var_y_m2: float, alpha_rad: float, beta: float, sigma_rad: float) -> float:
    """Smallest sensing range r from the hypothesis satisfying Lemma 5.1 (Eq 5.2/5.5), m.

    r >= sqrt((sigma_x^2 sin^2 alpha + sigma_y^2 cos^2 alpha) / (sigma_beta^2 - sigma_s^2)),
    alpha measured from the major axis (variance ``var_x_m2``) of the covariance."""
    sb = _check_beta_sigma(beta, sigma_rad)
    num = var_x_m2 * math.sin(alpha_rad) ** 2 + var_y_m2 * math.cos(alpha_rad) ** 2
    return math.sqrt(num / (sb * sb - sigma_rad * sigma_rad))


def range_constraint_m(sigma_major_m: float, beta: float, sigma_rad: float) -> float:
    """r = sigma_x / sqrt(sigma_beta^2 - sigma_s^2) (Eq 5.7, alpha = pi/2), metres.

    ``sigma_major_m`` is the standard deviation along the major axis (m)."""
    sb = _check_beta_sigma(beta, sigma_rad)
    return sigma_major_m / math.sqrt(sb * sb - sigma_rad * sigma_rad)


def variance_factor_per_measurement(beta: float, sigma_rad: float) -> float:
    """sigma_s^2 / sigma_beta^2: the factor by which one beta-cautious measurement (taken
    at the range of Eq 5.7) multiplies the variance of the axis it observes (Lemma 5.2,
    Eq 5.6/5.8; the printed Eq 5.8 has the ratio inverted).  A pair of measurements
    multiplies Sigma by this factor."""
    sb = _check_beta_sigma(beta, sigma_rad)
    return (sigma_rad / sb) ** 2


def lemma_5_2_sigma_rad(beta: float, sigma_rad: float, sigma_x_m: float, *, position_sigma_m: float = 0.0,
                        common_sigma_rad: float = 0.0, min_range_m: float = 0.0) -> float:
    """The bearing sigma whose Lemma 5.2 factor is that of one bearing as the estimator
    weighs it, at the smallest major standard deviation ``sigma_x_m`` planned from, rad.

    The controller plans at r = max(sqrt(sigma_x^2 + sigma_pos^2) / sqrt(sigma_beta^2 -
    sigma_s^2), ``min_range_m``) (Eq 5.7 on the covariance plus the sensor position
    error, or the stand-off), and its estimator gives that bearing the variance
    sigma_s^2 + sigma_c^2 + sigma_pos^2 / r^2 (compass error sigma_c, GPS error at the
    range).  Linearized, the bearing multiplies the variance of the axis it observes by
    f = q / (sigma_x^2 + q), q = r^2 (sigma_s^2 + sigma_c^2) + sigma_pos^2 (Eq 3.6-3.7);
    the returned sigma is sigma_beta sqrt(f), so ``variance_factor_per_measurement`` of
    it is f.  f falls as sigma_x grows, so at the smallest sigma_x of a run (its target:
    the controller plans only while above it) every bearing of the run gains at least
    this factor, and Lemma 5.3's N and Theorem 5.1's C_dist at this sigma hold for it.
    Without position or compass error and stand-off it is ``sigma_rad`` (f = sigma_s^2 /
    sigma_beta^2, Lemma 5.2)."""
    sb = _check_beta_sigma(beta, sigma_rad)
    if sigma_x_m <= 0.0 or position_sigma_m < 0.0 or common_sigma_rad < 0.0 or min_range_m < 0.0:
        raise ValueError("sigma_x_m must be > 0; position_sigma_m, common_sigma_rad, min_range_m >= 0")
    r = max(math.hypot(sigma_x_m, position_sigma_m) / math.sqrt(sb * sb - sigma_rad * sigma_rad), min_range_m)
    q = r * r * (sigma_rad * sigma_rad + common_sigma_rad * common_sigma_rad) + position_sigma_m**2
    return sb * math.sqrt(q / (sigma_x_m * sigma_x_m + q))


def hypothesis_shift_max_m(sigma_major_m: float, beta: float, sigma_rad: float, innovation_max_rad: float = math.pi) -> float:
    """Largest shift of the EKF mean from one beta-cautious measurement (Lemma 5.5), m:
    |innovation| * sigma_x sqrt(sigma_beta^2 - sigma_s^2) / sigma_beta^2, with the
    innovation bounded by pi (pi/2 for the forward half of an ambiguous bearing)."""
    sb = _check_beta_sigma(beta, sigma_rad)
    return innovation_max_rad * sigma_major_m * math.sqrt(sb * sb - sigma_rad * sigma_rad) / (sb * sb)


# --------------------------------------------------------------------------- Lemma 5.3
def n_measurements_continuous(beta: float, gamma: float, sigma_rad: float) -> float:
    """Lemma 5.3: N = 4 log_{sigma_beta^2/sigma_s^2}(1/gamma) (dimensionless, real).

    The printed "4 log(sigma_beta^2/sigma_s^2)(1/gamma)" lost the subscript: the
    derivation (1/gamma^2) Sigma_0^-1 = (sigma_beta^2/sigma_s^2)^(N/2) Sigma_0^-1 gives
    N = 4 ln(1/gamma) / ln(sigma_beta^2 / sigma_s^2)."""
    sb = _check_beta_sigma(beta, sigma_rad)
    _check_gamma(gamma)
    return 4.0 * math.log(1.0 / gamma) / math.log(sb * sb / (sigma_rad * sigma_rad))


def n_measurements(beta: float, gamma: float, sigma_rad: float) -> int:
    """Number of measurements beta-cautious takes (Lemma 5.3 made an integer): 2 ceil(N/2).

    Each axis needs ceil(N/2) measurements (one per factor sigma_s/sigma_beta on its
    standard deviation), so an isotropic prior takes exactly 2 ceil(N/2) and any prior
    at most that with the stop rule sigma_major <= gamma sigma_0.  This is the N of the
    thesis' numbers (N = 4 at Table 5.1 and in Eq 5.19's 5.439)."""
    half = n_measurements_continuous(beta, gamma, sigma_rad) / 2.0
    k = round(half) if abs(half - round(half)) < _INT_TOL else math.ceil(half)
    return 2 * max(int(k), 1)


# --------------------------------------------------------------------------- Theorem 5.1
def c_dist(beta: float, gamma: float, sigma_rad: float, printed: bool = False) -> float:
    """C_dist (Theorem 5.1 / section 5.4.2), dimensionless: the travel bound is C_dist * sigma_0.

    C_dist = (sqrt 2 / sqrt(sigma_beta^2 - sigma_s^2) + pi sqrt(sigma_beta^2 - sigma_s^2)
    / sigma_beta^2) * (1 - gamma) / (1 - sigma_s/sigma_beta).

    Reconstructed.  The first factor is Lemma 5.4 (local-frame travel) plus Lemma 5.5
    (hypothesis shift).  The geometric series sum_i (sigma_s/sigma_beta)^i ends where
    the standard deviation reaches gamma sigma_0, which gives (1 - gamma); Eq 5.9 prints
    (1 - sqrt gamma) (what a variance-ratio gamma would give) and the C_dist display of
    section 5.4.2 is garbled ("sqrt[1]{gamma}" for sqrt 2).  Only (1 - gamma) with N = 4
    reproduces the thesis' own ratio 5.439 (Eq 5.18/5.19).  ``printed=True`` returns the
    Eq 5.9 form with (1 - sqrt gamma)."""
    sb = _check_beta_sigma(beta, sigma_rad)
    _check_gamma(gamma)
    d = math.sqrt(sb * sb - sigma_rad * sigma_rad)
    k = math.sqrt(2.0) / d + math.pi * d / (sb * sb)
    tail = (1.0 - math.sqrt(gamma)) if printed else (1.0 - gamma)
    return k * tail / (1.0 - sigma_rad / sb)


def t_upper_s(
    sigma0_m: float,
    beta: float,
    gamma: float,
    sigma_rad: float,
    t_m_s: float,
    d_s0_s1_m: float,
    speed_mps: float = 1.0,
    n: int | float | None = None,
) -> float:
    """Theorem 5.1 (Eq 5.9): T(S_beta) <= N t_m + (C_dist sigma_0 + D(s_0, s_1)) / v, seconds.

    ``d_s0_s1_m`` is the distance from the start to the first measurement location (the
    thesis replaces it by hat r_0 in section 5.4.2).  The printed Eq 5.9 drops the t_m
    on the N term; the proof has N t_m.  ``n`` defaults to ``n_measurements`` (integer);
    C_dist is the reconstructed one (see ``c_dist``)."""
    if n is None:
        n = n_measurements(beta, gamma, sigma_rad)
    _check_speed(speed_mps)
    return n * t_m_s + (c_dist(beta, gamma, sigma_rad) * sigma0_m + d_s0_s1_m) / speed_mps


def _check_speed(speed_mps: float) -> None:
    if speed_mps <= 0.0:
        raise ValueError(f"speed_mps must be > 0, got {speed_mps}")


# --------------------------------------------------------------------------- Theorem 5.2 / 5.4
def c3(gamma: float, sigma_rad: float, t_m_s: float, speed_mps: float = 1.0) -> float:
    """C3 = gamma^2 / (2 sigma_s^2 t_m v (1 - gamma^2)) (Theorem 5.2, section 5.4.2), 1/m.

    C3 sigma_0^2 is the distance the optimal sequence S' saves by measuring from range
    r_opt instead of at the target.  With speed v the time trade-off k t_m + (r* - sqrt(k)
    a)/v puts the 1/v into C3 (the thesis has v = 1).  Thesis value ~6e-4."""
    _check_gamma(gamma)
    _check_speed(speed_mps)
    if t_m_s <= 0.0:
        raise ValueError(f"t_m_s must be > 0, got {t_m_s}")
    return gamma**2 / ((1.0 - gamma**2) * 2.0 * sigma_rad**2 * t_m_s * speed_mps)


def k_opt(sigma0_m: float, gamma: float, sigma_rad: float, t_m_s: float, speed_mps: float = 1.0) -> float:
    """Eq 5.14: k = sigma_0^2 gamma^2 / (4 t_m^2 v^2 sigma_s^2 (1 - gamma^2)), the real-valued
    number of measurements minimizing Eq 5.12 (often < 1; the bound then charges one t_m)."""
    return c3(gamma, sigma_rad, t_m_s, speed_mps) * sigma0_m**2 / (2.0 * t_m_s * speed_mps)


def r_opt_m(k: float, sigma0_m: float, gamma: float, sigma_rad: float) -> float:
    """Lemma 5.7: r_opt = sqrt(k) sigma_0 / sigma_s * sqrt(gamma^2 / (1 - gamma^2)), m.

    (Eq 5.13 prints the inverse fraction; Lemma 5.7 and the solution of Eq 5.11 with
    sigma_x,k = gamma sigma_0 agree on this form.)"""
    _check_gamma(gamma)
    return math.sqrt(k) * sigma0_m / sigma_rad * gamma / math.sqrt(1.0 - gamma**2)


def t_lower_offline_s(
    r_star_m: float, sigma0_m: float, gamma: float, sigma_rad: float, t_m_s: float, speed_mps: float = 1.0
) -> float:
    """Theorem 5.2: T(S*_OFF) >= max(r* - C3 sigma_0^2, 0) / v + t_m, seconds.

    r* is the range from s_0 to the true target.  Note: the thesis' relaxation (all
    information on one axis, k >= 1) alone does not imply this when k_opt < 1, but the
    bound is still valid: one bearing adds rank-1 information, so reducing both axes
    needs k >= 2, and min_{k>=2} k t_m + max(r* - sqrt(k/2) a, 0)/v >= this value for all
    parameters (checked numerically in the tests)."""
    _check_speed(speed_mps)
    return max(r_star_m - c3(gamma, sigma_rad, t_m_s, speed_mps) * sigma0_m**2, 0.0) / speed_mps + t_m_s


def t_lower_online_s(
    r0_m: float, sigma0_m: float, gamma: float, sigma_rad: float, t_m_s: float, speed_mps: float = 1.0
) -> float:
    """Theorem 5.4 (Eq 5.17): max_Z T(S*_ONL) >= max(hat r_0 - C3 sigma_0^2, 0) / v + t_m, s.

    Same as Theorem 5.2 with the prior mean in place of the true target."""
    return t_lower_offline_s(r0_m, sigma0_m, gamma, sigma_rad, t_m_s, speed_mps)


def ratio_c(
    beta: float, gamma: float, sigma_rad: float, sigma0_m: float, r0_m: float, t_m_s: float, speed_mps: float = 1.0
) -> float:
    """C = (N t_m + (C_dist sigma_0 + hat r_0)/v) / (t_m + max(hat r_0 - C3 sigma_0^2, 0)/v).

    Eq 5.15 (expected time vs the offline optimum, Theorem 5.3) and Eq 5.19 (worst case
    vs the online optimum, Theorem 5.5) are the same expression: the upper bound of
    Theorem 5.1 with D(s_0, s_1) replaced by hat r_0, over the lower bound of Theorem 5.4
    (Jensen turns E[r*] into hat r_0 for Eq 5.15).  Dimensionless.  The theorems assume
    hat r_0 > C3 sigma_0^2 and hat r_0 > ||s_0 - s_1||; the max(., 0) only keeps the
    ratio equal to upper/lower when that fails.  At the thesis values (hat r_0 = sigma_0
    = 100, beta = gamma = 0.1, sigma_s = pi/12, t_m = 120) this is 5.439."""
    up = t_upper_s(sigma0_m, beta, gamma, sigma_rad, t_m_s, r0_m, speed_mps)
    lo = t_lower_online_s(r0_m, sigma0_m, gamma, sigma_rad, t_m_s, speed_mps)
    return up / lo


def ratio_eq5_15(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps=1.0) -> float:
    """Eq 5.15 (Theorem 5.3), see ``ratio_c``."""
    return ratio_c(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps)


def ratio_eq5_19(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps=1.0) -> float:
    """Eq 5.19 (Theorem 5.5), see ``ratio_c``."""
    return ratio_c(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps)


# --------------------------------------------------------------------------- all at once
@dataclass(frozen=True)
class BetaCautiousBounds:
    """Every chapter-5 constant and bound at one parameter set (thesis names)."""

    # inputs
    beta: float
    gamma: float
    sigma_rad: float
    sigma0_m: float
    r0_m: float
    r_star_m: float
    d_s0_s1_m: float
    t_m_s: float
    speed_mps: float
    # constants
    sigma_beta_rad: float
    N: int
    N_continuous: float
    r1_m: float
    C_dist: float
    C_dist_eq5_9_printed: float
    C3: float
    k_opt: float
    # bounds (s) and ratios
    T_measure_s: float
    D_upper_m: float
    T_upper_s: float
    T_lower_offline_s: float
    T_lower_online_s: float
    C_eq5_15: float
    C_eq5_19: float
    assumptions_hold: bool

    def to_json_dict(self) -> dict:
        """Plain dict of floats/ints/bools (JSON-serializable), keyed by thesis names."""
        return asdict(self)


def beta_cautious_bounds(
    beta: float = TABLE_5_1["beta"],
    gamma: float = TABLE_5_1["gamma"],
    sigma_rad: float = TABLE_5_1["sigma_rad"],
    sigma0_m: float = TABLE_5_1["sigma0_m"],
    r0_m: float = TABLE_5_1["r0_m"],
    t_m_s: float = TABLE_5_1["t_m_s"],
    speed_mps: float = TABLE_5_1["speed_mps"],
    r_star_m: float | None = None,
    d_s0_s1_m: float | None = None,
) -> BetaCautiousBounds:
    """All bounds of section 5.3-5.4 (defaults: Table 5.1 / section 5.5).

    ``r_star_m`` (range to the true target, Theorem 5.2) defaults to ``r0_m``;
    ``d_s0_s1_m`` (start to first measurement location, Theorem 5.1) defaults to
    ``r0_m`` as in section 5.4.2."""
    r_star = r0_m if r_star_m is None else r_star_m
    d01 = r0_m if d_s0_s1_m is None else d_s0_s1_m
    n = n_measurements(beta, gamma, sigma_rad)
    cd = c_dist(beta, gamma, sigma_rad)
    k3 = c3(gamma, sigma_rad, t_m_s, speed_mps)
    return BetaCautiousBounds(
        beta=beta,
        gamma=gamma,
        sigma_rad=sigma_rad,
        sigma0_m=sigma0_m,
        r0_m=r0_m,
        r_star_m=r_star,
        d_s0_s1_m=d01,
        t_m_s=t_m_s,
        speed_mps=speed_mps,
        sigma_beta_rad=sigma_beta_rad(beta),
        N=n,
        N_continuous=n_measurements_continuous(beta, gamma, sigma_rad),
        r1_m=range_constraint_m(sigma0_m, beta, sigma_rad),
        C_dist=cd,
        C_dist_eq5_9_printed=c_dist(beta, gamma, sigma_rad, printed=True),
        C3=k3,
        k_opt=k_opt(sigma0_m, gamma, sigma_rad, t_m_s, speed_mps),
        T_measure_s=n * t_m_s,
        D_upper_m=cd * sigma0_m + d01,
        T_upper_s=t_upper_s(sigma0_m, beta, gamma, sigma_rad, t_m_s, d01, speed_mps),
        T_lower_offline_s=t_lower_offline_s(r_star, sigma0_m, gamma, sigma_rad, t_m_s, speed_mps),
        T_lower_online_s=t_lower_online_s(r0_m, sigma0_m, gamma, sigma_rad, t_m_s, speed_mps),
        C_eq5_15=ratio_eq5_15(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps),
        C_eq5_19=ratio_eq5_19(beta, gamma, sigma_rad, sigma0_m, r0_m, t_m_s, speed_mps),
        assumptions_hold=bool(r0_m > k3 * sigma0_m**2),
    )


# --------------------------------------------------------------------------- section 8.2
def _check_local(strategy: str, r_m: float, speed_mps: float, eps_s: float) -> None:
    if strategy not in LOCAL_SEARCH_STRATEGIES:
        raise ValueError(f"strategy must be one of {LOCAL_SEARCH_STRATEGIES}, got {strategy!r}")
    if r_m < 0.0 or eps_s < 0.0:
        raise ValueError("r_m and eps_s must be >= 0")
    _check_speed(speed_mps)


def search_paths_cost_s(theta_rad: float, n_paths: int, r_m: float, speed_mps: float = 1.0, eps_s: float = 0.0) -> float:
    """Cost of ``n_paths`` equally spaced out-and-back search paths from a point O on the
    sensing circle of one target (radius r), the first at angle theta to the line O-X, s.

    A path at angle phi is a chord of length 2r max(cos phi, 0), driven twice, plus eps
    per path.  n_paths = 4 is Eq 8.1: 4r/v cos(theta) + 4r/v sin(theta) + 4 eps
    (theta in [0, pi/2]); n_paths = 12 is the first (single-target) term of Twelve-Path."""
    total = 0.0
    for j in range(n_paths):
        total += max(math.cos(theta_rad + 2.0 * math.pi * j / n_paths), 0.0)
    return 4.0 * r_m / speed_mps * total + n_paths * eps_s


def local_search_cost_worst(
    strategy: str = "four-path",
    r_m: float = LOCAL_SEARCH_DEFAULTS["r_m"],
    speed_mps: float = LOCAL_SEARCH_DEFAULTS["speed_mps"],
    eps_s: float = LOCAL_SEARCH_DEFAULTS["eps_s"],
) -> float:
    """Worst-case local-search time (section 8.2), seconds.

    * ``single``: Eq 8.2, max over theta of Eq 8.1 (theta = 45 deg): 2^(5/2) r/v + 4 eps.
    * ``four-path``: Eq 8.3 (aggregation, worst case 5 targets): first search (Eq 8.2),
      move O -> O' (<= r), four paths of <= 2r driven twice (16 r/v + 4 eps):
      17 r/v + 2^(5/2) r/v + 8 eps.  The thesis prints 4 eps; the sum of its two terms
      has 8 eps (identical when eps = 0, as in its 19-minute example).
    * ``twelve-path``: not in closed form in the thesis (compared in simulation).  Derived
      here with the same argument: from O on C_X every circle of the aggregation lies
      within 3r (Definition 1), so each of 12 paths is <= 3r driven twice: 72 r/v + 12 eps.
    """
    _check_local(strategy, r_m, speed_mps, eps_s)
    rv = r_m / speed_mps
    if strategy == "single":
        return 2.0**2.5 * rv + 4.0 * eps_s
    if strategy == "four-path":
        return 17.0 * rv + 2.0**2.5 * rv + 8.0 * eps_s
    return 72.0 * rv + 12.0 * eps_s


def local_search_cost_expected(
    strategy: str = "four-path",
    r_m: float = LOCAL_SEARCH_DEFAULTS["r_m"],
    speed_mps: float = LOCAL_SEARCH_DEFAULTS["speed_mps"],
    eps_s: float = LOCAL_SEARCH_DEFAULTS["eps_s"],
) -> float:
    """Expected local-search time for one target, theta uniform (section 8.2.1), seconds.

    * ``single``: E[Eq 8.1] = 16/pi r/v + 4 eps.  Reconstructed: the printed
      "E[T_single] = 2 r/v + 4 eps" cannot be a mean, since Eq 8.1 is >= 4 r/v + 4 eps
      for every theta in [0, pi/2] (E[cos theta + sin theta] = 4/pi).
    * ``four-path``: single + move to O' (= r, O is on C_X) + four paths of length r
      from the centre driven twice (8 r/v + 4 eps): (9 + 16/pi) r/v + 8 eps.
    * ``twelve-path``: 12 paths, E[max(cos, 0)] = 1/pi each: 48/pi r/v + 12 eps.
    The expected cost over aggregations depends on their distribution (the thesis
    compares those in simulation, section 8.3)."""
    _check_local(strategy, r_m, speed_mps, eps_s)
    rv = r_m / speed_mps
    single = 16.0 / math.pi * rv + 4.0 * eps_s
    if strategy == "single":
        return single
    if strategy == "four-path":
        return single + rv + 8.0 * rv + 4.0 * eps_s
    return 48.0 / math.pi * rv + 12.0 * eps_s


def local_search_table(
    r_m: float = LOCAL_SEARCH_DEFAULTS["r_m"],
    speed_mps: float = LOCAL_SEARCH_DEFAULTS["speed_mps"],
    eps_s: float = LOCAL_SEARCH_DEFAULTS["eps_s"],
) -> dict:
    """Worst and expected costs (s) of every strategy, plus the inputs, as a JSON dict."""
    out: dict = dict(r_m=r_m, speed_mps=speed_mps, eps_s=eps_s)
    for s in LOCAL_SEARCH_STRATEGIES:
        key = s.replace("-", "_")
        out[f"T_{key}_worst_s"] = local_search_cost_worst(s, r_m, speed_mps, eps_s)
        out[f"T_{key}_expected_s"] = local_search_cost_expected(s, r_m, speed_mps, eps_s)
    return out

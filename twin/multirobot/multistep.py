"""MULTI-STEP (thesis Algorithm 7.1) in the abstract setting of section 7.2.1.

From a Gaussian prior (mean x_hat, covariance Sigma), while the larger eigenvalue of
Sigma is above 1 / lambda_d: take the region R_i, the circle of radius
3 sqrt(lambda_max(Sigma)) about x_hat; x_d, its point closest to the robots' start;
call the offline solver A(s_i, x_d, r_c, n, lambda_d, t_m) (Algorithm 6.3,
``twin.multirobot.offline.communication_constrained``); take its bearings at the true
target (Gaussian, ``sigma_rad``); update the estimate with the batch MAP estimator over
the union of all bearings and the prior (``twin.estimation.solve_batch``, Eq 3.13-3.14);
the next start is the centroid of where the robots are (their rendezvous points).

Cost (section 7.2.1: "the maximum distance traveled plus the maximum time spent
measuring"): max_u distance_u / v + max_u N_u t_m over all steps, against the offline
optimum A(s_0, x*) of the same robots. Where the text is silent: robots inside the
region (Lemma 7.1 assumes they start outside) plan against the mean x_hat as from the
region's edge (``region_point``); the drive of
each step is from where each robot is (its rendezvous point), not from the centroid the
solver is given. Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.estimation.batch import solve_batch
from twin.multirobot.offline import OfflinePlan, communication_constrained

#: Radius of the region R_i in standard deviations (Algorithm 7.1: 3 sigma).
REGION_SIGMAS = 3.0
#: Information a call asks for, as a multiple of what is known (``call_lambda``).
STEP_GAIN = 10.0


def call_lambda(lambda_d: float, cov, step_gain: float | None = STEP_GAIN) -> float:
    """The information one call of the offline solver asks for, 1/m^2:
    min(lambda_d, step_gain / lambda_max(cov)); ``step_gain`` None: lambda_d (Algorithm
    7.1 as printed).

    As printed, every call asks for the final lambda_d about x_d. Its measurement
    locations then lie within 2 r_lambda = sqrt(2 N / (lambda_d sigma^2)) of x_d, metres
    when the region is kilometres across: seen from a target deep inside the region,
    both robots bear on it from almost one direction, the uncertainty along that
    direction (which sets the region's radius) does not shrink, the robots stay at the
    region's edge and the next call plans from x_d itself (measured: 54 calls on average
    and no convergence in 60 at a gain of 10, 3 m target, 15 deg, two robots). Asking
    each call for a fixed factor more information than is known (the constant-factor
    growth Lemma 7.2's proof relies on) places the robots about the current uncertainty
    instead; each call still costs no more than the offline optimum for that request
    (Lemma 7.1), and the calls number about log_step_gain(lambda_d / lambda_F0)."""
    if step_gain is None:
        return lambda_d
    lam_known = 1.0 / max(float(np.linalg.eigvalsh(np.asarray(cov, dtype=float))[-1]), 1e-300)
    return min(lambda_d, step_gain * lam_known)


def region_point(start_xy, mean_xy, cov, k: float = REGION_SIGMAS
                 ) -> tuple[tuple[float, float], tuple[float, float], bool]:
    """x_d of Algorithm 7.1 and the start to plan from: (x_d, s, the robots are far).

    R is the circle of radius k sqrt(lambda_max(cov)) about ``mean_xy``. Robots farther
    than R from it (``far``, more than 2 R from the mean): x_d is its point closest to
    ``start_xy``, planned from the start, as printed. Nearer, the printed rule
    degenerates: the closest point of R is (almost) where the robots are, and the
    solver's pair for a target at distance D << r_lambda is two spots D^2 / r_lambda
    apart next to the start, which tell nothing about a target elsewhere in R (the
    robots stall at the region's edge). There x_d is the mean, planned from the start
    or, inside R, from R's boundary point on the robots' side (Lemma 7.1 assumes a start
    outside R), so the pair spreads about the mean as from R's edge."""
    s, m = np.asarray(start_xy, dtype=float), np.asarray(mean_xy, dtype=float)
    radius = k * math.sqrt(max(float(np.linalg.eigvalsh(np.asarray(cov, dtype=float))[-1]), 0.0))
    d = float(np.hypot(*(s - m)))
    u = (s - m) / d if d > 0 else np.array([1.0, 0.0])
    if d > 2.0 * radius:
        p = m + u * radius
        return (float(p[0]), float(p[1])), (float(s[0]), float(s[1])), True
    b = s if d >= radius else m + u * radius
    return (float(m[0]), float(m[1])), (float(b[0]), float(b[1])), False


@dataclass
class Step:
    start_xy_m: tuple[float, float]
    x_d_xy_m: tuple[float, float]
    outside: bool
    plan: OfflinePlan
    estimate_xy_m: tuple[float, float]
    cov_m2: list[list[float]]


@dataclass
class MultiStepResult:
    steps: list[Step]
    converged: bool
    distance_m: list[float]  # per robot
    measure_s: list[float]  # per robot
    speed_mps: float
    offline: OfflinePlan
    truth_in_regions: bool  # every region R_i held the true target (Theorem 7.1's event)
    estimate_xy_m: tuple[float, float] = (math.nan, math.nan)
    cov_m2: list[list[float]] = field(default_factory=list)

    @property
    def calls(self) -> int:
        return len(self.steps)

    @property
    def cost_s(self) -> float:
        return max(self.distance_m) / self.speed_mps + max(self.measure_s)

    @property
    def cost_ratio(self) -> float:
        return self.cost_s / self.offline.cost_s


def multistep(s0_xy_m, prior_mean_xy_m, prior_cov_m2, target_xy_m, rng: np.random.Generator, *,
              sigma_rad: float, lambda_d: float, t_m_s: float, comm_range_m: float = math.inf,
              n_robots: int = 2, speed_mps: float = 1.0, step_gain: float | None = STEP_GAIN,
              max_calls: int = 60) -> MultiStepResult:
    """Algorithm 7.1 against a true target ``target_xy_m`` (bearings drawn from ``rng``);
    each call asks for ``call_lambda(lambda_d, cov, step_gain)``."""
    mean = np.asarray(prior_mean_xy_m, dtype=float)
    P0 = np.asarray(prior_cov_m2, dtype=float)
    cov = P0
    target = np.asarray(target_xy_m, dtype=float)
    start = (float(s0_xy_m[0]), float(s0_xy_m[1]))
    where = [start] * n_robots
    dist = [0.0] * n_robots
    meas = [0.0] * n_robots
    zs, sensors = [], []
    steps: list[Step] = []
    held = True
    kw = dict(sigma_rad=sigma_rad, lambda_d=lambda_d, t_m_s=t_m_s, speed_mps=speed_mps, n=n_robots)
    while float(np.linalg.eigvalsh(cov)[-1]) > 1.0 / lambda_d and len(steps) < max_calls:
        radius = REGION_SIGMAS * math.sqrt(float(np.linalg.eigvalsh(cov)[-1]))
        held = held and float(np.hypot(*(target - mean))) <= radius
        x_d, plan_from, outside = region_point(start, mean, cov)
        lam_i = call_lambda(lambda_d, cov, step_gain)
        plan = communication_constrained(plan_from, x_d, comm_range_m, **dict(kw, lambda_d=lam_i))
        for u in range(n_robots):
            for p, c in zip(plan.locations[u], plan.counts[u]):
                dist[u] += math.dist(where[u], p)
                where[u] = p
                meas[u] += c * t_m_s
                truth = math.atan2(target[1] - p[1], target[0] - p[0])
                zs.extend(truth + sigma_rad * rng.standard_normal(c))
                sensors.extend([p] * c)
            dist[u] += math.dist(where[u], plan.rendezvous_xy_m[u])
            where[u] = plan.rendezvous_xy_m[u]
        res = solve_batch(np.asarray(zs), np.asarray(sensors), sigma_rad, prior_mean=prior_mean_xy_m,
                          prior_cov=P0, x0=mean)
        if not res.ok:  # e.g. run onto a sensor: again from the solver's own robust start
            res = solve_batch(np.asarray(zs), np.asarray(sensors), sigma_rad, prior_mean=prior_mean_xy_m, prior_cov=P0)
        if res.ok:  # else keep the last estimate: this call's bearings wait for the next solve
            mean, cov = res.estimate_xy_m, res.cov_m2
        steps.append(Step(start, x_d, outside, plan, (float(mean[0]), float(mean[1])), cov.tolist()))
        start = (float(np.mean([w[0] for w in where])), float(np.mean([w[1] for w in where])))
    offline = communication_constrained(s0_xy_m, target_xy_m, comm_range_m, **kw)
    converged = float(np.linalg.eigvalsh(cov)[-1]) <= 1.0 / lambda_d
    return MultiStepResult(steps, converged, dist, meas, speed_mps, offline, held,
                           (float(mean[0]), float(mean[1])), np.asarray(cov).tolist())

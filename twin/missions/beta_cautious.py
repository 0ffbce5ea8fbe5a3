"""Beta-cautious localization of one tag (thesis Algorithm 5.1) on a robot, as a SimPy process.

From a prior (mean, covariance), e.g. the sensing circle of the local search used as a
3-sigma bound (8.4), repeat: plan the next measurement location with
``beta_cautious_core.next_measurement_location`` (range r = sigma_major /
sqrt(sigma_beta^2 - sigma_s^2), Eq 5.2/5.7, perpendicular to the major axis, the closer of
the two candidates), drive there, take a bearing (``twin.bearing.measure_bearing``),
update the estimator with the ambiguous reading {z, z + pi} (the EKF keeps the forward
half, section 5.1), until both eigenvalues are at most the target: gamma^2 times the
larger prior eigenvalue (Lemma 5.3) or ``precision_m``^2 (an absolute request, 3.3).

Field adaptations, each reported (telemetry ``plan`` records say why; the result counts
them):

* a planned location off the water moves to the nearest reachable navigable point;
* a location farther from the mean than ``max_range_fraction`` of the estimated sensing
  radius moves in along the same ray (a bearing needs the signal: Fig 8.1);
* a failed bearing (nothing heard, flat sweep) is retried from halfway in; a tag whose
  first ``max_failed`` bearings all fail is discarded (the interference of 8.4).

Each run reports its time next to its Theorem 5.1 bound N t_m + (C_dist sigma_0 +
D(s_0, s_1)) / v (``twin.bounds``), with t_m the mean observed bearing time and v the
cruise speed. Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from twin import bounds as B
from twin.missions.beta_cautious_core import next_measurement_location, stop_reached, target_sigma_m


@dataclass
class BetaCautiousParams:
    beta: float = 0.1  # P(target behind the sensor) per bearing (Lemma 5.1); thesis 0.1
    gamma: float | None = None  # stop at gamma * sigma_0; None: at the mission's precision_m
    sigma_rad: float = math.pi / 12  # bearing noise the EKF assumes (thesis: 15 deg)
    max_measurements: int = 12
    max_failed: int = 3  # consecutive failed bearings before giving up
    max_range_fraction: float = 0.8  # of the estimated sensing radius
    min_range_m: float = 10.0  # never plan closer to the mean than this
    gate_nis: float | None = 10.827566170662733  # estimator innovation gate (chi2(1) 99.9%)
    position_sigma_m: float = 2.5  # per-axis error of the sensor position (GPS, thesis 7.2.2)
    final_fix: str = "batch"  # "batch": re-linearized MAP over all bearings (Eq 3.13-3.14); "ekf"

    def validate(self) -> None:
        from twin.scenario.errors import FieldError

        if not 0.0 < self.beta < 1.0:
            raise FieldError("beta", "must be in (0, 1)")
        if self.gamma is not None and not 0.0 < self.gamma < 1.0:
            raise FieldError("gamma", "must be in (0, 1) or null")
        if self.sigma_rad <= 0 or self.sigma_rad >= B.sigma_beta_rad(self.beta):
            raise FieldError("sigma_rad", "must be positive and below sigma_beta of beta")
        if self.max_measurements < 1 or self.max_failed < 1:
            raise FieldError("max_measurements", "max_measurements and max_failed must be >= 1")
        if not 0.0 < self.max_range_fraction <= 1.0:
            raise FieldError("max_range_fraction", "must be in (0, 1]")
        if self.position_sigma_m < 0:
            raise FieldError("position_sigma_m", "must be >= 0")
        if self.final_fix not in ("batch", "ekf"):
            raise FieldError("final_fix", "must be 'batch' or 'ekf'")


@dataclass
class LocalizeResult:
    """One run of beta-cautious on one tag (seconds, metres)."""

    tag: str
    status: str  # "localized", "discarded", "max_measurements", "failed_bearings", "aborted: ..."
    n_bearings: int  # accepted by the estimator
    n_failed: int
    n_gated: int
    time_s: float
    travel_m: float
    d_s0_s1_m: float
    sigma0_m: float
    target_sigma_m: float
    final_sigma_m: float
    bound_s: float | None  # Theorem 5.1 (None when the target is not below sigma_0)
    bound_n: int | None
    t_m_s: float | None  # mean bearing time used in the bound
    mean_xy_m: tuple[float, float] | None = None
    cov_m2: list[list[float]] | None = None
    moved: list[dict] = field(default_factory=list)  # planned -> used location and why

    @property
    def bound_ok(self) -> bool | None:
        return None if self.bound_s is None else self.time_s <= self.bound_s

    def describe(self) -> str:
        b = "" if self.bound_s is None else (f"; {self.time_s:.0f} s vs Theorem 5.1 bound {self.bound_s:.0f} s"
                                            f" ({'within' if self.bound_ok else 'OVER'})")
        return f"{self.status}: {self.n_bearings} bearings, {self.n_failed} failed{b}"


def _sigma_major(cov) -> float:
    c = np.asarray(cov, dtype=float)
    return math.sqrt(max(float(np.linalg.eigvalsh(0.5 * (c + c.T))[-1]), 0.0))


def _sigma_eff(params: BetaCautiousParams, sensor_xy, mean) -> float:
    """Bearing noise with the sensor position error folded in: sqrt(sigma_s^2 +
    sigma_pos^2 / r^2), r the range to the estimate (at least ``min_range_m``), rad."""
    r = max(math.dist(sensor_xy, (float(mean[0]), float(mean[1]))), params.min_range_m)
    return math.sqrt(params.sigma_rad**2 + (params.position_sigma_m / r) ** 2)


def localize(env, robot, ctx, tag, prior_mean, prior_cov, params: BetaCautiousParams, water,
             sensing_radius_m: float | None = None, can_continue: Callable[[tuple[float, float]], str | None] | None = None,
             bearing_fn=None, speed_mps: float = 1.0):
    """SimPy process: Algorithm 5.1 on ``tag`` (``TagInfo``). Value: ``LocalizeResult``.

    ``water`` is a ``twin.physics.navigation.WaterMap``; ``can_continue(next_xy)``
    returns a reason to stop (battery reserve, time) or None; ``bearing_fn(env, robot,
    frequency_mhz)`` is the bearing process (default ``twin.bearing.measure_bearing``).

    The sensor position error (``position_sigma_m``, GPS) is part of the model: it adds
    sigma_pos^2 I to the covariance the range constraint sees (so S <= sigma_beta^2 still
    holds, Lemma 5.1) and sigma_pos^2 / r^2 to each bearing's variance. With
    ``final_fix="batch"`` the reported fix is the MAP over the prior and all bearings
    (``twin.estimation.solve_batch``, re-linearized, started at the EKF's estimate), and
    each step's EKF update starts from that fix: an iterated EKF, so an early
    linearization far from the target does not steer the later measurement locations;
    the stop rule applies to the fix."""
    from twin.estimation import make_estimator, solve_batch

    if bearing_fn is None:
        from twin.bearing import BearingParams, measure_bearing

        bp = BearingParams.for_robot(ctx.scenario.robot(robot.name))  # its servo step and dwell

        def bearing_fn(env_, robot_, f):
            return measure_bearing(env_, robot_, f, bp)

    t0 = env.now
    m0 = np.asarray(prior_mean, dtype=float)
    P0 = np.asarray(prior_cov, dtype=float)
    sigma0 = _sigma_major(P0)
    precision = None if params.gamma is not None else ctx.precision_m
    target = target_sigma_m(P0, params.gamma if params.gamma is not None else 0.5, precision)
    est_kw = {} if ctx.estimator == "batch" else {"gate_nis": params.gate_nis}

    def new_filter(mean, cov):
        return make_estimator(ctx.estimator, prior_mean=mean, prior_cov=cov, sigma_rad=params.sigma_rad, **est_kw)

    est = new_filter(m0, P0)
    relinearize = params.final_fix == "batch"
    pos_var = params.position_sigma_m**2 * np.eye(2)
    zs, sensors, sigmas = [], [], []
    fix_mean, fix_cov, fix_method = m0, P0, "prior"
    n_ok = n_failed = n_gated = streak = 0
    travel = 0.0
    d01 = None
    durations: list[float] = []
    moved: list[dict] = []
    shrink = 1.0
    status = "localized"
    name = robot.name
    while not stop_reached(fix_cov, target):
        if n_ok + n_gated >= params.max_measurements:
            status = "max_measurements"
            break
        pose = robot.vehicle.pose()
        here = (pose.x_m, pose.y_m)
        mean = np.asarray(fix_mean, dtype=float)
        xy, info = next_measurement_location(mean, np.asarray(fix_cov) + pos_var, here, params.beta, params.sigma_rad)
        why = f"beta-cautious {tag.name}: r = {info.range_m:.0f} m (Eq 5.7), closer candidate"
        r = info.range_m
        r_new = max(r * shrink, params.min_range_m)
        if sensing_radius_m is not None and r_new > params.max_range_fraction * sensing_radius_m:
            r_new = max(params.max_range_fraction * sensing_radius_m, params.min_range_m)
            why += f"; range capped at {r_new:.0f} m (sensing radius {sensing_radius_m:.0f} m)"
        if r_new != r and r > 0:
            xy = mean + (xy - mean) * (r_new / r)
            if shrink < 1.0:
                why += f"; moved in to {r_new:.0f} m after a failed bearing"
        planned = (float(xy[0]), float(xy[1]))
        goal = water.nearest_water_point(planned, from_xy=here)
        if math.dist(goal, planned) > 0.5:
            why += f"; planned point off the water, moved {math.dist(goal, planned):.0f} m to the nearest reachable water"
            moved.append({"planned_xy_m": list(planned), "used_xy_m": list(goal), "why": "off the water"})
            ctx.log(f"{name}: {tag.name}: measurement location ({planned[0]:.0f}, {planned[1]:.0f}) is off the water; "
                    f"using ({goal[0]:.0f}, {goal[1]:.0f}), {math.dist(goal, planned):.0f} m away", robot=name)
        if can_continue is not None:
            stop = can_continue(goal)
            if stop:
                status = f"aborted: {stop}"
                break
        ctx.telemetry.emit("plan", env.now, robot=name, next_xy_m=list(goal), why=why)
        res = yield robot.vehicle.goto(*goal)
        travel += res.distance_m
        if d01 is None:
            d01 = res.distance_m
        if not res.reached and res.reason == "battery empty":
            status = "aborted: battery empty"
            break
        result = yield env.process(bearing_fn(env, robot, tag.frequency_mhz))
        durations.append(result.duration_s)
        used = None
        if result.ok:
            sxy = (result.sensor_pose.x_m, result.sensor_pose.y_m)
            if relinearize:  # the filter step starts from the re-linearized fix
                est = new_filter(np.asarray(fix_mean, dtype=float), np.asarray(fix_cov, dtype=float))
            sig = _sigma_eff(params, sxy, est.estimate())
            upd = est.update(result.z_rad, sxy, sigma_rad=sig, ambiguous=True)
            used = upd.z_used_rad
            if upd.accepted:
                n_ok += 1
                zs.append(result.z_rad)
                sensors.append(sxy)
                sigmas.append(sig)
            else:
                n_gated += 1
                ctx.log(f"{name}: {tag.name}: bearing gated ({upd.reason})", level="warn", robot=name)
            streak, shrink = 0, 1.0
        else:
            n_failed += 1
            streak += 1
            shrink *= 0.5
        ctx.record_bearing(robot, tag, result, used_rad=used)
        if result.ok and est.ready and upd.accepted:
            fix_mean, fix_cov, fix_method = est.estimate(), est.covariance(), f"{est.name} beta-cautious"
            if relinearize:
                b = solve_batch(zs, np.array(sensors), np.array(sigmas), ambiguous=True, x0=est.estimate(),
                                prior_mean=m0, prior_cov=P0)
                if b.ok:
                    fix_mean, fix_cov, fix_method = b.estimate_xy_m, b.cov_m2, f"{est.name} beta-cautious, batch MAP"
            ctx.record_estimate(tag, fix_mean, fix_cov, len(zs), fix_method)
        if streak >= params.max_failed:
            status = "discarded" if n_ok == 0 else "failed_bearings"
            break
    if status == "localized" and not zs:  # the prior already met the target
        ctx.record_estimate(tag, fix_mean, fix_cov, 0, "prior")
    elapsed = env.now - t0
    final = _sigma_major(fix_cov)
    bound = bn = tm = None
    if durations:
        tm = float(np.mean(durations))
    if target < sigma0 and tm is not None:
        g = target / sigma0
        bn = B.n_measurements(params.beta, g, params.sigma_rad)
        bound = bn * tm + (B.c_dist(params.beta, g, params.sigma_rad) * sigma0 + (d01 or 0.0)) / speed_mps
    return LocalizeResult(tag.name, status, n_ok, n_failed, n_gated, float(elapsed), travel, d01 or 0.0, sigma0,
                          target, final, bound, bn, tm, (float(fix_mean[0]), float(fix_mean[1])),
                          np.asarray(fix_cov).tolist(), moved)

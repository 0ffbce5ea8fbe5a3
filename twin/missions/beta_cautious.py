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
* a failed bearing (nothing heard, flat sweep) is retried from halfway in (down to half
  the stand-off ``min_range_m``: a deep tag is heard only close), or, when that floor
  keeps the retry from moving in (it would be the failed spot again), from the other
  Eq 5.7 candidate across the estimate; a tag whose first ``max_failed`` bearings all
  fail is discarded (the interference of 8.4).

Each run reports its time next to its Theorem 5.1 bound N t_m + (C_dist sigma_0 +
D(s_0, s_1)) / v (``twin.bounds``), with t_m the mean observed bearing time and v the
speed the robot really drove (distance / driving time). Units: metres, seconds, radians.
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
    sigma_rad: float = math.pi / 12  # bearing noise sigma_s the estimators assume (thesis: 15 deg)
    max_measurements: int = 12
    max_failed: int = 3  # consecutive failed bearings before giving up
    max_range_fraction: float = 0.8  # of the estimated sensing radius
    # stand-off: never plan closer to the estimate than this, 4 x the GPS sigma (its error
    # at the range, sigma_pos / r, at most 14 deg).  Nearer, the exact posterior of the
    # bearing spreads along its line through the spot instead of shrinking (at 7 m,
    # 20 deg, it grew after some bearings): measured over seeds 1-20, 7 m took 5.26
    # bearings a run on the default scenario and 4.17 on the winter one, 10 m (with the
    # retries below) 5.10 and 3.80, and ended within Theorem 5.1 in 98.5 % of winter runs
    # against 90.3 % (benchmarks/bench_consistency.py, README 'consistency')
    min_range_m: float = 10.0
    gate_nis: float | None = 10.827566170662733  # EKF innovation gate (chi2(1) 99.9%), final_fix "ekf" only
    position_sigma_m: float = 2.5  # per-axis error of the sensor position (GPS, thesis 7.2.2)
    position_tau_s: float = 60.0  # its Gauss-Markov correlation time (thesis 7.2.2)
    common_sigma_rad: float = math.radians(2.0)  # a bearing error shared by all bearings (compass bias)
    alpha: float = 0.01  # chi-square test of the fix's residual: inconsistent below this p-value
    resolve_prob: float = 0.99  # the best mode's share of the posterior before a fix counts as resolved
    max_reject: int = 2  # bearings a fix may drop as inconsistent
    final_fix: str = "batch"  # "batch": consistent MAP over all bearings (Eq 3.13-3.14); "ekf": Algorithm 5.1 as is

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
        if self.position_tau_s <= 0:
            raise FieldError("position_tau_s", "must be positive")
        if self.common_sigma_rad < 0:
            raise FieldError("common_sigma_rad", "must be >= 0")
        if not 0.0 < self.alpha < 1.0:
            raise FieldError("alpha", "must be in (0, 1)")
        if not 0.5 <= self.resolve_prob < 1.0:
            raise FieldError("resolve_prob", "must be in [0.5, 1)")
        if self.max_reject < 0:
            raise FieldError("max_reject", "must be >= 0")
        if self.final_fix not in ("batch", "ekf"):
            raise FieldError("final_fix", "must be 'batch' or 'ekf'")


@dataclass
class LocalizeResult:
    """One run of beta-cautious on one tag (seconds, metres)."""

    tag: str
    status: str  # "localized", "discarded", "max_measurements", "failed_bearings", "aborted: ..."
    n_bearings: int  # in the final fix
    n_failed: int
    n_gated: int  # taken but left out of the fix (gated, or rejected as inconsistent)
    time_s: float
    travel_m: float
    d_s0_s1_m: float
    sigma0_m: float
    target_sigma_m: float
    final_sigma_m: float
    bound_s: float | None  # Theorem 5.1 at ``localization["bound_inputs"]`` + t_m per failed or outside bearing
    bound_n: int | None
    t_m_s: float | None  # mean bearing time used in the bound
    mean_xy_m: tuple[float, float] | None = None
    cov_m2: list[list[float]] | None = None
    moved: list[dict] = field(default_factory=list)  # planned -> used location and why
    localization: dict = field(default_factory=dict)  # the summary's record (``theorem_5_1_record``)

    @property
    def bound_ok(self) -> bool | None:
        return self.localization.get("within_bound")

    def describe(self) -> str:
        b = "" if self.bound_s is None else (f"; {self.time_s:.0f} s vs Theorem 5.1 bound {self.bound_s:.0f} s"
                                            f" ({'within' if self.bound_ok else 'OVER'})")
        return f"{self.status}: {self.n_bearings} bearings, {self.n_failed} failed{b}"


def _sigma_major(cov) -> float:
    c = np.asarray(cov, dtype=float)
    return math.sqrt(max(float(np.linalg.eigvalsh(0.5 * (c + c.T))[-1]), 0.0))


def theorem_5_1_record(*, beta: float, sigma0_m: float, target_sigma_m: float, sigma_rad: float, d_s0_s1_m: float,
                       t_m_s: float | None, speed_mps: float, n_bearings: int, n_failed: int, time_s: float,
                       n_outside: int = 0,
                       travel_m: float, drive_s: float, status: str, facts: dict) -> dict:
    """The summary's ``localization`` record of one beta-cautious run.

    ``bound_s`` is Theorem 5.1 (``twin.bounds.beta_cautious_bounds(**bound_inputs).T_upper_s``,
    i.e. ``twin bounds beta-cautious`` at ``bound_inputs``) plus ``t_m_s`` for every failed
    bearing and for every bearing outside the theorem's algorithm (``n_outside``: taken
    while both halves were open, so planned from a mixture rather than one EKF hypothesis,
    or left out of the fix as inconsistent; the theorem's EKF does neither).  In
    ``bound_inputs``: ``gamma`` = target / sigma_0, ``sigma_rad`` the bearing sigma of
    Lemma 5.2 for the least informative bearing the run's estimator could take
    (``twin.bounds.lemma_5_2_sigma_rad``: GPS and compass error, stand-off),
    ``r0_m`` the distance driven to the first measurement location (the D(s_0, s_1) that
    ``twin bounds`` takes hat r_0 for), ``t_m_s`` the mean time of every bearing taken.
    ``speed_mps`` the speed the robot drove at (distance / driving time).  ``facts``
    (counts: rejected, unresolved, capped, off_water, standoff, retries, other_side; and
    ``sigma_after_m``, the fix's 1-sigma after each bearing taken) explain a run over
    its bound in ``why_over``."""
    rec = {"bearings": int(n_bearings), "bearings_failed": int(n_failed), "bearings_outside": int(n_outside),
           "time_s": float(time_s), "status": status,
           "bound_s": None, "within_bound": None, "why_over": None, "bound_inputs": None}
    if t_m_s is None:
        rec["why_over"] = "no bearing was taken: no bound"
        return rec
    gamma = target_sigma_m / sigma0_m if sigma0_m > 0 else 1.0
    inputs = {"beta": float(beta), "gamma": float(gamma), "sigma_rad": float(sigma_rad), "sigma0_m": float(sigma0_m),
              "r0_m": float(d_s0_s1_m), "t_m_s": float(t_m_s), "speed_mps": float(speed_mps)}
    rec["bound_inputs"] = inputs
    if not 0.0 < gamma < 1.0:
        rec["why_over"] = f"the prior (sigma_0 = {sigma0_m:.1f} m) already met the target: Theorem 5.1 does not apply"
        return rec
    if not sigma_rad < B.sigma_beta_rad(beta):
        rec["why_over"] = (f"the bearing sigma used ({math.degrees(sigma_rad):.1f} deg) is not below sigma_beta "
                           f"({math.degrees(B.sigma_beta_rad(beta)):.1f} deg): Theorem 5.1 does not apply")
        return rec
    b = B.beta_cautious_bounds(**inputs)
    bound = b.T_upper_s + (n_failed + n_outside) * t_m_s
    rec["bound_s"] = float(bound)
    rec["bound_n"] = int(b.N)
    within = time_s <= bound * (1.0 + 1e-12)
    rec["within_bound"] = bool(within)
    if within:
        return rec
    why = []
    n_taken = n_bearings + facts.get("rejected", 0)
    if n_taken > b.N + n_outside:
        extra = [f"{facts[k]} {txt}" for k, txt in (("rejected", "left out as inconsistent with the fix"),
                                                     ("unresolved", "taken while both halves were open"))
                 if facts.get(k)]
        hist = facts.get("sigma_after_m") or []
        if len(hist) >= b.N:  # what the fix held when Lemma 5.3 said it would be done
            extra.append(f"after {b.N} the fix's 1-sigma was {hist[b.N - 1]:.1f} m against the {target_sigma_m:.1f} m "
                         f"target: its bearings gained less than Lemma 5.2's factor at "
                         f"{math.degrees(sigma_rad):.1f} deg (the posterior, not the EKF's linearization)")
        why.append(f"{n_taken} bearings against Lemma 5.3's N = {b.N}"
                   + (f" + {n_outside} outside the theorem" if n_outside else "")
                   + (f" ({'; '.join(extra)})" if extra else ""))
    allowed = b.D_upper_m
    if travel_m > allowed:
        extra = [f"{facts[k]} {txt}" for k, txt in (("off_water", "location(s) moved onto the water"),
                                                     ("capped", "range(s) capped at the sensing radius"),
                                                     ("standoff", "range(s) raised to the stand-off"),
                                                     ("retries", "retried closer after a failed bearing"),
                                                     ("other_side", "retried across the estimate after a failed "
                                                                    "bearing that could not move in"))
                 if facts.get(k)]
        why.append(f"drove {travel_m:.0f} m against C_dist sigma_0 + D(s0,s1) = {allowed:.0f} m"
                   + (f" ({', '.join(extra)})" if extra else ""))
    slow = drive_s - travel_m / speed_mps
    if slow > 1.0:
        why.append(f"driving took {drive_s:.0f} s, {slow:.0f} s more than distance / cruise speed (turns, "
                   f"acceleration, routing)")
    if status != "localized":
        why.append(f"stopped: {status}")
    rec["why_over"] = "; ".join(why) or (f"{time_s:.0f} s against {bound:.0f} s: bearings took longer than "
                                         f"{n_taken + n_failed} x t_m, or the slack of a bound met by the "
                                         f"count was spent on driving")
    return rec


def localize(env, robot, ctx, tag, prior_mean, prior_cov, params: BetaCautiousParams, water,
             sensing_radius_m: float | None = None, can_continue: Callable[[tuple[float, float]], str | None] | None = None,
             bearing_fn=None, speed_mps: float = 1.0):
    """SimPy process: Algorithm 5.1 on ``tag`` (``TagInfo``). Value: ``LocalizeResult``.

    ``water`` is a ``twin.physics.navigation.WaterMap``; ``can_continue(next_xy)``
    returns a reason to stop (battery reserve, time) or None; ``bearing_fn(env, robot,
    frequency_mhz)`` is the bearing process (default ``twin.bearing.measure_bearing``).

    The sensor position error (``position_sigma_m``, GPS) is part of the model: it adds
    sigma_pos^2 I to the covariance the range constraint sees (so S <= sigma_beta^2 still
    holds, Lemma 5.1) and sigma_pos^2 / r^2 to each bearing's variance, r the range to the
    current iterate of the fix.

    With ``final_fix="batch"`` (the default) the fix is ``twin.estimation.consistent_fix``
    of the prior and every bearing: each mode of the ambiguous set is found (the
    ``mission.estimator`` filter, run alongside, supplies start points; the MH-EKF and
    GSF their hypotheses), the residual is tested against chi-square and up to
    ``max_reject`` inconsistent bearings are dropped.  The reported estimate and
    covariance are the moments of the exact posterior of the prior and the kept bearings
    (``twin.estimation.grid_posterior``: both halves of every bearing, the position error
    at every range), not the batch MAP's linearized covariance, which claims metres for a
    fix from a few nearby bearings.  The next location is planned from that posterior
    (it holds the unresolved hypotheses), never closer than ``min_range_m`` to the
    estimate, and the tag is declared localized only when the posterior's 1-sigma is
    within ``precision_m`` (or gamma sigma_0) and the MAP fix is consistent with its
    bearings.
    ``final_fix="ekf"`` is Algorithm 5.1 as printed: the EKF plans and stops."""
    from twin.estimation import make_estimator, posterior_fix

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
    consistent = params.final_fix == "batch"
    est_kw = {} if ctx.estimator == "batch" or consistent else {"gate_nis": params.gate_nis}
    est = make_estimator(ctx.estimator, prior_mean=m0, prior_cov=P0, sigma_rad=params.sigma_rad,
                         position_sigma_m=params.position_sigma_m, **est_kw)
    pos_var = params.position_sigma_m**2 * np.eye(2)
    zs, sensors, times = [], [], []
    fix_mean, fix_cov, fix_method = m0, P0, "prior"
    fix_sigma = sigma0  # _sigma_major(fix_cov), found once per fix
    plan_mean, plan_cov, plan_sigma = m0, P0, sigma0
    cf = None
    trusted = True  # the fix is consistent with its bearings
    resolved = True  # one mode of the bearings' halves holds the posterior
    n_ok = n_failed = n_gated = streak = 0
    facts = {"rejected": 0, "unresolved": 0, "capped": 0, "off_water": 0, "standoff": 0, "retries": 0, "other_side": 0,
             "sigma_after_m": []}
    travel = drive_s = 0.0
    d01 = None
    durations: list[float] = []
    open_idx: set[int] = set()  # bearings taken while both halves were open (indices into zs)
    sigma_x_min = target  # the smallest major sd planned from (below the target only while untrusted)
    moved: list[dict] = []
    shrink = 1.0
    fail_r = None  # the range from the estimate of the last failed bearing's spot
    other_side = False  # retry from the other Eq 5.7 candidate, across the estimate
    status = "localized"
    name = robot.name
    while not (trusted and stop_reached(fix_cov, target)):
        if n_ok + n_gated >= params.max_measurements:
            status = "max_measurements"
            break
        pose = robot.vehicle.pose()
        here = (pose.x_m, pose.y_m)
        mean = np.asarray(plan_mean, dtype=float)
        xy, info = next_measurement_location(mean, np.asarray(plan_cov) + pos_var, here, params.beta, params.sigma_rad)
        sigma_x_min = min(sigma_x_min, plan_sigma)
        why = f"beta-cautious {tag.name}: r = {info.range_m:.0f} m (Eq 5.7), closer candidate"
        if not resolved:
            why += f"; planned from the posterior of {len(cf.modes)} hypotheses"
        elif not trusted:
            why += "; planned from the posterior of a fix inconsistent with its bearings"
        r = info.range_m
        r_new = r * shrink
        # after a failed bearing the signal matters more than the GPS error at the range:
        # a retry may come in to half the stand-off (a deep tag is heard only close)
        floor = params.min_range_m * (1.0 if shrink == 1.0 else 0.5)
        if r_new < floor:
            r_new = floor
            if r < floor:
                facts["standoff"] += 1
                why += f"; stand-off {floor:.0f} m from the estimate"
        if sensing_radius_m is not None and r_new > params.max_range_fraction * sensing_radius_m:
            r_new = max(params.max_range_fraction * sensing_radius_m, floor)
            facts["capped"] += 1
            why += f"; range capped at {r_new:.0f} m (sensing radius {sensing_radius_m:.0f} m)"
        across = shrink < 1.0 and fail_r is not None and r_new >= fail_r * (1.0 - 1e-9)
        if across:
            # the floor (or the cap) keeps the retry from moving in: the same spot
            # would hear the same; the other candidate sees the tag from across the estimate
            other_side = not other_side
            facts["other_side"] += 1
            why += "; retried from the other side of the estimate (it cannot move in further)"
        if other_side:
            xy = np.asarray(info.candidates_xy_m[1 - info.chosen], dtype=float)
        if r_new != r and r > 0:
            xy = mean + (xy - mean) * (r_new / r)
            if shrink < 1.0 and not across:
                facts["retries"] += 1
                why += f"; moved in to {r_new:.0f} m after a failed bearing"
        planned = (float(xy[0]), float(xy[1]))
        goal = water.nearest_water_point(planned, from_xy=here)
        if math.dist(goal, planned) > 0.5:
            facts["off_water"] += 1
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
        t_drive = env.now
        res = yield robot.vehicle.goto(*goal)
        drive_s += env.now - t_drive
        travel += res.distance_m
        if d01 is None:
            d01 = res.distance_m
        if not res.reached and res.reason == "battery empty":
            status = "aborted: battery empty"
            break
        result = yield env.process(bearing_fn(env, robot, tag.frequency_mhz))
        durations.append(result.duration_s)
        used = None
        accepted = False
        if result.ok:
            sxy = (result.sensor_pose.x_m, result.sensor_pose.y_m)
            was_open = not resolved
            upd = est.update(result.z_rad, sxy, ambiguous=True)  # the filter adds the position error itself
            used = upd.z_used_rad
            if consistent or upd.accepted:
                accepted = True
                zs.append(result.z_rad)
                sensors.append(sxy)
                times.append(float(getattr(result.sensor_pose, "t_s", env.now)))
                facts["unresolved"] += int(was_open)
                if was_open:
                    open_idx.add(len(zs) - 1)
            else:
                n_gated += 1
                ctx.log(f"{name}: {tag.name}: bearing gated ({upd.reason})", level="warn", robot=name)
            streak, shrink, fail_r, other_side = 0, 1.0, None, False
        else:
            n_failed += 1
            streak += 1
            shrink *= 0.5
            fail_r = r_new
        if accepted and consistent:
            x0s = [fix_mean, est.estimate()]
            hyp = getattr(est, "hypotheses", None)
            if hyp is not None:
                x0s += [h.mean_xy_m for h in hyp()[:3]]
            # the reported fix: the moments of the exact posterior of the kept bearings (the
            # Laplace covariance of the batch MAP understates a fix from a few bearings)
            pf = posterior_fix(zs, np.array(sensors), params.sigma_rad, prior_mean=m0, prior_cov=P0,
                               position_sigma_m=params.position_sigma_m, times_s=times,
                               position_tau_s=params.position_tau_s, common_sigma_rad=params.common_sigma_rad,
                               x0s=x0s, alpha=params.alpha, resolve_prob=params.resolve_prob,
                               max_reject=params.max_reject)
            cf = pf.consistent
            for note in cf.notes:
                ctx.log(f"{name}: {tag.name}: {note}", level="warn", robot=name)
            n_ok, n_gated_fix = len(cf.kept), len(cf.rejected)
            fix_mean, fix_cov = pf.mean_xy_m, pf.cov_m2
            fix_sigma = _sigma_major(fix_cov)
            facts["sigma_after_m"].append(fix_sigma)
            resolved = cf.resolved
            trusted = cf.result.ok and cf.consistent
            plan_mean, plan_cov, plan_sigma = fix_mean, fix_cov, fix_sigma  # the posterior holds every hypothesis
            used = _half_towards(result.z_rad, sxy, fix_mean)
            fix_method = f"{est.name} beta-cautious, consistent posterior"
            why_not = None
            if not cf.result.ok:
                why_not = f"the batch fix is not usable ({cf.result.status})"
            elif not cf.consistent:
                why_not = (f"the fix is inconsistent with its bearings (residual p = {cf.p_value:.2g} after "
                           f"{len(cf.rejected)} rejected)")
            ctx.record_estimate(tag, fix_mean, fix_cov, n_ok, fix_method, untrusted=why_not)
            n_gated = n_gated_fix  # bearings left out of the fix
        elif accepted:
            n_ok += 1
            fix_mean, fix_cov, fix_method = est.estimate(), est.covariance(), f"{est.name} beta-cautious"
            fix_sigma = _sigma_major(fix_cov)
            plan_mean, plan_cov, plan_sigma = fix_mean, fix_cov, fix_sigma
            ctx.record_estimate(tag, fix_mean, fix_cov, n_ok, fix_method)
        ctx.record_bearing(robot, tag, result, used_rad=used)
        if streak >= params.max_failed:
            status = "discarded" if n_ok == 0 else "failed_bearings"
            break
    if status == "localized" and not zs:  # the prior already met the target
        ctx.record_estimate(tag, fix_mean, fix_cov, 0, "prior")
    elapsed = env.now - t0
    final = fix_sigma
    tm = float(np.mean(durations)) if durations else None
    # the bearing sigma of Lemma 5.2 for the least information one of this run's bearings
    # adds (planned at Eq 5.7 on the covariance plus the GPS error, or the stand-off, from
    # the smallest 1-sigma it planned from; weighed with the GPS error at that range and the
    # compass error): every bearing gains at least its factor, so N and C_dist at it hold.
    # (The largest sigma the batch fix gave a bearing is not it: a bearing 2 m from the
    # fix has a sigma of 50 deg and still fixes the position to sigma_pos.)
    model = {"sigma_s_rad": params.sigma_rad, "position_sigma_m": params.position_sigma_m,
             "common_sigma_rad": params.common_sigma_rad if consistent else 0.0,
             "min_range_m": params.min_range_m, "sigma_x_min_m": sigma_x_min}
    sigma_used = B.lemma_5_2_sigma_rad(params.beta, params.sigma_rad, sigma_x_min,
                                       **{k: model[k] for k in ("position_sigma_m", "common_sigma_rad", "min_range_m")})
    facts["rejected"] = n_gated
    # bearings outside the theorem's algorithm: planned from a mixture of both halves, or
    # left out of the fix as inconsistent (its EKF keeps one half and never tests either)
    n_outside = len(open_idx | set(cf.rejected if cf is not None else ()))
    # Theorem 5.1 bounds the distance; its time is that distance at the speed the robot
    # really drove (distance / driving time: turns and acceleration included), as t_m is
    # the time its bearings really took
    v_run = travel / drive_s if travel > 0.0 and drive_s > 0.0 else speed_mps
    rec = theorem_5_1_record(beta=params.beta, sigma0_m=sigma0, target_sigma_m=target, sigma_rad=sigma_used,
                             d_s0_s1_m=d01 or 0.0, t_m_s=tm, speed_mps=v_run, n_bearings=n_ok,
                             n_failed=n_failed, n_outside=n_outside, time_s=float(elapsed),
                             travel_m=travel, drive_s=drive_s, status=status, facts=facts)
    rec["tag"] = tag.name
    rec["lemma_5_2"] = model  # what bound_inputs.sigma_rad is (twin.bounds.lemma_5_2_sigma_rad of these)
    return LocalizeResult(tag.name, status, n_ok, n_failed, n_gated, float(elapsed), travel, d01 or 0.0, sigma0,
                          target, final, rec["bound_s"], rec.get("bound_n"), tm,
                          (float(fix_mean[0]), float(fix_mean[1])), np.asarray(fix_cov).tolist(), moved, rec)


def _half_towards(z_rad: float, sensor_xy, target_xy) -> float:
    """The half of the ambiguous bearing {z, z + pi} that points from ``sensor_xy``
    towards ``target_xy`` (the half a fix there used), rad."""
    zhat = math.atan2(float(target_xy[1]) - sensor_xy[1], float(target_xy[0]) - sensor_xy[0])
    d = math.remainder(z_rad - zhat, 2.0 * math.pi)
    return math.remainder(z_rad + (math.pi if abs(d) > 0.5 * math.pi else 0.0), 2.0 * math.pi)

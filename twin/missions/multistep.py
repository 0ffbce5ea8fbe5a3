"""MULTI-STEP (thesis Algorithm 7.1) in the world: n = 2k robots localize one tag together
over short-range links (section 7.2.2).

Every robot runs the same loop on what it knows (``twin.multirobot.sync.Knowledge``: its
own bearings and those it has received): the consistent batch MAP fix of all of them and
the prior (``twin.estimation.consistent_fix``, Eq 3.13-3.14, sensor position error
included; its covariance with the errors of nearby spots correlated, ``site_covariance``);
while its 1-sigma major axis is above ``mission.precision_m``, the region R
(3 sigma), x_d (``twin.multirobot.multistep.region_point``), one call of Algorithm 6.3
(``twin.multirobot.offline.communication_constrained``, for the information
``call_lambda`` asks), its own location (robots sorted by name; even indices above the
line s -> x_d, odd below), ``count`` bearings there, then the planned rendezvous, where
it waits until every peer has finished the step and holds what it holds (or
``rendezvous_wait_s``). The next start is
the centroid of the planned rendezvous points. Bearings go out over the comms model as
they are taken and are retried every ``retry_s`` (``twin.multirobot.sync.exchange``):
out of range they are dropped, and a robot plans from its own set until the rendezvous
merges them. Robots with the same knowledge compute the same plan; a robot that timed
out at a rendezvous plans from what it has.

Reported in the summary: ``rendezvous`` (one record per robot and step: where, when,
waited, synced) and ``final_estimate`` (the last merged fix: mean, covariance, bearings
and who took them), and under ``multistep`` each step's plan (as the first robot by name made
it), and per robot its own plan of every step and every estimate it made with the ids of
the bearings it used (robots that timed out at a rendezvous plan from different sets). Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.scenario.errors import FieldError

Point = tuple[float, float]


@dataclass
class MultiStepParams:
    tag: str | None = None  # the tag to localize; None: the scenario's first
    prior_xy_m: list[float] | None = None  # prior mean (the local search's circle, 8.4); None: required
    prior_sigma_m: float = 30.0  # prior 1-sigma per axis (circular)
    sigma_rad: float = math.radians(16.0)  # bearing sigma to plan and fix with (the twin's ~16 deg, README)
    t_m_s: float = 90.0  # planning time per bearing (24 steps of 3 s + servo: ~90 s)
    comm_range_m: float | None = None  # r_c of Algorithm 6.3; None: half the robots' link range
    step_gain: float | None = 10.0  # call_lambda: information per call vs known; None: lambda_d (as printed)
    max_steps: int = 6
    max_count: int = 4  # bearings per location at most
    max_failed: int = 3  # failed bearings in a row at one location before moving on
    retry_s: float = 15.0  # resend period of unsynced measurement sets
    rendezvous_wait_s: float = 300.0
    min_range_m: float = 10.0  # never measure nearer the estimate than this
    position_sigma_m: float = 2.5
    position_tau_s: float = 60.0
    common_sigma_rad: float = math.radians(2.0)
    site_corr: float = 0.75  # share of a bearing's error variance common to spots near each other (site multipath)
    site_corr_m: float = 15.0  # ... falling off as exp(-d / site_corr_m) with the distance d between spots
    alpha: float = 0.01
    resolve_prob: float = 0.99
    max_reject: int = 2
    return_home: bool = True

    def validate(self) -> None:
        if self.prior_xy_m is None or len(self.prior_xy_m) != 2:
            raise FieldError("prior_xy_m", "required: the prior mean of the tag, [x, y] m")
        for name in ("prior_sigma_m", "sigma_rad", "t_m_s", "retry_s", "rendezvous_wait_s"):
            if not getattr(self, name) > 0:
                raise FieldError(name, "must be positive")
        if self.comm_range_m is not None and not self.comm_range_m > 0:
            raise FieldError("comm_range_m", "must be positive or null")
        if self.step_gain is not None and not self.step_gain > 1:
            raise FieldError("step_gain", "must be above 1 or null")
        if self.max_steps < 1 or self.max_count < 1 or self.max_failed < 1:
            raise FieldError("max_steps", "max_steps, max_count and max_failed must be >= 1")
        if not 0.0 <= self.site_corr < 1.0 or not self.site_corr_m > 0:
            raise FieldError("site_corr", "site_corr must be in [0, 1) and site_corr_m positive")
        if self.min_range_m < 0 or self.position_sigma_m < 0:
            raise FieldError("min_range_m", "min_range_m and position_sigma_m must be >= 0")

    def check_scenario(self, scenario, builder) -> None:
        n = len(scenario.robots)
        if n < 2 or n % 2:
            raise builder.error(("robots",), f"multistep needs an even number of robots, 2 or more (got {n})")
        names = [t.name for t in scenario.tags]
        if self.tag is not None and self.tag not in names:
            raise builder.error(("mission", "params", "tag"), f"no tag {self.tag!r} (tags: {', '.join(names)})")
        if not names:
            raise builder.error(("tags",), "multistep needs a tag to localize")
        if self.comm_range_m is None:
            robots = {r.name for r in scenario.robots}
            if not any(lc.a in robots and lc.b in robots for lc in scenario.comms.links):
                raise builder.error(("comms", "links"), "multistep: no link between robots (set "
                                    "mission.params.comm_range_m, or add a link)")


def _comm_range(ctx, params: MultiStepParams) -> float:
    """r_c: the parameter, or half the shortest robot-to-robot link's range (the low-power
    link's 20 m range is lossy beyond about 10 m, thesis 7.2.2)."""
    if params.comm_range_m is not None:
        return params.comm_range_m
    from twin.physics.comms import PRESETS

    names = {r.name for r in ctx.robots}
    ranges = [lc.range_m if lc.range_m is not None else PRESETS[lc.kind].range_m
              for lc in ctx.scenario.comms.links if lc.a in names and lc.b in names]
    return 0.5 * min(ranges)


@dataclass
class _Shared:
    """Bookkeeping for the summary (not what the robots know: that is ``Knowledge``)."""

    steps: list = field(default_factory=list)  # as the first robot (by name) planned them
    plans: dict = field(default_factory=dict)  # robot -> [its own plan of every step]
    rendezvous: list = field(default_factory=list)
    estimates: dict = field(default_factory=dict)  # robot -> [records]
    final: dict | None = None


def _fix(know, params, prior_mean, prior_cov, x0):
    """``twin.estimation.posterior_fix`` of every bearing ``know`` holds (None without any), and those records."""
    from twin.estimation import posterior_fix

    recs = [know.records[i] for i in sorted(know.records)]
    if not recs:
        return None, recs
    fix = posterior_fix([r["z_rad"] for r in recs], np.array([r["sensor_xy_m"] for r in recs]), params.sigma_rad,
                        prior_mean=prior_mean, prior_cov=prior_cov, position_sigma_m=params.position_sigma_m,
                        times_s=[r["t_s"] for r in recs], position_tau_s=params.position_tau_s,
                        common_sigma_rad=params.common_sigma_rad, x0s=[x0], alpha=params.alpha,
                        resolve_prob=params.resolve_prob, max_reject=params.max_reject)
    return fix, recs


def site_covariance(cf, sensors_xy_m, prior_cov, site_corr: float, site_corr_m: float, common_sigma_rad: float
                    ) -> np.ndarray:
    """The fix's covariance with bearing errors correlated between nearby spots, m^2.

    The twin's (and a lake's) bearing error is mostly the site's multipath, the same for
    every bearing from one spot and alike over ~15 m (README "Bearing time against
    accuracy": ~14 of ~16 deg), so bearings from spots close together do not average
    it away. With H the bearing Jacobians at the fix, W = diag(1 / sigma_i^2) its
    weights (``sigma_used_rad``) and R_ij = sigma_i sigma_j site_corr exp(-d_ij /
    site_corr_m) + common_sigma^2 (i != j), R_ii = sigma_i^2, the sandwich
    F^-1 (H' W R W H + P0^-1) F^-1 with F = H' W H + P0^-1 (the prior independent)."""
    from twin.estimation.measurement import jacobian

    res = cf.result
    S = np.asarray(sensors_xy_m, dtype=float)[cf.kept]
    x = np.asarray(res.estimate_xy_m, dtype=float)
    sig = np.asarray(res.sigma_used_rad, dtype=float)
    if S.shape[0] == 0 or sig.shape[0] != S.shape[0]:
        return np.asarray(res.cov_m2, dtype=float)
    H = np.vstack([jacobian(p, x).reshape(1, 2) for p in S])
    w = 1.0 / sig**2
    d = np.hypot(S[:, None, 0] - S[None, :, 0], S[:, None, 1] - S[None, :, 1])
    R = np.outer(sig, sig) * site_corr * np.exp(-d / site_corr_m) + common_sigma_rad**2
    np.fill_diagonal(R, sig**2)
    P0i = np.linalg.inv(np.asarray(prior_cov, dtype=float))
    HW = H * w[:, None]
    F = HW.T @ H + P0i
    Fi = np.linalg.inv(F)
    P = Fi @ (HW.T @ R @ HW + P0i) @ Fi
    return 0.5 * (P + P.T)


def _robot(env, robot, ctx, params, index, know, shared, names, tag, water, r_c, bparams, done):
    from twin.bearing import measure_bearing
    from twin.multirobot.multistep import call_lambda, region_point
    from twin.multirobot.offline import communication_constrained

    n = len(names)
    prior_mean = np.asarray(params.prior_xy_m, dtype=float)
    prior_cov = params.prior_sigma_m**2 * np.eye(2)
    lam_d = 1.0 / ctx.precision_m**2
    homes = [r.home_xy_m for r in ctx.robots]
    start = (float(np.mean([h[0] for h in homes])), float(np.mean([h[1] for h in homes])))
    mean, cov = prior_mean, prior_cov
    speed = ctx.scenario.robot(robot.name).speed_mps
    mine = shared.estimates.setdefault(robot.name, [])

    def estimate(step, when):
        nonlocal mean, cov
        fix, recs = _fix(know, params, prior_mean, prior_cov, mean)
        if fix is None:
            return None
        # the reported fix: the moments of the exact posterior of the kept bearings (both
        # halves, the position error at every range; twin.estimation.posterior_fix), widened
        # by the site correlation of nearby spots as the sandwich widens the batch covariance
        cf, post = fix.consistent, fix.posterior
        sandwich = site_covariance(cf, [r["sensor_xy_m"] for r in recs], prior_cov, params.site_corr,
                                   params.site_corr_m, params.common_sigma_rad)
        laplace = np.asarray(cf.result.cov_m2, dtype=float)
        widen = max(1.0, float(np.trace(sandwich) / max(np.trace(laplace), 1e-12)))
        mean, cov = post.mean_xy_m, widen * post.cov_m2
        used = [recs[i]["id"] for i in cf.kept]
        cf.used_ids = used
        rec = {"step": step, "when": when, "t_s": float(env.now), "mean_xy_m": mean.tolist(), "cov_m2": cov.tolist(),
               "ok": bool(cf.ok), "used_ids": used, "rejected_ids": [recs[i]["id"] for i in cf.rejected]}
        mine.append(rec)
        return cf

    for step in range(params.max_steps):
        if float(np.linalg.eigvalsh(cov)[-1]) <= ctx.precision_m**2 and step > 0:
            break
        x_d, plan_from, far = region_point(start, mean, cov)
        plan = communication_constrained(plan_from, x_d, r_c, sigma_rad=params.sigma_rad,
                                         lambda_d=call_lambda(lam_d, cov, params.step_gain), t_m_s=params.t_m_s,
                                         speed_mps=speed, n=n)
        planned = {"step": step, "t_s": float(env.now), "start_xy_m": list(start), "x_d_xy_m": list(x_d),
                   "far": far, "plan": plan.as_dict()}
        shared.plans.setdefault(robot.name, []).append(planned)
        if index == 0:
            shared.steps.append(planned)
        loc = np.asarray(plan.locations[index][0])
        if math.dist(loc, mean) < params.min_range_m:  # stand-off from the estimate
            away = loc - mean if math.dist(loc, mean) > 0 else np.array([0.0, 1.0 if index % 2 == 0 else -1.0])
            loc = mean + away / np.linalg.norm(away) * params.min_range_m
        here = robot.vehicle.pose()
        goal = water.nearest_water_point((float(loc[0]), float(loc[1])), from_xy=(here.x_m, here.y_m))
        count = min(plan.counts[index][0], params.max_count)
        ctx.telemetry.emit("plan", env.now, robot=robot.name, next_xy_m=list(goal),
                           why=f"multistep step {step + 1}: Algorithm 6.3 from ({plan_from[0]:.0f}, {plan_from[1]:.0f}) "
                               f"against ({x_d[0]:.0f}, {x_d[1]:.0f}), {count} bearing(s)")
        res = yield robot.vehicle.goto(*goal)
        if not res.reached and res.reason == "battery empty":
            ctx.log(f"{robot.name}: battery empty", level="error", robot=robot.name)
            break
        taken = failed = 0
        while taken < count and failed < params.max_failed:
            sweep, on_sample = ctx.begin_sweep(robot, tag)
            result = yield env.process(measure_bearing(env, robot, tag.frequency_mhz, bparams, on_sample=on_sample))
            ctx.record_bearing(robot, tag, result, sweep_id=sweep, step=step)
            if not result.ok:
                failed += 1
                continue
            failed = 0
            taken += 1
            know.add_own({"step": step, "z_rad": float(result.z_rad),
                          "sensor_xy_m": [result.sensor_pose.x_m, result.sensor_pose.y_m],
                          "t_s": float(getattr(result.sensor_pose, "t_s", env.now))})
        estimate(step, "measured")
        meet = plan.rendezvous_xy_m[index]
        meet = water.nearest_water_point(meet, from_xy=goal)
        yield robot.vehicle.goto(*meet)
        t_arrive = env.now
        know.set_ready(step)
        while not know.met(step) and env.now - t_arrive < params.rendezvous_wait_s:
            yield env.timeout(1.0)
        synced = know.met(step)
        pose = robot.vehicle.pose()
        shared.rendezvous.append({"step": step, "robot": robot.name, "xy_m": [pose.x_m, pose.y_m],
                                  "planned_xy_m": list(plan.rendezvous_xy_m[index]), "t_arrive_s": float(t_arrive),
                                  "waited_s": float(env.now - t_arrive), "synced": bool(synced),
                                  "bearings_known": len(know.records)})
        if not synced:
            ctx.log(f"{robot.name}: rendezvous {step + 1}: not synced with every peer after "
                    f"{params.rendezvous_wait_s:g} s; planning from its own {len(know.records)} bearings",
                    level="warn", robot=robot.name)
        cf = estimate(step, "rendezvous")
        if cf is not None:
            why = None if cf.ok else "the fix is not consistent and resolved"
            ctx.record_estimate(tag, mean, cov, len(cf.kept), f"multistep batch MAP ({robot.name})", untrusted=why)
            shared.final = {"robot": robot.name, "step": step, "t_s": float(env.now), "mean_xy_m": mean.tolist(),
                            "cov_m2": cov.tolist(), "bearings": len(cf.kept), "ok": bool(cf.ok),
                            "bearings_by_robot": {nm: sum(1 for i in cf.used_ids if know.records[i]["robot"] == nm)
                                                  for nm in names}}
        start = (float(np.mean([p[0] for p in plan.rendezvous_xy_m])),
                 float(np.mean([p[1] for p in plan.rendezvous_xy_m])))
    done.succeed()
    if params.return_home:
        ctx.phase(robot.name, "return home")
        res = yield robot.vehicle.goto(*robot.home_xy_m)
        ctx.returned_home[robot.name] = res.reached
        if res.reached:
            ctx.dock(robot.name)
        else:
            ctx.log(f"{robot.name}: did not get home: {res.reason}", level="error", robot=robot.name)


def run(env, robots, ctx):
    """SimPy process: every robot's MULTI-STEP loop and its measurement exchange."""
    from twin.bearing import BearingParams
    from twin.multirobot.sync import Knowledge, exchange
    from twin.physics.navigation import water_map

    params: MultiStepParams = ctx.settings
    names = sorted(r.name for r in robots)
    by_name = {r.name: r for r in robots}
    tag = next(t for t in ctx.tags if params.tag in (None, t.name))
    water = water_map(ctx.water)
    r_c = _comm_range(ctx, params)
    shared = _Shared()
    ctx.report["multistep"] = shared
    knows = {nm: Knowledge(nm, [p for p in names if p != nm]) for nm in names}
    ctx.report["knowledge"] = knows
    ctx.phase(names[0], "multistep", f"{len(names)} robots, tag {tag.name}, r_c {r_c:.0f} m")
    dones, procs = [], []
    for i, nm in enumerate(names):
        done = env.event()
        stop = env.event()
        dones.append((done, stop))
        env.process(exchange(env, by_name[nm], knows[nm], params.retry_s, stop))
        bp = BearingParams.for_robot(ctx.scenario.robot(nm))
        procs.append(env.process(_robot(env, by_name[nm], ctx, params, i, knows[nm], shared, names, tag, water, r_c,
                                        bp, done)))
    yield env.all_of(procs)
    for _, stop in dones:
        stop.succeed()


def summary_sections(ctx, truth_xy=None) -> dict:
    """The summary's ``rendezvous``, ``final_estimate`` and ``multistep`` (see the module
    docstring); ``truth_xy`` (the simulation's tag truth) is not used."""
    shared = ctx.report.get("multistep")
    if shared is None:
        return {}
    knows = ctx.report["knowledge"]
    return {"rendezvous": list(shared.rendezvous), "final_estimate": shared.final,
            "multistep": {"steps": list(shared.steps),
                          "robots": {nm: {"plans": shared.plans.get(nm, []),
                                          "estimates": shared.estimates.get(nm, []),
                                          "own_ids": sorted(i for i in k.records if i not in k.received_ids),
                                          "received_ids": sorted(k.received_ids)} for nm, k in knows.items()}}}

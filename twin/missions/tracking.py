"""Following a swimming tag with bearings (thesis 12.1: moving targets), then beta-cautious once it stops.

One robot starts from a prior of the tag (where it was last known: ``prior_xy_m``,
``prior_sigma_m``) and repeats: forecast the tag to when the next bearing will be half
taken (``twin.estimation.tracking.TrackingFilter.forecast``), plan the measurement
location from that forecast as beta-cautious does (Eq 5.7, perpendicular to the major
axis, the closer candidate; the range held within [``standoff_m``, ``max_range_m``]),
drive there, take an ambiguous bearing, predict the filter to the middle of the sweep,
weight it by both halves, predict it on to now and report the estimate. A failed
bearing is information too: the tag is probably far
(``TrackingFilter.no_bearing``: a bearing rarely fails within ``hearing_range_m``,
always beyond ``hearing_limit_m``), and the next spot is ``standoff_m`` short of the
heaviest part of the cloud (``TrackingFilter.heaviest_sector``) rather than its mean. The filter's
process noise is the fish model's: q = ``twin.physics.fish.random_walk_q`` of
``speed_sigma_mps``, ``step_s`` and ``max_speed_mps``, and a drift velocity
(Ornstein-Uhlenbeck, ``drift_sigma_mps``, ``drift_tau_s``) for a fish swimming
somewhere.

When the drift speed estimate |E[u]| stays under ``stop_speed_mps`` for
``stop_hold_s`` (the tag stopped), the robot hands over to beta-cautious
(``twin.missions.beta_cautious.localize``, ``localization`` parameters) from the
tracker's estimate and covariance: its fix of a still tag is the mission's result.
``mode: beta-cautious`` skips the tracking (beta-cautious from the prior: the baseline
the tracker is compared with, ``benchmarks/bench_tracking.py``).

The summary's ``tracking`` section lists every estimate made of the tag (``source``:
``tracker`` or ``beta-cautious``) with its time, and for the tracker's the age of its
newest bearing (``age_s``, now minus the middle of that sweep) and the drift speed
estimate; a simulated run adds each estimate's ``error_m`` and ``nees`` against the truth
at the time it was made and sums them per source under ``lag`` (how far behind the
estimate is when it is reported). Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from twin.missions.beta_cautious import BetaCautiousParams
from twin.scenario.errors import FieldError

MODES = ("track", "beta-cautious")


@dataclass
class TrackingParams:
    tag: str | None = None  # the tag to follow; None: the scenario's first
    prior_xy_m: list[float] | None = None  # where the tag was last known, [x, y] m (required)
    prior_sigma_m: float = 30.0  # its 1-sigma per axis
    mode: str = "track"  # "beta-cautious": the baseline, beta-cautious from the prior
    sigma_rad: float = math.radians(16.0)  # bearing sigma the tracker assumes (the twin's ~16 deg, README)
    position_sigma_m: float = 2.5  # sensor position error (GPS), per axis
    speed_sigma_mps: float = 0.05  # the fish model: velocity sigma per axis of its random walk ...
    step_s: float = 60.0  # ... redrawn this often ...
    max_speed_mps: float | None = 0.5  # ... under this cap (carp cruise well under 0.5 m/s)
    drift_sigma_mps: float = 0.1  # sd of the fish's steady swim (drift velocity)
    drift_tau_s: float = 1800.0  # how long a drift lasts (its correlation time)
    outlier_prob: float = 0.02  # share of bearings that are multipath, not the tag
    particles: int = 4000
    beta: float = 0.1  # planning range of Eq 5.7 (P(tag behind the sensor) per bearing)
    standoff_m: float = 20.0  # never plan nearer the forecast than this
    max_range_m: float = 40.0  # nor farther (a bearing needs a strong peak: 1 m deep tags fail from ~60 m)
    stop_speed_mps: float = 0.05  # the tag counts as stopped below this drift speed ...
    stop_hold_s: float = 900.0  # ... held this long
    min_bearings: int = 6  # before a hand-over
    handover: bool = True  # False: track until max_bearings or the duration
    max_bearings: int = 120
    max_failed: int = 8  # failed bearings in a row before the tag counts as lost
    hearing_range_m: float = 40.0  # bearings fail with p_fail_near within this range of the tag, ...
    hearing_limit_m: float = 90.0  # ... always beyond this, linearly in between (swimming_carp: README)
    p_fail_near: float = 0.05
    localization: BetaCautiousParams = field(default_factory=BetaCautiousParams)
    return_home: bool = True

    def validate(self) -> None:
        if self.prior_xy_m is None or len(self.prior_xy_m) != 2:
            raise FieldError("prior_xy_m", "required: where the tag was last known, [x, y] m")
        if self.mode not in MODES:
            raise FieldError("mode", f"must be one of {', '.join(MODES)}, not {self.mode!r}")
        for name in ("prior_sigma_m", "sigma_rad", "step_s", "drift_tau_s", "standoff_m", "stop_hold_s"):
            if not getattr(self, name) > 0:
                raise FieldError(name, "must be positive")
        for name in ("position_sigma_m", "speed_sigma_mps", "drift_sigma_mps", "stop_speed_mps"):
            if not getattr(self, name) >= 0:
                raise FieldError(name, "must not be negative")
        if self.max_speed_mps is not None and not self.max_speed_mps > 0:
            raise FieldError("max_speed_mps", "must be positive or null")
        if not 0.0 <= self.outlier_prob < 1.0:
            raise FieldError("outlier_prob", "must be in [0, 1)")
        if not 0.0 < self.beta < 1.0:
            raise FieldError("beta", "must be in (0, 1)")
        if self.max_range_m < self.standoff_m:
            raise FieldError("max_range_m", "must not be below standoff_m")
        if self.particles < 100:
            raise FieldError("particles", "must be at least 100")
        if not 0 < self.hearing_range_m < self.hearing_limit_m:
            raise FieldError("hearing_limit_m", "must be above hearing_range_m, itself positive")
        if not 0.0 < self.p_fail_near <= 1.0:
            raise FieldError("p_fail_near", "must be in (0, 1]")
        if self.max_bearings < 1 or self.max_failed < 1 or self.min_bearings < 1:
            raise FieldError("max_bearings", "max_bearings, max_failed and min_bearings must be >= 1")
        self.localization.validate()

    def check_scenario(self, scenario, builder) -> None:
        names = [t.name for t in scenario.tags]
        if not names:
            raise builder.error(("tags",), "tracking needs a tag to follow")
        if self.tag is not None and self.tag not in names:
            raise builder.error(("mission", "params", "tag"), f"no tag {self.tag!r} (tags: {', '.join(names)})")
        if len(scenario.robots) != 1:
            raise builder.error(("robots",), f"tracking runs one robot (got {len(scenario.robots)})")


@dataclass
class _Report:
    """The controller's record for the summary (no truth in it)."""

    tag: str
    mode: str
    status: str = "running"
    updates: list = field(default_factory=list)  # the tracker's: t_s, t_bearing_s, age_s, speed_mps, ...
    handover: dict | None = None


def _filter(ctx, params: TrackingParams, robot_name: str):
    from twin import rng
    from twin.estimation.tracking import TrackingFilter
    from twin.physics.fish import random_walk_q

    q = random_walk_q(params.speed_sigma_mps, params.step_s, params.max_speed_mps)
    water = ctx.water
    shapely.prepare(water)  # the particles are tested against it every predict
    return TrackingFilter(params.prior_xy_m, params.prior_sigma_m**2 * np.eye(2), t_s=ctx.env.now, q_m2_s=q,
                          drift_sigma_mps=params.drift_sigma_mps, drift_tau_s=params.drift_tau_s,
                          max_speed_mps=params.max_speed_mps, sigma_rad=params.sigma_rad,
                          position_sigma_m=params.position_sigma_m, outlier_prob=params.outlier_prob,
                          n_particles=params.particles, in_water=lambda x, y: shapely.contains_xy(water, x, y),
                          rng=rng.stream(ctx.scenario.seed, "tracking", robot_name))


def _plan(f, params: TrackingParams, here, t_s: float):
    """The next measurement location for a bearing half taken at ``t_s`` (module docstring)."""
    from twin.missions.beta_cautious_core import next_measurement_location

    mean, cov = f.forecast(t_s)
    xy, info = next_measurement_location(mean, cov + params.position_sigma_m**2 * np.eye(2), here, params.beta,
                                         params.sigma_rad)
    r = min(max(info.range_m, params.standoff_m), params.max_range_m)
    return mean + (xy - mean) * (r / info.range_m), mean, r


def _track(env, robot, ctx, params: TrackingParams, tag, water, report: _Report):
    """SimPy process: the tracking loop; returns the estimate and covariance to hand over, or None."""
    from twin.bearing import BearingParams, measure_bearing

    rc = ctx.scenario.robot(robot.name)
    bp = BearingParams.for_robot(rc)
    speed = float(rc.speed_mps)
    f = _filter(ctx, params, robot.name)
    t_m = 90.0  # a bearing's time until one is measured (24 steps of ~3 s and the servo)
    slow_since = None
    streak = n_ok = taken = 0
    while taken < params.max_bearings:
        pose = robot.vehicle.pose()
        here = (pose.x_m, pose.y_m)
        xy, mean, r = _plan(f, params, here, env.now + t_m / 2)
        xy, mean, r = _plan(f, params, here, env.now + math.dist(here, xy) / speed + t_m / 2)  # where it will be
        if streak:  # nothing heard: the cloud is a ring around the last spot; head for its heaviest part
            mean = f.heaviest_sector(here)
            away = np.asarray(here) - mean
            xy = mean + away / max(float(np.hypot(*away)), 1e-9) * params.standoff_m
            r = params.standoff_m
        goal = water.nearest_water_point((float(xy[0]), float(xy[1])), from_xy=here)
        left = ctx.duration_s - env.now
        if left < 2 * t_m or robot.battery.state().soc <= rc.battery.reserve_soc:
            report.status = "stopped: " + ("duration" if left < 2 * t_m else "battery reserve")
            return None
        ctx.telemetry.emit("plan", env.now, robot=robot.name, next_xy_m=list(goal),
                           why=f"tracking {tag.name}: r = {r:.0f} m from the forecast ({mean[0]:.0f}, {mean[1]:.0f})")
        res = yield robot.vehicle.goto(*goal)
        if not res.reached and res.reason == "battery empty":
            report.status = "aborted: battery empty"
            return None
        sweep, on_sample = ctx.begin_sweep(robot, tag)
        result = yield env.process(measure_bearing(env, robot, tag.frequency_mhz, bp, on_sample=on_sample))
        taken += 1
        t_m = 0.5 * t_m + 0.5 * result.duration_s
        if not result.ok:
            ctx.record_bearing(robot, tag, result, sweep_id=sweep)
            streak += 1
            f.no_bearing((result.sensor_pose.x_m, result.sensor_pose.y_m), params.hearing_range_m,
                         params.hearing_limit_m, params.p_fail_near, t_s=result.t_start_s + 0.5 * result.duration_s)
            f.predict(env.now)
            if streak >= params.max_failed:
                report.status = f"lost: {streak} failed bearings in a row ({result.reason})"
                return None
            continue
        streak = 0
        t_b = result.t_start_s + 0.5 * result.duration_s
        sxy = (result.sensor_pose.x_m, result.sensor_pose.y_m)
        upd = f.update(result.z_rad, sxy, ambiguous=True, t_s=t_b)
        ctx.record_bearing(robot, tag, result, used_rad=upd.z_used_rad, sweep_id=sweep)
        f.predict(env.now)
        if upd.accepted:
            n_ok += 1
        mean, cov = f.estimate(), f.covariance()
        u, pu = f.drift()
        drift = float(np.hypot(*u))
        ctx.record_estimate(tag, mean, cov, n_ok, "tracking particle filter")
        report.updates.append({"t_s": float(env.now), "t_bearing_s": float(t_b), "age_s": float(env.now - t_b),
                               "speed_mps": drift, "speed_sd_mps": math.sqrt(max(float(np.linalg.eigvalsh(pu)[-1]), 0)),
                               "sensor_xy_m": list(sxy), "range_m": float(math.dist(sxy, mean))})
        slow_since = (slow_since if slow_since is not None else env.now) if drift < params.stop_speed_mps else None
        if (params.handover and n_ok >= params.min_bearings and slow_since is not None
                and env.now - slow_since >= params.stop_hold_s):
            report.handover = {"t_s": float(env.now), "bearings": n_ok, "speed_mps": drift,
                               "slow_for_s": float(env.now - slow_since), "mean_xy_m": mean.tolist(),
                               "cov_m2": cov.tolist()}
            ctx.log(f"{robot.name}: {tag.name} stopped (drift {drift:.3f} m/s for {env.now - slow_since:.0f} s): "
                    f"beta-cautious from the tracker's estimate", robot=robot.name)
            return mean, cov
    report.status = f"max_bearings ({params.max_bearings})"
    return None


def run(env, robots, ctx):
    """SimPy process: track the tag, hand over to beta-cautious when it stops, come home."""
    from twin.missions.beta_cautious import localize
    from twin.physics.navigation import water_map

    params: TrackingParams = ctx.settings
    robot = robots[0]
    tag = next(t for t in ctx.tags if params.tag in (None, t.name))
    water = water_map(ctx.water)
    report = _Report(tag.name, params.mode)
    ctx.report["tracking"] = report
    speed = float(ctx.scenario.robot(robot.name).speed_mps)
    if params.mode == "track":
        ctx.phase(robot.name, "tracking", f"{tag.name} from ({params.prior_xy_m[0]:.0f}, {params.prior_xy_m[1]:.0f})")
        start = yield from _track(env, robot, ctx, params, tag, water, report)
    else:
        start = (np.asarray(params.prior_xy_m, dtype=float), params.prior_sigma_m**2 * np.eye(2))
    if start is not None:
        ctx.phase(robot.name, "localize", f"{tag.name}: beta-cautious")

        def can_continue(next_xy):
            return "duration" if ctx.duration_s - env.now < 300.0 else None

        res = yield env.process(localize(env, robot, ctx, tag, start[0], start[1], params.localization, water,
                                         can_continue=can_continue, speed_mps=speed))
        ctx.localizations.append(dict(res.localization, robot=robot.name))
        report.status = ("handed over; beta-cautious " if params.mode == "track" else "beta-cautious ") + res.status
    if params.return_home:
        ctx.phase(robot.name, "return home")
        res = yield robot.vehicle.goto(*robot.home_xy_m)
        ctx.returned_home[robot.name] = res.reached


def _lag(rows) -> dict:
    err = [r["error_m"] for r in rows if r.get("error_m") is not None]
    nees = [r["nees"] for r in rows if r.get("nees") is not None]
    age = [r["age_s"] for r in rows if r.get("age_s") is not None]
    out = {"estimates": len(rows)}
    if err:
        out.update(median_error_m=float(np.median(err)), max_error_m=float(np.max(err)),
                   final_error_m=float(err[-1]))
    if nees:
        out.update(mean_nees=float(np.mean(nees)), share_nees_above_5_99=float(np.mean(np.array(nees) > 5.991)))
    if age:
        out.update(median_age_s=float(np.median(age)), max_age_s=float(np.max(age)))
    return out


def summary_sections(ctx, truth_xy=None) -> dict:
    """The summary's ``tracking`` section (module docstring); ``truth_xy(tag, t_s)``: the
    tag's true position then (simulation), for ``error_m``/``nees`` and ``lag``."""
    report: _Report | None = ctx.report.get("tracking")
    if report is None:
        return {}
    by_t = {u["t_s"]: u for u in report.updates}
    rows = []
    for e in ctx.estimate_history:
        if e["tag"] != report.tag:
            continue
        row = {"t_s": e["t_s"], "source": "tracker" if e["method"].startswith("tracking") else "beta-cautious",
               "mean_xy_m": e["mean_xy_m"], "cov_m2": e["cov_m2"], "untrusted": e["untrusted"]}
        if row["source"] == "tracker":
            row.update({k: v for k, v in by_t.get(e["t_s"], {}).items() if k != "t_s"})
        if truth_xy is not None:
            truth = np.asarray(truth_xy(report.tag, e["t_s"]), dtype=float)
            d = np.asarray(e["mean_xy_m"]) - truth
            row["true_xy_m"] = truth.tolist()
            row["error_m"] = float(np.hypot(*d))
            P = np.asarray(e["cov_m2"], dtype=float)
            row["nees"] = float(d @ np.linalg.solve(P, d)) if np.linalg.det(P) > 0 else None
        rows.append(row)
    lag = {src: _lag([r for r in rows if r["source"] == src]) for src in ("tracker", "beta-cautious")
           if any(r["source"] == src for r in rows)}
    status = "stopped by the time limit" if report.status == "running" else report.status
    return {"tracking": {"tag": report.tag, "mode": report.mode, "status": status,
                         "handover": report.handover, "lag": lag if truth_xy is not None else None,
                         "estimates": rows}}

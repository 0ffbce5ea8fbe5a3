"""The scripted mission: visit waypoints, take a bearing on every tag heard at each, and
estimate each tag from all its bearings (the scenario's estimator, batch least squares
by default, Eq 3.13-3.14). A baseline and a smoke test of the whole chain; the
deployment controllers of chapters 5 and 8 choose where to measure instead.

Device failures do not end the mission: a failed bearing (servo stall, silent receiver)
is logged and the next one taken; a lost vehicle link holds the vehicle, reports, and
retries the waypoint every ``link_retry_s`` for ``link_wait_s`` before ending the mission.
Resumable: a ``checkpoint`` before each waypoint and after each bearing; resumed, it
feeds the journaled bearings to its estimators and continues from the last checkpoint,
skipping bearings already taken there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from twin.devices import DeviceError, GotoResult
from twin.scenario.errors import FieldError

RESUMABLE = True  # twin run --resume JOURNAL continues from the last checkpoint

Point = tuple[float, float]

MAX_LAPS = 10_000  # a day at a few minutes a lap; the battery or the duration ends it sooner
MIN_LINK_RETRY_S = 0.1  # shorter retries would not advance the clock (and a real link needs longer)


@dataclass
class VisitParams:
    """How ``visit`` listens and takes bearings at each waypoint and rides out a lost link."""

    scan_dwell_s: float = 2.5  # listen per frequency at a waypoint (about 2 pulses at 1.1 Hz)
    max_bearings_per_waypoint: int = 20
    link_wait_s: float = 60.0  # vehicle link lost: hold, retrying this long before the mission ends
    link_retry_s: float = 10.0
    resume_radius_m: float = 10.0  # resumed mid-waypoint farther than this from it: drive back first

    def validate(self) -> None:
        if self.scan_dwell_s <= 0:
            raise FieldError("scan_dwell_s", "must be positive")
        if self.max_bearings_per_waypoint < 0:
            raise FieldError("max_bearings_per_waypoint", "must not be negative")
        if self.link_wait_s < 0 or self.link_retry_s < MIN_LINK_RETRY_S:
            raise FieldError("link_retry_s", f"link_retry_s must be at least {MIN_LINK_RETRY_S:g} s and "
                                             "link_wait_s not negative")


@dataclass
class ScriptedParams(VisitParams):
    waypoints: list[Point] = field(default_factory=list)  # metres; empty: 8 points on a ring inside the lake
    return_home: bool = True
    laps: int = 1  # times round the waypoints (until the battery reserve or the duration limit)

    def validate(self) -> None:
        super().validate()
        if not 1 <= self.laps <= MAX_LAPS:
            raise FieldError("laps", f"must be within 1-{MAX_LAPS:,}")

    def check_scenario(self, scenario, builder) -> None:
        from twin.scenario import lake_polygon

        water = lake_polygon(scenario)
        for i, (x, y) in enumerate(self.waypoints):
            if not shapely.contains_xy(water, x, y):
                raise builder.error(("mission", "params", "waypoints", i), f"waypoint ({x:g}, {y:g}) m is not on the water")


def default_waypoints(water, n: int = 8) -> list[Point]:
    """``n`` points on a ring at half the distance from the lake's centre to its shore."""
    c = water.representative_point()
    pts = []
    for k in range(n):
        a = 2 * np.pi * k / n
        far = max(water.exterior.hausdorff_distance(c), 1.0)
        ray = shapely.LineString([(c.x, c.y), (c.x + far * np.cos(a), c.y + far * np.sin(a))])
        hit = ray.intersection(water)
        seg = hit if hit.geom_type == "LineString" else max(getattr(hit, "geoms", [hit]), key=lambda g: g.length)
        p = seg.interpolate(0.5, normalized=True)
        if shapely.contains_xy(water, p.x, p.y):
            pts.append((p.x, p.y))
    return pts


def _scan(env, robot, ctx, dwell_s: float):
    """Process: listen on every tag's frequency; value: [(peak dBm, tag)], strongest first."""
    heard = []
    for tag in ctx.tags:
        try:
            listening = yield robot.receiver.listen(tag.frequency_mhz, dwell_s)
        except DeviceError as exc:
            ctx.log(f"{robot.name}: listening for {tag.name} failed: {type(exc).__name__}: {exc}", level="warn",
                    robot=robot.name)
            continue
        if listening.pulses:
            peak = max(p.rssi_dbm for p in listening.pulses)
            heard.append((peak, tag))
            out = ctx.outcomes[tag.name]
            if not out.detected:
                out.detected, out.reason = True, "detected, no fix yet"
            pose = robot.vehicle.pose()
            ctx.telemetry.emit("detection", env.now, robot=robot.name, tag=tag.name, frequency_mhz=tag.frequency_mhz,
                               rssi_dbm=peak, xy_m=[pose.x_m, pose.y_m])
    heard.sort(key=lambda h: -h[0])
    return heard


def _goto(env, robot, ctx, params: VisitParams, x: float, y: float, what: str):
    """Process: drive to (x, y); on a lost vehicle link hold, report and retry. Value: GotoResult."""
    res = yield robot.vehicle.goto(x, y)
    if res.reached or res.reason != "link lost":
        return res
    ctx.log(f"{robot.name}: {what} not reached: link lost: holding, retrying every {params.link_retry_s:g} s "
            f"for {params.link_wait_s:g} s", level="error", robot=robot.name)
    yield robot.vehicle.stop()
    t_end = env.now + params.link_wait_s
    while env.now < t_end:
        yield env.timeout(min(params.link_retry_s, t_end - env.now))
        res = yield robot.vehicle.goto(x, y)
        if res.reason != "link lost":
            ctx.log(f"{robot.name}: vehicle link back", robot=robot.name)
            return res
    return GotoResult(False, "link lost")


def feed_bearing(est, times_s: list[float], z_rad: float, sensor_xy_m, t_start_s: float):
    """One ok bearing into its tag's estimator, as the mission feeds it and a resume (or a
    test) replays it from the journal: the update, the bearing's start time (s) appended
    to ``times_s`` when accepted, and ``est.ready`` asked then. Asked after every bearing,
    live and replayed alike: the batch estimator warm-starts each solve from the one asked
    before, so with several modes its fix depends on when it was asked. Value:
    (UpdateResult, ready)."""
    upd = est.update(z_rad, sensor_xy_m, ambiguous=True)
    if upd.accepted:
        times_s.append(t_start_s)
    return upd, est.ready


@dataclass(frozen=True)
class Visited:
    estimators: dict  # tag name -> its estimator
    times_s: dict[str, list[float]]  # tag name -> start time of each bearing the estimator accepted


def run(env, robots, ctx):
    """SimPy process: the first robot visits the waypoints; the others stay at home."""
    robot = robots[0]
    params: ScriptedParams = ctx.settings
    waypoints = params.waypoints or default_waypoints(ctx.water)
    visited = yield env.process(visit(env, robot, ctx, params, waypoints, params.laps, "scripted"))
    if visited is not None and params.return_home:
        ctx.phase(robot.name, "return home")
        res = yield robot.vehicle.goto(*robot.home_xy_m)
        ctx.returned_home[robot.name] = res.reached


def visit(env, robot, ctx, params: VisitParams, waypoints, laps: int, label: str, make_estimator=None,
          provisional: str | None = None):
    """SimPy process: ``robot`` visits ``waypoints`` ``laps`` times, scanning every tag's
    frequency at each and taking a bearing on each tag heard (at most
    ``params.max_bearings_per_waypoint``), each tag estimated by an estimator from
    ``make_estimator()`` (the scenario's by default) and each estimate recorded
    (``provisional``: as not trusted yet, for that reason). ``label`` names the phase and
    the plans. Checkpoints and resumes as the module says. Value: ``Visited`` (each tag's
    estimator, and the start times of the bearings it accepted), or None when the vehicle
    link stayed lost (the mission ends holding position)."""
    from twin.bearing import BearingParams, measure_bearing
    from twin.estimation import make_estimator as make

    n_steps = len(waypoints) * laps  # step i visits waypoints[i % len(waypoints)]
    tags = {t.name: t for t in ctx.tags}
    estimators = {t.name: make_estimator() if make_estimator else make(ctx.estimator) for t in ctx.tags}
    times: dict[str, list[float]] = {t.name: [] for t in ctx.tags}
    bparams = BearingParams.for_robot(ctx.scenario.robot(robot.name))
    reserve = ctx.scenario.robot(robot.name).battery.reserve_soc
    start, pending, done = 0, None, set()  # done: (step, tag) of bearings taken
    if ctx.resumed is not None:
        for rec in ctx.resumed.bearings:
            if rec.get("robot") != robot.name or rec.get("tag") not in estimators:
                continue
            if rec.get("step") is not None:
                done.add((rec["step"], rec["tag"]))
            if rec.get("ok"):
                feed_bearing(estimators[rec["tag"]], times[rec["tag"]], rec["z_rad"], tuple(rec["sensor_xy_m"]),
                             float(rec["t_s"]) - float(rec.get("duration_s") or 0.0))
        for name, est in estimators.items():  # an estimate the crash kept from the journal
            if est.ready and ctx.outcomes[name].n_bearings < len(est.measurements):
                ctx.record_estimate(tags[name], est.estimate(), est.covariance(), len(est.measurements), est.name,
                                    untrusted=provisional)
        state = ctx.resumed.state(robot.name)
        if state:
            with ctx.resumed.restoring(robot.name):
                start, pending = int(state["step"]), state.get("pending")
                if not 0 <= start <= n_steps:
                    raise ValueError(f"step {start} is not a step of the plan's {n_steps}")
                if pending is not None and not (isinstance(pending, list) and all(n in tags for n in pending)):
                    raise ValueError(f"pending: {pending!r:.40} is not a list of the scenario's tags")
        ctx.phase(robot.name, label, f"resumed at step {start + 1} of {n_steps}, "
                                     f"{len(ctx.resumed.bearings)} bearings from the journal")
    else:
        ctx.phase(robot.name, label, f"{len(waypoints)} waypoints, {laps} lap(s)")
    for i in range(start, n_steps):
        x, y = waypoints[i % len(waypoints)]
        what = f"waypoint {i + 1}"
        if pending is None:
            ctx.checkpoint(robot.name, i, {"step": i, "pending": None})
            if robot.battery.state().soc <= reserve:
                ctx.log(f"{robot.name}: battery at its {reserve:.0%} reserve: going home", level="warn", robot=robot.name)
                break
            ctx.telemetry.emit("plan", env.now, robot=robot.name, next_xy_m=[x, y],
                               why=f"{label} waypoint {i % len(waypoints) + 1}")
            res = yield env.process(_goto(env, robot, ctx, params, x, y, what))
            if not res.reached:
                if res.reason == "link lost":
                    ctx.log(f"{robot.name}: vehicle link still lost after {params.link_wait_s:g} s: holding, "
                            "mission ends", level="error", robot=robot.name)
                    return None
                ctx.log(f"{robot.name}: {what} not reached: {res.reason}", level="warn", robot=robot.name)
                if res.reason == "battery empty":
                    break
                continue
            heard = yield env.process(_scan(env, robot, ctx, params.scan_dwell_s))
            pending = [tag.name for _, tag in heard[: params.max_bearings_per_waypoint]]
        else:  # resumed at this waypoint: drive back first if the robot is elsewhere
            pose = robot.vehicle.pose()
            if not pose.fix or math.hypot(pose.x_m - x, pose.y_m - y) > params.resume_radius_m:
                res = yield env.process(_goto(env, robot, ctx, params, x, y, what))
                if not res.reached:
                    ctx.log(f"{robot.name}: {what} not reached: {res.reason}", level="warn", robot=robot.name)
                    pending = None
                    continue
        for k, name in enumerate(pending):
            if (i, name) in done or name not in tags:
                continue
            tag = tags[name]
            sweep, on_sample = ctx.begin_sweep(robot, tag)
            result = yield env.process(measure_bearing(env, robot, tag.frequency_mhz, bparams, on_sample=on_sample))
            est = estimators[tag.name]
            used = ready = None
            if result.ok:  # the start time as a resume computes it from the bearing record (t_s, duration_s)
                upd, ready = feed_bearing(est, times[tag.name], result.z_rad,
                                          (result.sensor_pose.x_m, result.sensor_pose.y_m),
                                          float(env.now) - float(result.duration_s))
                used = upd.z_used_rad
                if not upd.accepted:
                    ctx.log(f"{tag.name}: bearing gated ({upd.reason})", level="warn", robot=robot.name)
            else:
                ctx.log(f"{robot.name}: bearing on {tag.name} failed: {result.reason}", level="warn", robot=robot.name)
            ctx.record_bearing(robot, tag, result, used_rad=used, sweep_id=sweep, step=i,
                               checkpoint={"step": i, "pending": pending[k + 1:]})
            if ready:
                ctx.record_estimate(tag, est.estimate(), est.covariance(), len(est.measurements), est.name,
                                    untrusted=provisional)
            done.add((i, name))
        pending = None
    else:
        ctx.checkpoint(robot.name, n_steps, {"step": n_steps, "pending": None})
    return Visited(estimators, times)

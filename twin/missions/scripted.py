"""The scripted mission: visit waypoints, take a bearing on every tag heard at each, and
estimate each tag from all its bearings (the scenario's estimator, batch least squares
by default, Eq 3.13-3.14). A baseline and a smoke test of the whole chain; the
deployment controllers of chapters 5 and 8 choose where to measure instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from twin.scenario.errors import FieldError

Point = tuple[float, float]


@dataclass
class ScriptedParams:
    waypoints: list[Point] = field(default_factory=list)  # metres; empty: 8 points on a ring inside the lake
    return_home: bool = True
    scan_dwell_s: float = 2.5  # listen per frequency at a waypoint (about 2 pulses at 1.1 Hz)
    max_bearings_per_waypoint: int = 20
    laps: int = 1  # times round the waypoints (until the battery reserve or the duration limit)

    def validate(self) -> None:
        if self.scan_dwell_s <= 0:
            raise FieldError("scan_dwell_s", "must be positive")
        if self.laps < 1:
            raise FieldError("laps", "must be at least 1")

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


def run(env, robots, ctx):
    """SimPy process: the first robot visits the waypoints; the others stay at home."""
    from twin.bearing import BearingParams, measure_bearing
    from twin.estimation import make_estimator

    robot = robots[0]
    params: ScriptedParams = ctx.settings
    waypoints = params.waypoints or default_waypoints(ctx.water)
    estimators = {t.name: make_estimator(ctx.estimator) for t in ctx.tags}
    bparams = BearingParams.for_robot(ctx.scenario.robot(robot.name))
    reserve = ctx.scenario.robot(robot.name).battery.reserve_soc
    ctx.phase(robot.name, "scripted", f"{len(waypoints)} waypoints, {params.laps} lap(s)")
    for i, (x, y) in enumerate(waypoints * params.laps):
        if robot.battery.state().soc <= reserve:
            ctx.log(f"{robot.name}: battery at its {reserve:.0%} reserve: going home", level="warn", robot=robot.name)
            break
        ctx.telemetry.emit("plan", env.now, robot=robot.name, next_xy_m=[x, y], why=f"scripted waypoint {i % len(waypoints) + 1}")
        res = yield robot.vehicle.goto(x, y)
        if not res.reached:
            ctx.log(f"{robot.name}: waypoint {i + 1} not reached: {res.reason}", level="warn", robot=robot.name)
            if res.reason == "battery empty":
                break
            continue
        heard = []
        for tag in ctx.tags:
            listening = yield robot.receiver.listen(tag.frequency_mhz, params.scan_dwell_s)
            if listening.pulses:
                heard.append((max(p.rssi_dbm for p in listening.pulses), tag))
                out = ctx.outcomes[tag.name]
                if not out.detected:
                    out.detected, out.reason = True, "detected, no fix yet"
                ctx.telemetry.emit("detection", env.now, robot=robot.name, tag=tag.name,
                                   frequency_mhz=tag.frequency_mhz,
                                   rssi_dbm=max(p.rssi_dbm for p in listening.pulses),
                                   xy_m=[robot.vehicle.pose().x_m, robot.vehicle.pose().y_m])
        heard.sort(key=lambda h: -h[0])
        for _, tag in heard[: params.max_bearings_per_waypoint]:
            result = yield env.process(measure_bearing(env, robot, tag.frequency_mhz, bparams))
            est = estimators[tag.name]
            used = None
            if result.ok:
                upd = est.update(result.z_rad, (result.sensor_pose.x_m, result.sensor_pose.y_m), ambiguous=True)
                used = upd.z_used_rad
                if not upd.accepted:
                    ctx.log(f"{tag.name}: bearing gated ({upd.reason})", level="warn", robot=robot.name)
            ctx.record_bearing(robot, tag, result, used_rad=used)
            if result.ok and est.ready:
                ctx.record_estimate(tag, est.estimate(), est.covariance(), len(est.measurements), est.name)
    if params.return_home:
        ctx.phase(robot.name, "return home")
        res = yield robot.vehicle.goto(*robot.home_xy_m)
        ctx.returned_home[robot.name] = res.reached

"""GatherData (thesis 9.2): localize every tag inside known regions to a chosen
uncertainty U*, however many there are, with one planned tour.

Before the mission: PlaceSensors (Algorithm 9.1, ``twin.gather.placement``) over the
``regions`` clipped to the lake gives the covering points and three measurement
locations each (moved into reachable water where Algorithm 9.1 put them ashore, the
uncertainty they then achieve reported); an LKH tour (``twin.gather.tour``) from home
orders them; its cost is Eq 9.5 (travel routed around islands at the cruise speed plus
``tau`` per location) beside the Lemma 9.2 lower bound. The plan is journaled
(``gather_plan``) and drawn in the recording.

The mission (device interfaces only, ``twin.missions.scripted.visit``): drive the tour;
at each location the receiver scans every listed frequency and a bearing is taken on
each tag heard; every tag is batch-estimated (Eq 3.13-3.14) from all its bearings. At
the end each tag's uncertainty area ``pi sqrt(det P)`` (the measure of Eq 9.4) is
reported against U*: a fix above 5.5 U* (Lemma 9.1's bound) is not trusted. Resumable
like the scripted mission (the plan is recomputed, the same from the same scenario).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.missions.scripted import VisitParams
from twin.scenario.errors import FieldError

RESUMABLE = True  # twin run --resume JOURNAL continues from the last checkpoint

Point = tuple[float, float]

MAX_LOCATIONS = 20_000  # a square kilometre at U* = 16 m^2, sigma = 15 deg needs 13,572
MAX_REGION_VERTICES = 500


@dataclass
class GatherParams(VisitParams):
    regions: list[list[Point]] = field(default_factory=list)  # polygons (m) known to hold the tags
    u_star_m2: float = 20.0  # uncertainty threshold U* (m^2): the windy-day trial's (thesis 9.4.2)
    sigma_deg: float = 15.0  # bearing standard deviation the plan assumes (pi/12 on that day)
    measurement_s: float | None = None  # tau of Eq 9.5 per location; None: a scan plus a bearing per tag
    shore_margin_m: float = 2.0  # locations keep this much more than the vehicle's clearance from land
    max_locations: int = MAX_LOCATIONS
    # the error model of the final fix (as beta-cautious', thesis 7.2.2): GPS error of the spots
    position_sigma_m: float = 2.5  # per axis
    position_tau_s: float = 60.0  # its Gauss-Markov correlation time
    common_sigma_deg: float = 2.0  # a bearing error shared by all bearings (compass bias)
    return_home: bool = True

    def validate(self) -> None:
        super().validate()  # scan_dwell_s, max_bearings_per_waypoint, link handling
        if not self.regions:
            raise FieldError("regions", "GatherData needs at least one region (polygon of [x, y] m)")
        for i, reg in enumerate(self.regions):
            if not 3 <= len(reg) <= MAX_REGION_VERTICES:
                raise FieldError(f"regions[{i}]", f"a region needs 3-{MAX_REGION_VERTICES} points")
            if any(not (abs(x) <= 1e7 and abs(y) <= 1e7) for x, y in reg):
                raise FieldError(f"regions[{i}]", "a vertex is more than 1e7 m from the origin")
        if not 0 < self.u_star_m2 <= 1e6:
            raise FieldError("u_star_m2", "must be within (0, 1e6] m^2")
        if not 0.1 <= self.sigma_deg <= 45.0:
            raise FieldError("sigma_deg", "must be within [0.1, 45] deg")
        if self.measurement_s is not None and not 0 <= self.measurement_s <= 86_400:
            raise FieldError("measurement_s", "must be within [0, 86400] s")
        if not 0 <= self.shore_margin_m <= 1_000:
            raise FieldError("shore_margin_m", "must be within [0, 1000] m")
        if not 1 <= self.max_locations <= MAX_LOCATIONS:
            raise FieldError("max_locations", f"must be within 1-{MAX_LOCATIONS:,}")
        if not (0 <= self.position_sigma_m <= 1_000 and 0 < self.position_tau_s and 0 <= self.common_sigma_deg < 45):
            raise FieldError("position_sigma_m", "position_sigma_m within [0, 1000] m, position_tau_s positive and "
                                                 "common_sigma_deg within [0, 45) deg")

    def check_scenario(self, scenario, builder) -> None:
        from twin.gather.uncertainty import covering_radius_m
        from twin.scenario import lake_polygon

        area = 0.0
        for i, reg in enumerate(self.regions):
            poly = region_polygon([reg])
            if poly.is_empty or poly.intersection(lake_polygon(scenario)).area <= 0:
                raise builder.error(("mission", "params", "regions", i), "region does not overlap the lake")
            area += poly.intersection(lake_polygon(scenario)).area
        R = covering_radius_m(self.u_star_m2, math.radians(self.sigma_deg))
        # each covering point clears at least the disc of radius 2R - R/4 about it (Algorithm 9.1's
        # D(x, 2R) less the grid spacing), so the count is at most about area / (pi (7R/8)^2) + boundary ones
        estimate = 3 * int(area / (math.pi * (7 * R / 8) ** 2) + 1)
        if estimate > self.max_locations:
            raise builder.error(("mission", "params", "u_star_m2"),
                                f"about {estimate:,} measurement locations (over max_locations "
                                f"{self.max_locations:,}): raise u_star_m2 or cover less")


def region_polygon(regions):
    """The union of ``regions`` (lists of [x, y] m) as a valid shapely geometry."""
    import shapely
    from shapely.geometry import Polygon

    return shapely.union_all([shapely.make_valid(Polygon(r)) for r in regions])


@dataclass(frozen=True)
class GatherPlan:
    placement: object  # twin.gather.placement.Placement
    tour_xy_m: np.ndarray  # (n + 2, 2): home, the locations in visiting order, home
    length_m: float  # straight legs
    routed_m: float  # legs routed around islands
    measurement_s: float  # tau per location
    cost_s: float  # Eq 9.5: routed travel at cruise speed + n tau
    lower_bound_m: float  # Lemma 9.2 over the covering discs

    def summary(self) -> dict:
        """The plan's numbers; ``tour_over_lower_bound`` is the routed tour against Lemma 9.2's
        bound for the covering discs alone (the legs from home to the regions are not in it)."""
        return {**self.placement.summary(), "tour_length_m": self.length_m, "tour_routed_m": self.routed_m,
                "measurement_s": self.measurement_s, "cost_s": self.cost_s,
                "lemma_9_2_lower_bound_m": self.lower_bound_m,
                "tour_over_lower_bound": self.routed_m / self.lower_bound_m if self.lower_bound_m > 0 else None}


def bearing_time_s(robot_config) -> float:
    """Expected length of one bearing (s) of ``robot_config``: its sweep's angles times
    the dwell, plus the servo's steps between them (``twin.bearing``)."""
    from twin.bearing import BearingParams
    from twin.physics.servo import ServoModel

    bp = BearingParams.for_robot(robot_config)
    servo, sc = ServoModel(), robot_config.servo
    speed = servo.speed_rad_s if sc.speed_dps is None else math.radians(sc.speed_dps)
    settle = servo.settle_s if sc.settle_s is None else sc.settle_s
    n = len(servo.sweep_angles(servo.min_angle_rad, math.radians(bp.step_deg)))
    step_s = math.radians(bp.step_deg) / speed + settle
    return n * bp.dwell_s + (n - 1) * step_s


def plan_gather(params: GatherParams, lake, home_xy, speed_mps: float, measurement_s: float) -> GatherPlan:
    """PlaceSensors over ``params.regions`` in ``lake`` (shapely, m) and the tour from
    ``home_xy``; Eq 9.5 with ``measurement_s`` per location at ``speed_mps``."""
    from twin.gather.placement import place_sensors
    from twin.gather.tour import plan_tour, route_length_m, tsp_lower_bound_m
    from twin.physics.navigation import CLEARANCE_M, water_map

    water = water_map(lake)
    goals = water_map(lake, clearance_m=CLEARANCE_M + params.shore_margin_m)
    placement = place_sensors(region_polygon(params.regions), params.u_star_m2, math.radians(params.sigma_deg),
                              water=goals, start_xy=home_xy)
    if len(placement.locations_xy_m) > params.max_locations:
        raise ValueError(f"{len(placement.locations_xy_m):,} measurement locations, over max_locations "
                         f"{params.max_locations:,}")
    tour = plan_tour(home_xy, placement.locations_xy_m)
    xy = tour.xy(home_xy, placement.locations_xy_m)
    routed = route_length_m(xy, water)
    return GatherPlan(placement=placement, tour_xy_m=xy, length_m=tour.length_m, routed_m=routed,
                      measurement_s=measurement_s, cost_s=routed / speed_mps + (len(xy) - 2) * measurement_s,
                      lower_bound_m=tsp_lower_bound_m(len(placement.covering_xy_m), placement.disjoint_radius_m))


def uncertainty_area_m2(cov) -> float:
    """Area of the 1-sigma ellipse, ``pi sqrt(det P)`` (m^2; thesis 9.3)."""
    P = np.asarray(cov, dtype=float)
    return math.pi * math.sqrt(max(P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0], 0.0))


def _rings(geom) -> list[list[list[float]]]:
    import shapely

    out = []
    for poly in shapely.get_parts(geom):
        if poly.geom_type != "Polygon":
            continue
        for ring in (poly.exterior, *poly.interiors):
            out.append(np.asarray(ring.coords, dtype=float).tolist())
    return out


def final_fix(est, times_s, p: GatherParams):
    """The consistent batch fix (``twin.estimation.consistent_fix``) of the bearings an
    estimator holds (taken at ``times_s``), under ``p``'s error model: the GPS error of
    the spots, correlated in time, and a common bearing bias."""
    from twin.estimation import consistent_fix

    ms = est.measurements
    z = np.array([m.z_rad for m in ms])
    xy = np.array([[m.x_m, m.y_m] for m in ms])
    times = np.asarray(times_s, dtype=float) if len(times_s) == len(ms) else None
    return consistent_fix(z, xy, math.radians(p.sigma_deg), position_sigma_m=p.position_sigma_m,
                          times_s=times, position_tau_s=p.position_tau_s,
                          common_sigma_rad=math.radians(p.common_sigma_deg), x0s=[est.estimate()])


def run(env, robots, ctx):
    """SimPy process: the first robot gathers the bearings; the others stay at home."""
    import shapely

    from twin.estimation import make_estimator
    from twin.missions.scripted import visit

    robot = robots[0]
    p: GatherParams = ctx.settings
    rc = ctx.scenario.robot(robot.name)
    tau = p.measurement_s
    if tau is None:  # every listed frequency scanned, and (at most) a bearing on each
        tau = len(ctx.tags) * (p.scan_dwell_s + bearing_time_s(rc))
    home = tuple(robot.home_xy_m)
    plan = plan_gather(p, ctx.water, home, float(rc.speed_mps), tau)
    pl = plan.placement
    regions = shapely.intersection(region_polygon(p.regions), ctx.water)
    info = plan.summary()
    if ctx.telemetry.enabled:
        ctx.telemetry.emit("gather_plan", env.now, robot=robot.name, regions_xy_m=_rings(regions),
                           covering_xy_m=pl.covering_xy_m.tolist(), covered_radius_m=2.0 * pl.R_m,
                           locations_xy_m=pl.locations_xy_m.tolist(), planned_xy_m=pl.planned_xy_m.tolist(),
                           tour_xy_m=plan.tour_xy_m.tolist(), **{k: v for k, v in info.items()
                                                                  if isinstance(v, (int, float)) or v is None})
    moved = info["locations_moved"]
    ctx.phase(robot.name, "gather plan",
              f"{info['covering_points']} covering points, {info['locations']} locations"
              + (f" ({moved} moved into water, up to {info['max_moved_m']:.0f} m)" if moved else "")
              + f", tour {plan.routed_m:.0f} m (Lemma 9.2 bound {plan.lower_bound_m:.0f} m), "
              f"Eq 9.5 cost {plan.cost_s / 3600:.2f} h with tau {tau:.0f} s")
    if pl.fraction_above_bound > 0:
        ctx.log(f"{robot.name}: the locations as moved into water leave {100 * pl.fraction_above_bound:.1f} % of the "
                f"regions above 5.5 U* ({pl.bound_m2:.0f} m^2; worst {pl.u_max_m2:.0f} m^2)", level="warn",
                robot=robot.name)
    info["tags"] = {}
    ctx.sections["gather"] = info  # in the summary even when the duration limit ends the tour
    sigma = math.radians(p.sigma_deg)

    def make_est():
        return make_estimator("batch", sigma_rad=sigma, position_sigma_m=p.position_sigma_m)

    waypoints = [tuple(q) for q in plan.tour_xy_m[1:-1].tolist()]
    visited = yield env.process(visit(env, robot, ctx, p, waypoints, 1, "gather", make_estimator=make_est,
                                      provisional="provisional: the tour is not finished"))
    info["tour_end_s"] = float(env.now)  # mission time the tour ended (the same when resumed)
    for tag in ctx.tags:
        est = None if visited is None else visited.estimators.get(tag.name)
        if est is None or not est.ready:
            continue
        fix = final_fix(est, visited.times_s[tag.name], p)
        mean, cov, how = fix.result.estimate_xy_m, fix.result.cov_m2, "consistent batch MAP"
        if fix.result.ok and fix.consistent and not fix.resolved:  # near modes: their moment-matched mixture
            mean, cov = fix.mixture_mean_xy_m, fix.mixture_cov_m2
            how = f"consistent batch MAP, mixture of {len(fix.modes)} modes"
        area = uncertainty_area_m2(cov)
        why = None
        if not fix.result.ok:
            why = f"no usable fix ({fix.result.status})"
        elif not fix.consistent:
            why = f"the fix is inconsistent with its bearings (residual p = {fix.p_value:.2g})"
        elif area > pl.bound_m2:
            why = f"uncertainty area {area:.0f} m^2 above 5.5 U* = {pl.bound_m2:.0f} m^2"
        ctx.record_estimate(tag, mean, cov, len(fix.kept), f"gather: {how}", untrusted=why)
        info["tags"][tag.name] = {"area_m2": area, "area_over_u_star": area / p.u_star_m2,
                                  "within_5_5U": area <= pl.bound_m2, "trusted": why is None,
                                  "in_regions": bool(shapely.contains_xy(regions, float(mean[0]), float(mean[1]))),
                                  "bearings": len(est.measurements), "rejected": len(fix.rejected),
                                  "modes": len(fix.modes)}
        ctx.log(f"{tag.name}: uncertainty area {area:.1f} m^2 = {area / p.u_star_m2:.2f} U* from "
                f"{len(fix.kept)} bearings" + (f" ({why})" if why else ""), robot=robot.name)
    if visited is not None and p.return_home:
        ctx.phase(robot.name, "return home")
        res = yield robot.vehicle.goto(*robot.home_xy_m)
        ctx.returned_home[robot.name] = res.reached

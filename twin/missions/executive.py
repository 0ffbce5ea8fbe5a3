"""The executive: search, initialize and localize every tag, and come home (thesis ch 8, 5).

Each robot drives a boustrophedon coverage tour of its strip of the lake (or of
``regions``; with n robots the sweep lines are split into n strips of equal length) (``twin.missions.coverage``, the search of [16] in 8.1) while the
receiver scans the frequencies of the tags not yet localized. A detection (a pulse,
confirmed at rest with both antenna orientations) hands control to the local search
(``twin.missions.local_search``: drive on until the tag is heard steadily, then Four-Path,
or Twelve-Path for comparison, 8.2), whose
sensing circles give each tag of the aggregation a consistent prior (the circle as a
3-sigma bound, 8.4) and a sensing radius; beta-cautious (Algorithm 5.1,
``twin.missions.beta_cautious``) then localizes each of them, nearest first, and the
tour resumes where it was left. Before every leg, local search and measurement, and
once a minute while driving, ``twin.missions.energy.EnergyBudget`` checks that the robot
can still get home above its battery reserve (``robots[i].battery.reserve_soc``) and
before the duration limit; when it cannot, the robot goes home. With several robots
they share the work over their radio links once their own lanes are done or they run
low (``twin.missions.teamwork``, ``twin.missions.fleet``): each acts only on what it has
received. Every tag's outcome
says why it was or was not localized; every beta-cautious run reports its time next
to its Theorem 5.1 bound.

Resumable (``twin run --resume JOURNAL``), single robot only, at a coarse granularity: a
``checkpoint`` at the start of every coverage lane, after each tag's localization (with
the tags the same local search initialized still to localize), once a detection has
been dealt with (confirmation, local search, localizations; at rest), and before going
home. It carries the executive's state (lane and leg of the tour, ``done``,
``attempts``, ``edge_tries``, ``ctx.claims``, the tag outcomes, bearing counts, the
energy budget's learnt rates and its odometer). Resumed, the executive restores that
state (the world is restored from the checkpoint's truth) and goes on from there: work
after the last checkpoint (a partly done local search or localization; beta-cautious
keeps no checkpoint of its own) is redone, so those bearings are repeated and journaled
again (the ``resume`` log line says so). Bearings before the checkpoint are never
repeated. In simulation the resumed summary is the uninterrupted one but for
``wall_time_s``, ``events`` (SimPy events processed), the ``log`` (the resume line) and,
with comm links, possibly ``messages`` (the status reports restart with the resumed
world). A multi-robot mission refuses to resume (its robots' checkpoints fall at
different times).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field

from twin.missions.beta_cautious import BetaCautiousParams
from twin.missions.local_search import LocalSearchParams
from twin.scenario.errors import FieldError

Point = tuple[float, float]

RESUMABLE = True  # twin run --resume JOURNAL continues from the last checkpoint (one robot only)

MAX_DETECTION_RANGE_M = 10_000.0  # a VHF tag is heard to a few hundred metres (thesis 8.1: 100-200 m)
MAX_SHORE_MARGIN_M = 1_000.0


def resume_refusal(scenario) -> str | None:
    """Why a journal of ``scenario`` cannot be resumed (None: it can)."""
    if len(scenario.robots) > 1:
        return (f"the executive resumes single-robot missions only ({len(scenario.robots)} robots: their "
                "checkpoints are per robot, at different times)")
    return None


@dataclass
class ExecutiveParams:
    detection_range_m: float = 100.0  # for the lane spacing (8.1: 100-200 m, less when deep)
    lane_overlap: float = 0.0  # lanes 2 r (1 - overlap) apart
    lane_angle_deg: float | None = None  # None: along the area's long side
    sweep: str = "toward-home"  # start at the far end and sweep back ("away-from-home": start near home)
    regions: list[list[Point]] = field(default_factory=list)  # empty: the whole lake
    scan_dwell_s: float | None = None  # per frequency while searching; None: the receiver's, else 2 s
    scan_servo_deg: float = 90.0  # loop across the heading: most sensitive abeam of the lane
    confirm_dwell_s: float = 3.0  # listen again at rest before starting a local search
    local_search: LocalSearchParams = field(default_factory=LocalSearchParams)
    localization: BetaCautiousParams = field(default_factory=BetaCautiousParams)
    localize: bool = True  # False: search and initialize only
    max_attempts_per_tag: int = 2  # local searches (that found a circle) a tag may trigger
    max_edge_retries: int = 3  # local searches that found no circle around O (O at the edge of the range)
    shore_margin_m: float = 10.0  # planned points keep this much more than the vehicle's clearance from land
    reserve_margin: float = 1.15  # safety factor on the energy and time to get home
    check_period_s: float = 60.0  # battery check interval while driving
    slack_s: float = 300.0  # driving kept in hand beyond the way home (actions between two checks)
    return_home: bool = True

    def validate(self) -> None:
        if not 0 < self.detection_range_m <= MAX_DETECTION_RANGE_M:
            raise FieldError("detection_range_m", f"must be within (0, {MAX_DETECTION_RANGE_M:g}] m")
        if not 0 <= self.shore_margin_m <= MAX_SHORE_MARGIN_M:
            raise FieldError("shore_margin_m", f"must be within [0, {MAX_SHORE_MARGIN_M:g}] m")
        if not 0.0 <= self.lane_overlap < 1.0:
            raise FieldError("lane_overlap", "must be in [0, 1)")
        if self.scan_dwell_s is not None and self.scan_dwell_s <= 0:
            raise FieldError("scan_dwell_s", "must be positive")
        if self.confirm_dwell_s <= 0:
            raise FieldError("confirm_dwell_s", "must be positive")
        if self.max_attempts_per_tag < 1:
            raise FieldError("max_attempts_per_tag", "must be >= 1")
        if self.reserve_margin < 1.0:
            raise FieldError("reserve_margin", "must be >= 1")
        if self.sweep not in ("toward-home", "away-from-home"):
            raise FieldError("sweep", "must be 'toward-home' or 'away-from-home'")
        for i, reg in enumerate(self.regions):
            if len(reg) < 3:
                raise FieldError(f"regions[{i}]", "a region needs at least 3 points")
            if any(not (abs(x) <= 1e7 and abs(y) <= 1e7) for x, y in reg):
                raise FieldError(f"regions[{i}]", "a vertex is more than 1e7 m from the origin")

    def check_scenario(self, scenario, builder) -> None:
        from shapely.geometry import MultiPolygon, Polygon

        from twin.missions import coverage as C
        from twin.physics.navigation import CLEARANCE_M, navigable_water
        from twin.scenario import lake_polygon

        water = lake_polygon(scenario)
        for i, reg in enumerate(self.regions):
            poly = Polygon(reg)
            if not poly.is_valid or poly.intersection(water).area <= 0:
                raise builder.error(("mission", "params", "regions", i), "region does not overlap the lake")
        # the water goals are planned in (as ``_Executive.plan_water``) and its coverage lanes
        clearance = CLEARANCE_M + self.shore_margin_m
        parts = navigable_water(water, clearance)
        if not parts:
            raise builder.error(("mission", "params", "shore_margin_m"),
                                f"no water is {clearance:g} m from the shore (the vehicles' {CLEARANCE_M:g} m "
                                f"clearance + shore_margin_m {self.shore_margin_m:g} m): lower shore_margin_m")
        plan = parts[0] if len(parts) == 1 else MultiPolygon(parts)
        spacing = C.lane_spacing_m(self.detection_range_m, self.lane_overlap)
        angle = None if self.lane_angle_deg is None else math.radians(self.lane_angle_deg)
        try:
            C.region_lanes(plan, self.regions, spacing, angle)
        except ValueError as exc:
            raise builder.error(("mission", "params", "detection_range_m"),
                                f"the coverage tour would need {exc}: raise detection_range_m or cover "
                                "fewer regions") from None


def _copied(v):
    """``v`` copied as ``dataclasses.asdict`` copies a field (lists, tuples, dicts within),
    without its generic walk: plain scalars are returned as they are."""
    t = type(v)
    if t is list:
        return [_copied(x) for x in v]
    if t is tuple:
        return tuple(_copied(x) for x in v)
    if t is dict:
        return {_copied(k): _copied(x) for k, x in v.items()}
    if v is None or t in (str, float, int, bool):
        return v
    return copy.deepcopy(v) if not dataclasses.is_dataclass(v) else dataclasses.asdict(v)


def _outcome_state(o) -> dict:
    """``dataclasses.asdict`` of a ``TagOutcome`` (a checkpoint writes twenty of them)."""
    return {f.name: _copied(getattr(o, f.name)) for f in dataclasses.fields(o)}


def _init_state(ti) -> dict:
    """A ``TagInit`` with a prior, as JSON."""
    c = ti.circle
    circle = None if c is None else {"center_xy_m": list(map(float, c.center_xy_m)), "radius_m": float(c.radius_m),
                                     "rms_m": float(c.rms_m), "n_points": int(c.n_points), "method": c.method}
    return {"tag": ti.tag, "frequency_mhz": ti.frequency_mhz,
            "points_xy_m": [list(map(float, p)) for p in ti.points_xy_m], "circle": circle,
            "prior_mean": [float(v) for v in ti.prior_mean],
            "prior_cov": [[float(v) for v in row] for row in ti.prior_cov], "reason": ti.reason}


def _init_from_state(st: dict):
    import numpy as np

    from twin.missions.circles import CircleFit
    from twin.missions.local_search import TagInit

    c = st["circle"]
    circle = None if c is None else CircleFit(tuple(c["center_xy_m"]), c["radius_m"], c["rms_m"], c["n_points"],
                                              c["method"])
    return TagInit(st["tag"], st["frequency_mhz"], [tuple(p) for p in st["points_xy_m"]], circle,
                   np.array(st["prior_mean"], dtype=float), np.array(st["prior_cov"], dtype=float), st["reason"])


class _Executive:
    """State of one robot's deployment (see the module docstring)."""

    def __init__(self, env, robot, ctx, share: tuple[int, int] = (0, 1)) -> None:
        from twin.missions.energy import EnergyBudget, OdometerVehicle
        from twin.physics.navigation import water_map

        self.env, self.ctx = env, ctx
        self.p: ExecutiveParams = ctx.settings
        self.rc = ctx.scenario.robot(robot.name)
        self.odo = OdometerVehicle(robot.vehicle)
        self.robot = dataclasses.replace(robot, vehicle=self.odo)
        self.name = robot.name
        self.share = share  # (index, count): this robot's strip of the coverage lanes
        self.water = water_map(ctx.water)  # routes and distances, as the vehicle drives them
        # goals keep a margin over the vehicle's clearance: a goal on the navigable edge can land
        # on the wrong side of it once the GPS error is added
        self.plan_water = water_map(ctx.water, clearance_m=self.water.clearance_m + self.p.shore_margin_m)
        self.speed = float(self.rc.speed_mps)
        self.budget = EnergyBudget(self.water, robot.home_xy_m, self.rc.battery.reserve_soc, self.speed,
                                   ctx.duration_s, margin=self.p.reserve_margin, inner_water=self.plan_water)
        self.scan_dwell = self.p.scan_dwell_s or self.rc.receiver.scan_dwell_s or 2.0
        self.attempts = {t.name: 0 for t in ctx.tags}
        self.edge_tries = {t.name: 0 for t in ctx.tags}
        self.done: set[str] = set()  # localized or given up
        self.stop_reason: str | None = None
        self.home_why: str | None = None  # why it went home when the search did not stop (shared work)
        self.last_check = -math.inf
        self.runs: list = []  # LocalizeResult
        self.searches: list = []  # local search results
        self.covering = True  # False once the coverage tour is over
        self.lane: tuple[int, int] = (0, 0)  # (lane index in the tour, leg: 0 to its start, 1 to its end)
        self.team = None  # twin.missions.teamwork.Teammate when the mission has several robots
        self.on_lane = None  # (lane, end) while driving along a coverage lane
        self.tour0 = None  # (tour, lanes left out): ``planned_tour``, once
        self.left: set[str] = set()  # tags heard and left to the robot whose unsearched lane they are near
        self.queue: list = []  # TagInit: initialized, waiting while another is localized (``localize_all``)

    # ---------------------------------------------------------------- checkpoints
    def checkpoint(self, step: int, leg: int | None, todo: list | None = None) -> None:
        """Journal a point to resume from: lane ``step`` of the tour, from its start
        (``leg`` None) or driving leg ``leg`` of it (after a detection was dealt with;
        ``todo``: the initialized tags still to localize before driving on). Nothing to
        build without a journal (``ctx.checkpoint`` records only to one)."""
        ctx, b = self.ctx, self.budget
        if not ctx.telemetry.enabled:
            return
        state = {
            "step": step, "leg": leg, "todo": [_init_state(ti) for ti in todo or []], "done": sorted(self.done),
            "attempts": dict(self.attempts), "edge_tries": dict(self.edge_tries), "claims": dict(ctx.claims),
            "outcomes": {k: _outcome_state(o) for k, o in ctx.outcomes.items()},
            "bearings": ctx.bearings[self.name], "failed_bearings": ctx.failed_bearings[self.name],
            "failures": dict(ctx.failures[self.name]), "n_events": len(ctx.events),
            "localizations": [dict(r) for r in ctx.localizations],
            "budget": {"A": b._A.tolist(), "y": b._y.tolist(), "samples": b.samples,
                       "mark": None if b._mark is None else list(b._mark)},
            "odometer_m": self.odo.odometer_m,
            "last_check_s": None if not math.isfinite(self.last_check) else self.last_check,
        }
        ctx.checkpoint(self.name, step, state)

    def restore(self, st: dict) -> None:
        """Put the executive and ``ctx`` back into checkpoint state ``st``."""
        import numpy as np

        from twin.runtime import TagOutcome

        ctx, b = self.ctx, self.budget
        self.done = set(st["done"])
        self.attempts.update(st["attempts"])
        self.edge_tries.update(st["edge_tries"])
        ctx.claims.clear()
        ctx.claims.update(st["claims"])
        for k, o in st["outcomes"].items():
            if k in ctx.outcomes:
                ctx.outcomes[k] = TagOutcome(**o)
        # the journal after the checkpoint holds work that is redone: counts and log as they were then
        ctx.bearings[self.name] = int(st["bearings"])
        ctx.failed_bearings[self.name] = int(st["failed_bearings"])
        ctx.failures[self.name] = dict(st["failures"])
        del ctx.events[int(st["n_events"]):]
        ctx.localizations[:] = [dict(r) for r in st.get("localizations", [])]
        bs = st["budget"]
        b._A, b._y = np.array(bs["A"], dtype=float), np.array(bs["y"], dtype=float)
        b._mark = None if bs["mark"] is None else tuple(float(v) for v in bs["mark"])
        b.samples = int(bs["samples"])
        self.odo.odometer_m = float(st["odometer_m"])
        self.last_check = -math.inf if st["last_check_s"] is None else float(st["last_check_s"])

    # ---------------------------------------------------------------- helpers
    def here(self) -> Point:
        p = self.robot.vehicle.pose()
        return (p.x_m, p.y_m)

    def soc(self) -> float:
        return float(self.robot.battery.state().soc)

    def learn(self) -> float:
        """Teach the budget the action since its mark; the state of charge read (now)."""
        soc = self.soc()
        self.budget.observe_since_mark(soc, self.odo.odometer_m, self.env.now)
        return soc

    def check(self, end_xy=None, d_m: float = 0.0, dt_s: float = 0.0, slack: bool = True) -> str | None:
        """Why the robot cannot afford an action of ``d_m`` metres and ``dt_s`` seconds
        ending at ``end_xy`` (None: it can).  ``slack=False`` when the next check comes
        right after that action (a beta-cautious step: drive, one bearing), so ``slack_s``
        (kept for the driving between two checks) is not charged on top of the costed step."""
        soc = self.learn()  # the gauge is read-only: the same reading as a second ``soc()`` now
        return self.budget.check(soc, self.env.now, end_xy or self.here(), d_m, dt_s,
                                 self.p.slack_s if slack else 0.0)

    def mine(self, name: str) -> bool:
        """False for a tag another robot has taken on, as far as this one has heard (one
        robot alone: ``ctx.claims``)."""
        if self.team is not None:
            return self.team.tag_mine(name)
        return self.ctx.claims.get(name, self.name) == self.name

    def left_to(self, name: str, here: Point) -> str | None:
        """Another robot that tag ``name``, heard at ``here``, is left to: out of contact,
        the owner of the nearest lane not searched yet, as far as this robot knows
        (``Teammate.left_to``). Logged once per tag."""
        if self.team is None:
            return None
        peer = self.team.left_to(name, here, self.env.now)
        if peer is not None and name not in self.left:
            self.left.add(name)
            self.ctx.log(f"{self.name}: {name} heard at ({here[0]:.0f}, {here[1]:.0f}), nearest a lane {peer} has "
                         f"not searched (out of contact): left to {peer}", robot=self.name)
        return peer

    def closed(self, name: str) -> bool:
        """Localized or given up, by this robot or (as far as it has heard) another."""
        if name in self.done:
            return True
        if self.team is not None:
            return self.team.ledger.tag_closed(name)
        return self.ctx.outcomes[name].localized

    def unlocalized(self, name: str) -> bool:
        """Worth localizing once initialized: not localized (one robot: the mission's
        outcome) or, with several, neither closed nor another's as far as this one knows."""
        if self.team is None:
            return not self.ctx.outcomes[name].localized
        return not self.closed(name) and self.mine(name)

    def searchable(self) -> list:
        return [t for t in self.ctx.tags if not self.closed(t.name)
                and self.mine(t.name)
                and self.attempts[t.name] < self.p.max_attempts_per_tag
                and self.edge_tries[t.name] < self.p.max_edge_retries]

    def along(self, lane, end=None) -> None:
        """Driving along ``lane`` toward ``end`` (None: not on a lane); the fleet hears
        which end with the position (its record's ``to``), so an idle robot can tell how
        much of the lane is left to split."""
        self.on_lane = None if lane is None else (lane, tuple(end))
        if self.team is not None:
            self.team.ledger.mine["to"] = None if lane is None else [float(end[0]), float(end[1])]

    def cut_pending(self, goal) -> bool:
        """True while driving along a lane toward ``goal``, its end, after its far piece
        went to an asker (``Teammate.cut``): the drive stops and goes to the cut instead."""
        team, on = self.team, self.on_lane
        return (team is not None and team.cut is not None and on is not None and tuple(goal) == tuple(on[1])
                and team.cut[0] == team.lane_id(on[0]))

    def watchdog(self) -> str | None:
        """Mid-drive check (rates are learnt only between actions: the odometer counts a
        drive when it ends)."""
        if self.env.now - self.last_check < self.p.check_period_s:
            return None
        self.last_check = self.env.now
        return self.budget.check(self.soc(), self.env.now, self.here(), slack_s=self.p.slack_s)

    # ---------------------------------------------------------------- phases
    def planned_tour(self):
        """(tour, lanes left out as unreachable): this robot's strip, ordered from home."""
        from twin.missions import coverage as C

        p = self.p
        spacing = C.lane_spacing_m(p.detection_range_m, p.lane_overlap)
        angle = None if p.lane_angle_deg is None else math.radians(p.lane_angle_deg)
        lanes = C.share_lanes(C.region_lanes(self.plan_water.water, p.regions, spacing, angle), *self.share)
        # lanes in a part of the lake that no water route joins to home (a basin behind a channel narrower
        # than the vehicle's clearance) cannot be driven
        reachable = [s for s in lanes if all(math.isfinite(self.budget.route_m(e)) for e in (s.start_xy, s.end_xy))]
        tour = C.plan_tour(reachable, self.robot.home_xy_m, self.water.route_length, 2.0 * spacing)
        if p.sweep == "toward-home":  # the same tour backwards: it ends next to home, where a low battery is safe
            tour = [s.reversed() for s in reversed(tour)]
        return tour, len(lanes) - len(reachable)

    def coverage_tour(self, quiet: bool = False):
        from twin.missions import coverage as C

        p = self.p
        spacing = C.lane_spacing_m(p.detection_range_m, p.lane_overlap)
        if self.tour0 is None:
            self.tour0 = self.planned_tour()
        tour, left_out = self.tour0
        if left_out and not quiet:
            self.ctx.log(f"{self.name}: coverage: {left_out} lane(s) not reachable by water from "
                         f"home are left out", level="warn", robot=self.name)
        on, off = C.tour_length_m(tour, self.robot.home_xy_m, self.water.route_length)
        pts = [list(self.robot.home_xy_m)]
        for s in tour:
            pts += [list(s.start_xy), list(s.end_xy)]
        self.ctx.telemetry.emit("path", self.env.now, robot=self.name, name="lanes", points_xy_m=pts)
        if not quiet:
            self.ctx.log(f"{self.name}: coverage: {len(tour)} lanes {spacing:.0f} m apart, {on / 1000:.1f} km of lanes "
                         f"+ {off / 1000:.1f} km transit", robot=self.name)
        return tour

    def drive(self, goal: Point):
        """Drive to ``goal`` scanning; handle detections on the way. Value: True when the
        goal was reached (or cannot be), False when the mission must stop."""
        from twin.missions.scanning import drive_and_scan

        while True:
            why = self.check()  # from here on the watchdog checks once a minute
            if why:
                self.stop_reason = why
                return False
            hit: dict = {}

            def on_listen(d):
                if self.cut_pending(goal):
                    return "cut"
                if d.n_pulses > 0:
                    tag = self.ctx.tag_by_frequency(d.frequency_mhz)
                    if not self.closed(tag.name) and self.mine(tag.name) and not self.left_to(tag.name, d.xy_m):
                        hit["tag"], hit["xy"], hit["rssi"] = tag, d.xy_m, d.rssi_dbm
                        return "detection"
                w = self.watchdog()
                if w:
                    hit["why"] = w
                    return "reserve"
                return None

            out = yield self.env.process(drive_and_scan(
                self.env, self.robot, goal, lambda: [t.frequency_mhz for t in self.searchable()],
                self.scan_dwell, on_listen, (math.radians(self.p.scan_servo_deg),)))
            self.learn()
            if out.stopped_by == "reserve":
                self.stop_reason = hit["why"]
                return False
            if out.stopped_by == "cut":  # the far piece of this lane went to an asker: drive to the cut
                goal = self.team.cut[1]
                continue
            if out.stopped_by == "detection":
                origin = self.here()
                n = len(self.searches)
                ok = yield from self.on_detection(hit["tag"], origin, hit["rssi"], goal)
                if not ok:
                    return False
                if self.covering and len(self.searches) > n:
                    self.ctx.phase(self.name, "search", "coverage lanes")
                if self.covering:
                    self.checkpoint(*self.lane)
                continue  # resume: drive on to the goal from wherever we are
            if out.goto.reached:
                team = self.team
                if team is not None and team.cut is not None and self.on_lane is not None and goal == team.cut[1]:
                    team.cut = None
                    if team.owns(self.on_lane[0]):  # the asker never acknowledged the piece: it is this robot's
                        goal = self.on_lane[1]
                        continue
                return True
            if out.goto.reason == "battery empty":
                self.stop_reason = "battery empty"
                return False
            self.ctx.log(f"{self.name}: leg to ({goal[0]:.0f}, {goal[1]:.0f}) not completed: {out.goto.reason}",
                         level="warn", robot=self.name)
            return True

    def on_detection(self, tag, origin: Point, rssi, goal: Point):
        """Confirm, local search, localize each tag found. Value: False to stop the mission."""
        from twin.missions.local_search import enter_circle, four_path, twelve_path
        from twin.missions.scanning import scan_here

        env, ctx, robot, p = self.env, self.ctx, self.robot, self.p
        ctx.telemetry.emit("detection", env.now, robot=self.name, tag=tag.name, frequency_mhz=tag.frequency_mhz,
                           rssi_dbm=rssi, xy_m=list(origin))
        heard = yield env.process(scan_here(env, robot, [tag.frequency_mhz], p.confirm_dwell_s,
                                            [math.radians(a) for a in p.local_search.servo_angles_deg],
                                            p.local_search.center_min_pulses))
        if not heard:
            ctx.log(f"{self.name}: {tag.name}: detection not confirmed at rest (false alarm or edge of range)",
                    robot=self.name)
            return True
        out = ctx.outcomes[tag.name]
        if not out.detected:
            out.detected, out.reason = True, "detected, no fix yet"
        if not self.mine(tag.name):  # another robot took it on while this one confirmed
            return True
        ctx.claims[tag.name] = self.name
        if self.team is not None:
            self.team.claim_tag(tag.name, origin)
        ls = p.local_search
        r = p.detection_range_m
        # room for the first path out; the watchdog guards the rest, once a minute (a search
        # it cuts short costs energy but never the way home)
        why = self.check(origin, d_m=r)
        if why:
            self.stop_reason = why
            return False
        cands = [t for t in ctx.tags if not self.closed(t.name) and self.mine(t.name)]
        fn = four_path if ls.strategy == "four-path" else twelve_path

        def should_stop():
            return self.watchdog()

        entry = yield from enter_circle(env, robot, ctx, tag, goal, ls, should_stop)
        origin = entry.origin_xy_m
        if not entry.entered:
            ctx.log(f"{self.name}: {tag.name}: never heard {ls.enter_hits} times in a row; local search from the "
                    f"strongest pulse at ({origin[0]:.0f}, {origin[1]:.0f})", robot=self.name)

        res = yield from fn(env, robot, ctx, self.plan_water, tag, origin, cands, ls, should_stop)
        self.searches.append(res)
        self.learn()
        if res.edge:
            self.edge_tries[tag.name] += 1
        else:
            self.attempts[tag.name] += 1
        ctx.log(f"{self.name}: {res.strategy} from {tag.name}: {res.time_s:.0f} s, {len(res.inits)} tag(s) heard, "
                f"{sum(i.ok for i in res.inits.values())} initialized", robot=self.name)
        for name, ti in res.inits.items():
            o = ctx.outcomes[name]
            if not ti.ok and not o.localized:
                o.reason = f"{ti.reason} (attempt {self.attempts[name] + self.edge_tries[name]})"
                if name != tag.name:
                    self.attempts[name] += 1
                    if not o.detected or len(ti.points_xy_m) == 0:
                        o.reason = "heard once at O', no loss points: discarded (interference?)"
        if res.aborted:
            self.stop_reason = res.aborted
            return False
        if not p.localize:
            for name, ti in res.inits.items():
                if ti.ok:
                    ctx.outcomes[name].reason = (f"initialized: circle r = {ti.circle.radius_m:.0f} m "
                                                 f"(localization off)")
                    self.close(name)
            return True
        todo = [ti for ti in res.inits.values() if ti.ok and self.unlocalized(ti.tag)]
        return (yield from self.localize_all(todo))

    def localize_all(self, todo: list):
        """Localize the initialized tags ``todo``, nearest first, with a checkpoint after
        each but the last (the caller takes that one). With several robots the rest wait
        in ``self.queue`` (the fleet hears their names: an idle robot may ask for them,
        ``answer``); one granted to another robot, and acknowledged, is left to it
        (``Teammate.keeps_tag``; granted ones come last). Value: False to stop the mission."""
        team = self.team
        self.queue = todo
        try:
            while todo:
                here = self.here()
                todo.sort(key=lambda ti: (team is not None and ti.tag in team.granted_tags,
                                          math.dist(here, ti.prior_mean)))
                ti = todo.pop(0)
                if team is not None:
                    team.set_queue([t.tag for t in todo if t.tag not in team.granted_tags])
                    if not team.keeps_tag(ti.tag):
                        self.ctx.log(f"{self.name}: {ti.tag}: left to {team.ledger.tag_owner(ti.tag)}"
                                     + (" (localized or given up)" if self.closed(ti.tag) else ""), robot=self.name)
                        continue
                ok = yield from self.localize(ti)
                if not ok:
                    return False
                if todo and self.covering:
                    self.checkpoint(*self.lane, todo=todo)
            return True
        finally:
            self.queue = []
            if team is not None:
                team.set_queue([])

    def close(self, name: str) -> None:
        """Done with tag ``name`` (localized or given up), and the fleet is told."""
        self.done.add(name)
        if self.team is not None:
            self.team.close_tag(name, self.ctx.outcomes[name].estimate_xy_m)

    def localize(self, ti):
        from twin.missions.beta_cautious import localize

        env, ctx = self.env, self.ctx
        tag = next(t for t in ctx.tags if t.name == ti.tag)
        ctx.phase(self.name, "localize", f"{tag.name}: beta-cautious from the circle of r = {ti.circle.radius_m:.0f} m")
        t_m = 120.0

        def can_continue(next_xy):
            return self.check(next_xy, d_m=self.budget.route_m(self.here(), next_xy), dt_s=t_m, slack=False)

        res = yield env.process(localize(env, self.robot, ctx, tag, ti.prior_mean, ti.prior_cov, self.p.localization,
                                         self.plan_water, ti.sensing_radius_m, can_continue, speed_mps=self.speed))
        self.learn()
        self.runs.append(res)
        ctx.localizations.append(dict(res.localization, robot=self.name))
        out = ctx.outcomes[tag.name]
        rec = res.localization
        bound = (f"; no Theorem 5.1 bound: {rec['why_over']}" if res.bound_s is None else
                 f"; {res.time_s:.0f} s, Theorem 5.1 bound {res.bound_s:.0f} s"
                 f" ({'within' if res.bound_ok else 'over: ' + rec['why_over']})")
        moved = f"; {len(res.moved)} location(s) moved onto the water" if res.moved else ""
        if out.localized:
            out.reason = f"localized: {res.n_bearings} bearings{bound}{moved}"
            self.close(tag.name)
        elif res.status == "discarded":
            out.reason = f"discarded: no valid bearing in {res.n_failed} tries (interference or lost signal, 8.4)"
            self.close(tag.name)
        elif res.status.startswith("aborted"):
            out.reason = f"localization {res.status} after {res.n_bearings} bearings"
        else:
            out.reason = (f"not localized: {res.status} after {res.n_bearings} bearings "
                          f"(1-sigma {res.final_sigma_m:.1f} m){bound}")
        ctx.log(f"{self.name}: {tag.name}: beta-cautious {res.describe()}", robot=self.name)
        if res.status.startswith("aborted"):
            self.stop_reason = res.status[len("aborted: "):]
            return False
        return True

    # ---------------------------------------------------------------- shared work (several robots)
    def shared_work(self):
        """After its own lanes: the others' released lanes and tags, lanes asked of a
        robot in contact, or a rendezvous with one out of it (``twin.missions.teamwork``).
        Value: False when the mission must stop (battery, time)."""
        from twin.missions.teamwork import BEACON_S

        team, env, ctx = self.team, self.env, self.ctx
        L = team.ledger

        def route(a, b):
            return self.budget.route_m(a, b)

        while self.searchable() or team.queued_anywhere():
            job = team.next_job(self.here(), env.now, route, self.speed)
            if job is None:
                return True
            kind = job[0]
            if kind == "lane":
                _, i, a, b = job
                lane = team.lanes[i]
                why = self.check(b, d_m=route(self.here(), a) + math.dist(a, b))
                if why:
                    self.stop_reason = why
                    return False
                if L.lane_owner(i) is None:
                    team.claim_lane(i)
                L.set_status(mode="work", plan=[i], lane=i)
                ctx.phase(self.name, "shared work", f"lane {i} ({lane.length_m:.0f} m) from ({a[0]:.0f}, {a[1]:.0f})")
                ok = yield from self.drive(a)
                if ok and L.lane_owner(i) == self.name:
                    self.along(lane, b)
                    ok = yield from self.drive(b)
                    self.along(None)
                    if ok and L.lane_owner(i) == self.name:
                        self.lane_searched(i)
                if not ok:
                    return False
            elif kind == "tag":
                _, name, xy = job
                tag = next(t for t in ctx.tags if t.name == name)
                team.tried_tags.add(name)
                why = self.check(xy, d_m=route(self.here(), xy))
                if why:
                    self.stop_reason = why
                    return False
                team.claim_tag(name, xy)
                L.set_status(mode="work", plan=[], lane=None)
                ctx.phase(self.name, "shared work", f"{name}: released by another robot, last at "
                                                    f"({xy[0]:.0f}, {xy[1]:.0f})")
                n = len(self.searches)
                if not (yield from self.drive(xy)):
                    return False
                if len(self.searches) == n and not self.closed(name) and self.mine(name):
                    if not (yield from self.on_detection(tag, self.here(), None, self.here())):
                        return False
            elif kind == "prior":  # granted by the robot that initialized it: localize it from that prior
                _, name, st = job
                ti = _init_from_state(st)
                team.tried_tags.add(name)
                xy = tuple(L.tags[name]["xy"])  # where the owner heard it (on the water; the prior's mean may not be)
                why = self.check(xy, d_m=route(self.here(), xy))
                if why:
                    self.stop_reason = why
                    return False
                L.set_status(mode="work", plan=[], lane=None)
                m = ti.prior_mean
                ctx.phase(self.name, "shared work", f"{name}: granted by {st.get('granted_by')}, initialized by its "
                                                    f"local search at ({m[0]:.0f}, {m[1]:.0f}), "
                                                    f"r = {ti.circle.radius_m:.0f} m")
                if self.mine(name) and not self.closed(name):
                    if not (yield from self.localize(ti)):
                        return False
            elif kind == "wait":
                why = self.check(dt_s=60.0)
                if why:
                    self.stop_reason = why
                    return False
                if L.mine.get("mode") != "idle":
                    L.set_status(mode="idle", plan=[], lane=None)
                    ctx.phase(self.name, "shared work", f"standing by for {job[1]}'s work")
                yield env.timeout(60.0) | L.wait_news(env)
            else:  # ask a robot for work (lanes, queued tags): in contact, or after going to meet it
                peer = job[1]
                L.set_status(mode="idle", plan=[], lane=None, want=int(L.mine.get("want") or 0) + 1)
                if kind == "meet":
                    _, _, xy, until = job
                    ctx.phase(self.name, "shared work", f"to meet {peer} at ({xy[0]:.0f}, {xy[1]:.0f}) "
                                                        f"(its predicted route; out of contact)")
                    if not (yield from self.drive(xy)):
                        return False
                else:
                    until = env.now + team.p.ask_wait_s
                    ctx.log(f"{self.name}: asking {peer} for work", robot=self.name)
                L.beacon_s = BEACON_S
                L.wait_change(env)
                L.bump()  # the request goes out now, then every beacon period
                while not team.answered(peer) and env.now < until and not team.released_work():
                    why = self.check(dt_s=60.0)
                    if why:
                        self.stop_reason = why
                        L.beacon_s = None
                        return False
                    yield env.timeout(min(60.0, until - env.now)) | L.wait_news(env)
                L.beacon_s = None
                if team.answered(peer):
                    got, tags = L.my_open_lanes(), [n for n, _ in team.granted_to_me()]
                    ctx.log(f"{self.name}: {peer} granted {len(got)} lane(s)" +
                            (f" and {len(tags)} tag(s): {', '.join(tags)}" if tags else ""), robot=self.name)
                    if not got and not tags:
                        team.ask_after[peer] = env.now + team.p.ask_wait_s
                elif not team.released_work():
                    ctx.log(f"{self.name}: no answer from {peer}", robot=self.name)
                    if kind == "meet":
                        team.met.add(peer)
                    else:
                        team.ask_after[peer] = env.now + team.p.ask_wait_s
        # no tag left that is this robot's to find: every listed tag is localized, given up
        # or another robot's (as far as it has heard), whatever lanes are still driven
        self.home_why = "every listed tag localized, given up or another robot's"
        return True

    def lane_searched(self, i: int) -> None:
        """Lane ``i`` of the whole lake driven to its end: the fleet is told, the record says
        so (not when its far piece went to an asker: that one's record will)."""
        if self.team.finished(i):
            self.ctx.telemetry.emit("lane", self.env.now, robot=self.name, lane=i, of=len(self.team.lanes),
                                    status="done")

    def answer(self, team) -> None:
        """News from the fleet: grant idle askers lanes from this robot's plan, or tags
        from its queue (with their priors)."""
        from twin.missions.teamwork import nearest_on_lane

        current = None
        if self.on_lane is not None:  # driving along a lane: its rest may be split (the position projected onto it)
            lane, end = self.on_lane
            current = (team.lane_id(lane), nearest_on_lane(self.here(), lane), tuple(end))
        queue = None
        if self.queue:
            here = self.here()
            order = sorted(self.queue, key=lambda ti: math.dist(here, ti.prior_mean))  # as ``localize_all`` takes them
            items = [(ti.tag, dict(_init_state(ti), points_xy_m=[])) for ti in order if ti.tag not in team.granted_tags]
            times = [r.time_s for r in self.runs]
            queue = (here, items, sum(times) / len(times) if times else team.p.tag_s)
        for peer, lanes, tags in team.answer_requests(current, queue):
            if tags:
                self.ctx.log(f"{self.name}: hands {peer} {len(tags)} detected tag(s), not localized yet: "
                             f"{', '.join(tags)} (their priors from its local search)", robot=self.name)
                continue
            cut = team.cut if current is not None and lanes == [current[0]] else None
            self.ctx.log(f"{self.name}: grants {peer} {len(lanes)} lane(s)" + (f" ({', '.join(map(str, lanes))})"
                         if lanes else " (none to spare)") + ("" if cut is None else
                         f": the rest of the one it is on beyond ({cut[1][0]:.0f}, {cut[1][1]:.0f})"),
                         robot=self.name)

    def release(self) -> None:
        """Going home: the fleet may take over this robot's unfinished lanes (the rest
        of the one being driven from here) and its unfinished tags (last estimate)."""
        team, ctx = self.team, self.ctx
        tags = []
        for name in team.my_claimed_tags():
            est = ctx.outcomes[name].estimate_xy_m
            tags.append((name, est if est is not None else team.ledger.tags[name]["xy"]))
        cur, to = self.on_lane if self.on_lane else (None, None)
        n = team.release(cur, self.here() if cur is not None else None, to, tags)
        if n or tags:
            ctx.log(f"{self.name}: releases {n} lane(s) and {len(tags)} tag(s) to the fleet", robot=self.name)

    def go_home(self):
        ctx, env = self.ctx, self.env
        if self.team is not None:
            self.release()
        home = self.robot.home_xy_m
        why = self.stop_reason or self.home_why or "search complete"
        ctx.phase(self.name, "return home", why)
        ctx.telemetry.emit("plan", env.now, robot=self.name, next_xy_m=list(home), why=f"return home: {why}")
        L = self.budget.route_m(self.here())
        if not math.isfinite(L):
            ctx.log(f"{self.name}: home is unreachable by water from here", level="error", robot=self.name)
            ctx.returned_home[self.name] = False
            return
        res = yield self.robot.vehicle.goto(*home)
        if not res.reached and res.reason.startswith("unreachable"):  # step off the shore, try again
            yield self.robot.vehicle.goto(*self.plan_water.nearest_water_point(self.here()))
            res = yield self.robot.vehicle.goto(*home)
        ctx.returned_home[self.name] = bool(res.reached)
        if res.reached:
            ctx.dock(self.name)
            if self.team is not None:
                self.team.ledger.set_status(mode="docked")
        soc = self.soc()
        if not res.reached:
            ctx.log(f"{self.name}: did not get home: {res.reason}", level="error", robot=self.name)
        elif soc < self.budget.reserve_soc:
            ctx.log(f"{self.name}: home with {100 * soc:.0f}%, below the {100 * self.budget.reserve_soc:.0f}% reserve",
                    level="error", robot=self.name)
        else:
            ctx.log(f"{self.name}: home with {100 * soc:.0f}% battery (reserve {100 * self.budget.reserve_soc:.0f}%)",
                    robot=self.name)

    def finish_reasons(self, complete: bool) -> None:
        for t in self.ctx.tags:
            o = self.ctx.outcomes[t.name]
            if not o.detected:
                o.reason = ("never detected (coverage complete)" if complete
                            else f"never detected: search stopped early ({self.stop_reason})")
            elif not o.localized and o.reason == "detected, no fix yet" and self.stop_reason:
                o.reason = f"detected, not localized: {self.stop_reason}"

    # ---------------------------------------------------------------- main
    def run(self):
        ctx, env = self.ctx, self.env
        state = None if ctx.resumed is None else ctx.resumed.state(self.name)
        start, start_leg = 0, None
        if state is not None:
            with ctx.resumed.restoring(self.name):
                self.restore(state)
                start, start_leg = int(state["step"]), state["leg"]
                todo0 = [_init_from_state(t) for t in state.get("todo") or []]
                if start_leg not in (None, 0, 1):
                    raise ValueError(f"leg {start_leg!r:.20} is not 0, 1 or null")
            tour = self.coverage_tour(quiet=True)
            if start > len(tour):
                with ctx.resumed.restoring(self.name):
                    raise ValueError(f"step {start} is past the {len(tour)} lanes of the coverage tour")
            where = ("going home" if start >= len(tour) else
                     f"lane {start + 1}/{len(tour)}" + ("" if start_leg is None else f", leg {start_leg + 1}"))
            ctx.phase(self.name, "search", f"resumed at {where}: bearings after the last checkpoint are repeated")
        else:
            self.budget.mark(self.soc(), 0.0, env.now)
            soc0 = self.soc()
            home_ok = math.isfinite(self.budget.route_m(self.here()))
            if not home_ok:
                ctx.log(f"{self.name}: home {self.robot.home_xy_m} is not reachable by water: the robot will not be "
                        f"able to return", level="error", robot=self.name)
            if soc0 <= self.budget.reserve_soc:
                self.stop_reason = (f"battery {100 * soc0:.0f}% at the start, at or below the "
                                    f"{100 * self.budget.reserve_soc:.0f}% reserve")
                ctx.log(f"{self.name}: {self.stop_reason}: not starting", level="error", robot=self.name)
                tour = []
            else:
                ctx.phase(self.name, "search", "coverage lanes")
                tour = self.coverage_tour()
        complete = True
        for i in range(start, len(tour)):
            lane = tour[i]
            if self.team is not None:
                if not self.team.owns(lane):  # granted to another robot (or done by it)
                    continue
                self.team.plan(tour[i:])
            if i == start and start_leg is not None:  # resumed on this lane, mid-leg
                legs = range(int(start_leg), 2)
                todo = todo0
                if todo:  # resumed between two localizations: the rest of them first
                    self.lane = (i, int(start_leg))
                    if not (yield from self.localize_all(todo)):
                        complete = False
                        break
                    ctx.phase(self.name, "search", "coverage lanes")
                    self.checkpoint(*self.lane)
            else:
                self.checkpoint(i, None)
                if not self.searchable():
                    ctx.log(f"{self.name}: every tag localized or given up: search ends", robot=self.name)
                    break
                ctx.telemetry.emit("plan", env.now, robot=self.name, next_xy_m=list(lane.end_xy),
                                   why=f"coverage lane {i + 1}/{len(tour)}")
                legs = range(2)
            ok = True
            for leg in legs:
                self.lane = (i, leg)
                self.along(lane if leg else None, lane.end_xy)
                ok = yield from self.drive(lane.end_xy if leg else lane.start_xy)
                if not ok:
                    break
            if not ok:
                complete = False
                break
            self.along(None)
            if self.team is not None:
                self.lane_searched(self.team.lane_id(lane))
        else:
            if start < len(tour):  # (resumed at this very checkpoint, it is in the journal already)
                self.checkpoint(len(tour), None)
        self.covering = False
        if self.team is not None and complete and not self.stop_reason and (self.searchable()
                                                                           or self.team.queued_anywhere()):
            complete = yield from self.shared_work()
        if self.stop_reason:
            ctx.log(f"{self.name}: stopping: {self.stop_reason}", level="warn", robot=self.name)
        self.finish_reasons(complete and not self.stop_reason)
        if self.p.return_home:
            yield from self.go_home()
            while self.team is not None and self.ctx.docked_s[self.name] is not None and not self.stop_reason:
                if not (yield from self.stand_by_docked()):
                    break
                complete = yield from self.shared_work()
                self.finish_reasons(complete and not self.stop_reason)
                yield from self.go_home()

    def stand_by_docked(self):
        """Docked while the fleet works on: listen (the radio stays on, within
        ``power.docked_w``) for lanes or tags another robot releases later. Value: True
        when it leaves the dock for them; False when nothing can come (no tag left to
        search, every peer docked as last heard) or its battery or the day will not allow
        an outing (``EnergyBudget.check`` for an hour of work from the dock)."""
        team, env, ctx = self.team, self.env, self.ctx
        L = team.ledger
        outing_s = 3600.0
        while self.searchable():
            if self.budget.check(self.soc(), env.now, self.here(), 0.0, outing_s, self.p.slack_s):
                return False
            if team.released_work():
                ctx.undock(self.name)
                self.budget.mark(self.soc(), self.odo.odometer_m, env.now)  # (the dock's rates are not the lake's)
                self.stop_reason = None
                L.set_status(mode="work")
                ctx.phase(self.name, "shared work", "leaves the dock for work released by another robot")
                return True
            if all(L.robots[q].get("mode") == "docked" for q in team.peers):
                return False
            yield env.timeout(600.0) | L.wait_news(env)
        return False


def _teammates(execs: list[_Executive], ctx) -> None:
    """Give each executive its ``teamwork.Teammate`` and start its radio processes: the
    lanes of the whole lake with their first owners (the strips), and the robots it has
    a link with (``comms.links``)."""
    from twin.missions import coverage as C
    from twin.missions import fleet
    from twin.missions.teamwork import Teammate

    p = execs[0].p
    spacing = C.lane_spacing_m(p.detection_range_m, p.lane_overlap)
    angle = None if p.lane_angle_deg is None else math.radians(p.lane_angle_deg)
    lanes = C.region_lanes(execs[0].plan_water.water, p.regions, spacing, angle)
    names = [e.name for e in execs]
    owners = [""] * len(lanes)
    for k, name in enumerate(names):
        share = C.share_lanes(lanes, k, len(names))
        for i, s in enumerate(lanes):
            if s in share:
                owners[i] = name
    links = {(lc.a, lc.b) for lc in ctx.scenario.comms.links} | {(lc.b, lc.a) for lc in ctx.scenario.comms.links}
    for e in execs:
        e.tour0 = e.planned_tour()
    for e in execs:
        peers = [q for q in names if q != e.name and (e.name, q) in links]
        team = e.team = Teammate(e.name, names, lanes, owners, peers, fleet.FleetParams())
        for o in execs:  # the plan every robot knows before the launch: homes, tours, speeds
            team.ledger.robots[o.name].update(t=0.0, xy=list(o.robot.home_xy_m), speed=o.speed, mode="work",
                                              plan=[team.lane_id(s) for s in o.tour0[0]], launch=o is not e)
        if peers:
            # (docked, a robot's radio still listens and answers: these run until the mission ends)
            e.env.process(fleet.gossip(e.env, e.robot, team.ledger, peers, team.p))
            e.env.process(fleet.listen(e.env, e.robot, team.ledger, on_news=lambda t=team, ex=e: ex.answer(t)))


def run(env, robots, ctx):
    """SimPy process: one executive per robot, each on its strip of the lake; with
    several robots they share the work over their links (``twin.missions.teamwork``)."""
    n = len(robots)
    if ctx.resumed is not None and n > 1:
        raise ValueError(resume_refusal(ctx.scenario))
    execs = [_Executive(env, r, ctx, (i, n)) for i, r in enumerate(robots)]
    if n > 1:
        _teammates(execs, ctx)
    procs = [env.process(e.run()) for e in execs]
    yield env.all_of(procs)

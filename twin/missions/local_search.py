"""Local search initialization on a robot (thesis 8.2): Four-Path and Twelve-Path as SimPy processes.

From the point O where a tag X was first heard, search paths find the boundary of the
sensing circle C_X: drive along a fixed direction scanning until the signal is lost,
note the loss point, drive back to O (8.2.1). ``four_path``: phase 1, four paths pi/2
apart tracking X; a circle fit through X's loss points (``twin.missions.circles``);
drive to its centre O'; sample the whole frequency list there (both antenna
orientations); phase 2, four paths from O' tracking every tag heard at O' (8.2.2,
Figure 8.5b). ``twelve_path``: twelve paths pi/6 apart from O, each scanning the whole
frequency list (8.2.3, Figure 8.7).

In the twin a signal is "lost" after ``confirm_misses`` consecutive dwells on its
frequency without a pulse (the antenna alternating between two orthogonal orientations,
so a null never fakes a loss); the loss point is halfway between the last dwell that
heard it and the first that did not. A path that reaches the shore (or ``max_path_m``)
while still hearing a tag gives no loss point for it. Each tag with loss points from
which a circle can be fitted gets a consistent prior: mean = centre, the circle as the
3-sigma bound (8.4), and the circle's radius as its estimated sensing radius; tags heard
but left without a circle (e.g. the interference "tag" of 8.4) are reported as such.

Units: metres, seconds, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twin.missions.circles import CircleFit, fit_circle, fit_disc_detections, prior_from_circle
from twin.missions.scanning import drive_and_scan, scan_here


@dataclass
class LocalSearchParams:
    strategy: str = "four-path"  # or "twelve-path"
    alpha_deg: float = 90.0  # first path direction, fixed in the world frame (8.2.1: e.g. north)
    dwell_s: float = 2.0  # per frequency on a search path (about two pulses at 1.1 Hz)
    confirm_misses: int = 2  # dwells without a pulse, at every antenna orientation, before a signal counts as lost
    min_snr_db: float = 0.0  # a dwell hears a tag if a pulse is this far above the noise floor (0: any pulse)
    center_dwell_s: float = 3.0  # per frequency and antenna orientation at O'
    center_min_pulses: int = 2  # pulses (all orientations) for a tag to count as heard at O'
    max_path_m: float = 300.0
    servo_angles_deg: tuple[float, ...] = (0.0, 90.0)
    enter_hits: int = 3  # before the search: drive on until this many dwells in a row hear the tag
    enter_max_m: float = 150.0  # ... for at most this far
    phase2_for_lone_tag: bool = False  # Four-Path: repeat the four paths when only X is heard at O'
    n_sigma: float = 3.0  # the circle is this many sigma of the prior (8.4: 3)
    min_prior_sigma_m: float = 10.0
    prior_inflate_m: float = 0.0
    min_radius_m: float = 10.0
    max_radius_m: float = 300.0
    circle_fit: str = "detections"  # "loss-points": least squares through them (8.2); "detections": soft disc
    fit_width_m: float = 8.0  # edge width of the soft disc

    def validate(self) -> None:
        from twin.scenario.errors import FieldError

        if self.strategy not in ("four-path", "twelve-path"):
            raise FieldError("strategy", "must be 'four-path' or 'twelve-path'")
        if self.circle_fit not in ("detections", "loss-points"):
            raise FieldError("circle_fit", "must be 'detections' or 'loss-points'")
        if self.dwell_s <= 0 or self.center_dwell_s <= 0:
            raise FieldError("dwell_s", "dwell times must be positive")
        if self.confirm_misses < 1:
            raise FieldError("confirm_misses", "must be >= 1")
        if self.max_path_m <= 0:
            raise FieldError("max_path_m", "must be positive")
        if not self.servo_angles_deg:
            raise FieldError("servo_angles_deg", "needs at least one angle")


@dataclass
class Evidence:
    """What the search paths saw of one tag: loss (and entry) points, and every dwell
    position that heard it or not (metres)."""

    points: list = field(default_factory=list)
    hits: list = field(default_factory=list)
    misses: list = field(default_factory=list)

    def add(self, other: "Evidence") -> None:
        self.points += other.points
        self.hits += other.hits
        self.misses += other.misses


@dataclass
class TagInit:
    """The local search's output for one tag."""

    tag: str
    frequency_mhz: float
    points_xy_m: list[tuple[float, float]]
    circle: CircleFit | None
    prior_mean: np.ndarray | None = None
    prior_cov: np.ndarray | None = None
    reason: str = ""  # why there is no prior

    @property
    def ok(self) -> bool:
        return self.prior_mean is not None

    @property
    def sensing_radius_m(self) -> float | None:
        return None if self.circle is None else self.circle.radius_m


@dataclass
class LocalSearchResult:
    strategy: str
    first: str  # the tag that triggered it
    origin_xy_m: tuple[float, float]
    center_xy_m: tuple[float, float] | None
    inits: dict[str, TagInit]  # every tag heard, by name
    time_s: float
    travel_m: float
    n_paths: int
    aborted: str | None = None
    paths: list[list[tuple[float, float]]] = field(default_factory=list)
    edge: bool = False  # phase 1 found no circle around O: O was at the fuzzy edge of the range


def path_end(water, start, direction_rad: float, max_m: float, tol_m: float = 1.0) -> tuple[tuple[float, float], bool]:
    """Farthest point along the ray from ``start`` (m) within ``max_m`` that the straight
    segment reaches in navigable water (``WaterMap.visible``); True if the shore cut it."""
    s = np.asarray(start, dtype=float)
    u = np.array([math.cos(direction_rad), math.sin(direction_rad)])
    far = s + max_m * u
    if water.visible(tuple(s), tuple(far)):
        return (float(far[0]), float(far[1])), False
    lo, hi = 0.0, max_m
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if water.visible(tuple(s), tuple(s + mid * u)):
            lo = mid
        else:
            hi = mid
    p = s + lo * u
    return (float(p[0]), float(p[1])), True


class _Tracker:
    """Per-frequency heard/lost state along one search path.

    A signal is lost when the last ``confirm`` dwells at *every* antenna orientation
    missed it (a tag abeam sits in the null of a loop along the heading: misses at that
    orientation alone say nothing)."""

    def __init__(self, freqs, heard_at_start: set, confirm: int, start_xy, orientations, min_snr_db: float = 0.0):
        self.confirm = confirm
        self.min_snr_db = min_snr_db
        self.orients = [self._key(a) for a in orientations]
        self._keys: dict[float, int] = {}
        self.last_heard = {f: (tuple(start_xy) if f in heard_at_start else None) for f in freqs}
        self.last_miss = {f: None for f in freqs}
        self.misses = {f: {o: (0 if f in heard_at_start else confirm) for o in self.orients} for f in freqs}
        self.inside = {f: f in heard_at_start for f in freqs}
        self.points: dict[float, list] = {f: [] for f in freqs}
        self.first_miss = {f: None for f in freqs}
        self.hits: dict[float, list] = {f: [] for f in freqs}
        self.misses_xy: dict[float, list] = {f: [] for f in freqs}

    @staticmethod
    def _key(angle_rad: float) -> int:
        return int(round(math.degrees(angle_rad))) % 180

    def lost(self, f) -> bool:
        m = self.misses[f]
        return not m or min(m.values()) >= self.confirm  # every orientation's last ``confirm`` missed

    def update(self, d) -> None:
        f = d.frequency_mhz
        heard = d.n_pulses > 0 and (self.min_snr_db <= 0 or d.snr_db >= self.min_snr_db)
        (self.hits if heard else self.misses_xy)[f].append(d.xy_m)
        o = self._keys.get(d.servo_rad)  # ``_key`` of each servo angle once (a function of the angle)
        if o is None:
            o = self._keys[d.servo_rad] = self._key(d.servo_rad)
        if heard:
            if not self.inside[f]:  # entered the circle on this path
                if self.last_miss[f] is not None:
                    a, b = self.last_miss[f], d.xy_m
                    self.points[f].append((0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])))
                self.inside[f] = True
            self.last_heard[f] = d.xy_m
            for k in self.misses[f]:
                self.misses[f][k] = 0
            self.first_miss[f] = None
        else:
            self.misses[f][o] = self.misses[f].get(o, 0) + 1
            self.last_miss[f] = d.xy_m
            if self.first_miss[f] is None:
                self.first_miss[f] = d.xy_m
            if self.inside[f] and self.lost(f):
                a = self.last_heard[f] if self.last_heard[f] is not None else d.xy_m
                b = self.first_miss[f] or d.xy_m
                self.points[f].append((0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])))
                self.inside[f] = False

    def all_lost(self) -> bool:
        return all(self.lost(f) for f in self.misses)


def _search_path(env, robot, ctx, water, start, direction_rad, tags, heard_at_start, p: LocalSearchParams,
                 should_stop, paths_log, back: bool = True):
    """One search path out from ``start`` (and back to it when ``back``); value: (points
    by frequency, reason or None)."""
    freqs = [t.frequency_mhz for t in tags]
    goal, _cut = path_end(water, start, direction_rad, p.max_path_m)
    angles = [math.radians(a) for a in p.servo_angles_deg]
    tr = _Tracker(freqs, heard_at_start, p.confirm_misses, start, angles, p.min_snr_db)
    abort = {"why": None}

    def on_listen(d):
        tr.update(d)
        why = should_stop() if should_stop else None
        if why:
            abort["why"] = why
            return why
        return "lost" if tr.all_lost() else None

    out = yield env.process(drive_and_scan(env, robot, goal, lambda: freqs, p.dwell_s, on_listen, angles))
    far = out.end_xy_m
    paths_log.append([tuple(start), far])
    # still heard at the end (shore or max length): no loss point for those
    if out.goto.reason == "battery empty":
        abort["why"] = "battery empty"
    elif back:
        res = yield robot.vehicle.goto(*start)
        if not res.reached and res.reason == "battery empty":
            abort["why"] = "battery empty"
    ev = {f: Evidence(tr.points[f], tr.hits[f], tr.misses_xy[f]) for f in freqs}
    return ev, abort["why"]


@dataclass
class Entry:
    """Where the local search starts (O) and how it got there."""

    origin_xy_m: tuple[float, float]
    entered: bool  # heard ``enter_hits`` times in a row
    driven_m: float


def enter_circle(env, robot, ctx, tag, goal_xy, p: LocalSearchParams, should_stop=None):
    """SimPy process: from a first detection at the fuzzy edge of the range (a lone pulse
    at 130 m is as likely as a miss at 60 m), drive on towards ``goal_xy`` (the lane)
    listening to ``tag`` only, antenna alternating, until ``enter_hits`` dwells in a row
    hear it: that point is O, well inside the sensing circle (8.2 assumes O on it).
    If the signal is lost again, or after ``enter_max_m``, O is the position of the
    strongest pulse heard, driven back to. Value: ``Entry``."""
    import numpy as np

    here = robot.vehicle.pose()
    start = (here.x_m, here.y_m)
    d = math.dist(start, goal_xy)
    if d > p.enter_max_m:
        g = np.asarray(start) + (np.asarray(goal_xy) - np.asarray(start)) * (p.enter_max_m / d)
        goal_xy = (float(g[0]), float(g[1]))
    angles = [math.radians(a) for a in p.servo_angles_deg]
    tr = _Tracker([tag.frequency_mhz], {tag.frequency_mhz}, p.confirm_misses, start, angles, p.min_snr_db)
    state = {"streak": 0, "best": (-math.inf, start)}

    def on_listen(dw):
        tr.update(dw)
        heard = dw.n_pulses > 0 and (p.min_snr_db <= 0 or dw.snr_db >= p.min_snr_db)
        state["streak"] = state["streak"] + 1 if heard else 0
        if heard and dw.rssi_dbm > state["best"][0]:
            state["best"] = (dw.rssi_dbm, dw.xy_m)
        if state["streak"] >= p.enter_hits:
            return "entered"
        why = should_stop() if should_stop else None
        if why:
            return why
        return "lost" if tr.all_lost() else None

    out = yield env.process(drive_and_scan(env, robot, goal_xy, lambda: [tag.frequency_mhz], p.dwell_s,
                                           on_listen, angles))
    driven = out.goto.distance_m
    if out.stopped_by == "entered":
        return Entry(out.end_xy_m, True, driven)
    best = state["best"][1]
    res = yield robot.vehicle.goto(*best)
    return Entry(best, False, driven + res.distance_m)


def _make_init(tag, ev: Evidence, p: LocalSearchParams) -> TagInit:
    points = ev.points
    if len(points) < 2:
        return TagInit(tag.name, tag.frequency_mhz, points, None,
                       reason=f"local search: {len(points)} loss point(s), a circle needs at least 2")
    try:
        c = fit_circle(points)
    except ValueError as exc:
        return TagInit(tag.name, tag.frequency_mhz, points, None, reason=f"local search: {exc}")
    if p.circle_fit == "detections" and c.radius_m >= p.min_radius_m:
        c = fit_disc_detections(ev.hits, ev.misses, c, p.fit_width_m) or c
    if not p.min_radius_m <= c.radius_m <= p.max_radius_m:
        return TagInit(tag.name, tag.frequency_mhz, points, c,
                       reason=f"local search: fitted radius {c.radius_m:.0f} m outside "
                              f"[{p.min_radius_m:g}, {p.max_radius_m:g}] m")
    mean, cov = prior_from_circle(c, p.n_sigma, p.min_prior_sigma_m, p.prior_inflate_m)
    return TagInit(tag.name, tag.frequency_mhz, points, c, mean, cov)


def _emit_circles(env, robot, ctx, inits, name):
    for ti in inits.values():
        if ti.circle is not None:
            ctx.telemetry.emit("circle", env.now, robot=robot.name, tag=ti.tag, center_xy_m=list(ti.circle.center_xy_m),
                               radius_m=ti.circle.radius_m, name=name)


def four_path(env, robot, ctx, water, first, origin_xy, candidates, p: LocalSearchParams, should_stop=None):
    """SimPy process: Four-Path from ``origin_xy`` for tag ``first`` (``TagInfo``);
    ``candidates``: the tags that may be in the aggregation (not yet localized). Value:
    ``LocalSearchResult``."""
    t0 = env.now
    o = (float(origin_xy[0]), float(origin_xy[1]))
    a0 = math.radians(p.alpha_deg)
    dirs = [a0 + k * math.pi / 2 for k in range(4)]
    paths: list = []
    pts: dict[str, Evidence] = {first.name: Evidence()}
    ctx.phase(robot.name, "local search", f"four-path phase 1 for {first.name}")
    aborted = None
    for k, a in enumerate(dirs):  # the last path need not come back: O' is next
        got, aborted = yield from _search_path(env, robot, ctx, water, o, a, [first], {first.frequency_mhz}, p,
                                               should_stop, paths, back=k < 3)
        pts[first.name].add(got[first.frequency_mhz])
        if aborted:
            break
    inits = {first.name: _make_init(first, pts[first.name], p)}
    _emit_paths(env, robot, ctx, paths)
    _emit_circles(env, robot, ctx, inits, "four-path phase 1")
    if aborted or not inits[first.name].ok:
        c = inits[first.name].circle
        edge = not aborted and (c is None or c.radius_m < p.min_radius_m)
        return _result("four-path", first, o, None, inits, env.now - t0, len(paths), aborted, paths, edge)
    c1 = inits[first.name].circle.center_xy_m
    here = robot.vehicle.pose()
    centre = water.nearest_water_point(c1, from_xy=(here.x_m, here.y_m))
    ctx.telemetry.emit("plan", env.now, robot=robot.name, next_xy_m=list(centre),
                       why=f"four-path: centre O' of {first.name}'s circle (r = {inits[first.name].circle.radius_m:.0f} m)")
    yield robot.vehicle.goto(*centre)
    heard = yield env.process(scan_here(env, robot, [t.frequency_mhz for t in candidates], p.center_dwell_s,
                                        [math.radians(x) for x in p.servo_angles_deg], p.center_min_pulses))
    group = [t for t in candidates if t.frequency_mhz in heard]
    ctx.log(f"{robot.name}: at O' heard {', '.join(t.name for t in group) or 'nothing'}", robot=robot.name)
    for t in group:
        _detected(env, robot, ctx, t, heard[t.frequency_mhz], centre)
    if first.frequency_mhz not in heard:  # X must be heard at the centre of its own circle
        i = inits[first.name]
        inits[first.name] = TagInit(i.tag, i.frequency_mhz, i.points_xy_m, i.circle,
                                    reason="local search: not heard at the centre of its own circle (inconsistent)")
    if not group or (len(group) == 1 and group[0].name == first.name and not p.phase2_for_lone_tag):
        return _result("four-path", first, o, centre, inits, env.now - t0, len(paths), None, paths)
    ctx.phase(robot.name, "local search", f"four-path phase 2: {len(group)} tag(s) heard at O'")
    got_all: dict[float, Evidence] = {t.frequency_mhz: Evidence() for t in group}
    start_paths = len(paths)
    for k, a in enumerate(dirs):
        got, aborted = yield from _search_path(env, robot, ctx, water, centre, a, group,
                                               {t.frequency_mhz for t in group}, p, should_stop, paths, back=k < 3)
        for f, v in got.items():
            got_all[f].add(v)
        if aborted:
            break
    for t in group:
        ev = Evidence()
        if t.name == first.name:
            ev.add(pts[first.name])
        ev.add(got_all[t.frequency_mhz])
        inits[t.name] = _make_init(t, ev, p)
    _emit_paths(env, robot, ctx, paths[start_paths:])
    _emit_circles(env, robot, ctx, inits, "four-path")
    return _result("four-path", first, o, centre, inits, env.now - t0, len(paths), aborted, paths)


def twelve_path(env, robot, ctx, water, first, origin_xy, candidates, p: LocalSearchParams, should_stop=None):
    """SimPy process: Twelve-Path from ``origin_xy``: twelve paths pi/6 apart, each
    scanning every candidate frequency. Value: ``LocalSearchResult``."""
    t0 = env.now
    o = (float(origin_xy[0]), float(origin_xy[1]))
    a0 = math.radians(p.alpha_deg)
    paths: list = []
    cands = list(candidates)
    pts: dict[float, Evidence] = {t.frequency_mhz: Evidence() for t in cands}
    ctx.phase(robot.name, "local search", f"twelve-path for {first.name}, {len(cands)} frequencies")
    aborted = None
    for k in range(12):
        got, aborted = yield from _search_path(env, robot, ctx, water, o, a0 + k * math.pi / 6, cands,
                                               {first.frequency_mhz}, p, should_stop, paths, back=k < 11)
        for f, v in got.items():
            pts[f].add(v)
        if aborted:
            break
    inits = {}
    for t in cands:
        if pts[t.frequency_mhz].hits or t.name == first.name:
            inits[t.name] = _make_init(t, pts[t.frequency_mhz], p)
    _emit_paths(env, robot, ctx, paths)
    _emit_circles(env, robot, ctx, inits, "twelve-path")
    return _result("twelve-path", first, o, None, inits, env.now - t0, len(paths), aborted, paths)


def _emit_paths(env, robot, ctx, paths):
    for seg in paths:
        ctx.telemetry.emit("path", env.now, robot=robot.name, name="local_search", points_xy_m=[list(q) for q in seg])


def _detected(env, robot, ctx, tag, rssi, xy):
    out = ctx.outcomes[tag.name]
    if not out.detected:
        out.detected, out.reason = True, "detected, no fix yet"
    ctx.telemetry.emit("detection", env.now, robot=robot.name, tag=tag.name, frequency_mhz=tag.frequency_mhz,
                       rssi_dbm=rssi, xy_m=list(xy))


def _result(strategy, first, o, centre, inits, dt, n_paths, aborted, paths, edge=False):
    """``travel_m``: the paths out and back plus O -> O' (straight-line estimate)."""
    travel = sum(2.0 * math.dist(a, b) for a, b in paths)
    if centre is not None:
        travel += math.dist(o, centre)
    return LocalSearchResult(strategy, first.name, o, centre, inits, float(dt), travel, n_paths, aborted, paths,
                             edge)

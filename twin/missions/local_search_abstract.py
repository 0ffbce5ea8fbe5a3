"""Four-Path and Twelve-Path local search (thesis 8.2) in the abstract setting of 8.3.

Pure geometry: tag i is heard exactly inside its sensing disc (centre X_i, radius r_i);
the robot moves at speed v and stops every ``step_m`` to sample the frequencies it is
tracking, each taking ``t_sample_s`` (8.3: "we may periodically stop the robot while
sampling the frequencies"); ``eps_s`` is charged per search path (Eq 8.1's epsilon).

A search path from P along u samples at P + k step u, k = 1, 2, ...; where a tracked
tag switches from heard to unheard (or back) the boundary point is taken halfway
between the two samples. The path ends at the first sample where no tracked tag is
heard (or at ``max_path_m``), and the robot drives back to P: each path is driven twice.

* ``four_path``: phase 1 from the first detection O: four paths at alpha + k pi/2
  tracking X only; circle fit through X's boundary points (``twin.missions.circles``);
  drive to the centre O'; sample the whole frequency list; phase 2: four paths from O'
  tracking every tag heard at O'. X's circle uses both phases' points.
* ``twelve_path``: twelve paths from O at alpha + k pi/6 tracking the whole frequency
  list (membership of the aggregation is unknown until the end).

Both return a ``LocalSearchResult`` with the time, the distance, the samples and a
``CircleFit`` per tag that got at least two distinct boundary points.
Units: metres, seconds, radians CCW from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .circles import CircleFit, fit_circle

ALPHA_NORTH = math.pi / 2.0  # phase-1 first direction: a fixed global direction (8.2.1)


@dataclass(frozen=True)
class DiscWorld:
    """Tags with disc sensing: ``targets`` (n, 2) m, ``radii`` (n,) m."""

    targets: np.ndarray
    radii: np.ndarray

    def heard(self, p, idx: Sequence[int]) -> np.ndarray:
        t = self.targets[list(idx)]
        return np.hypot(t[:, 0] - p[0], t[:, 1] - p[1]) <= self.radii[list(idx)]


@dataclass
class PathLog:
    """One search path: where it went and the boundary points per tag index."""

    start_xy: tuple[float, float]
    direction_rad: float
    length_m: float
    samples: int  # sample stops
    points: dict[int, list[tuple[float, float]]]


@dataclass
class LocalSearchResult:
    strategy: str
    time_s: float
    travel_m: float
    sample_s: float  # time spent sampling
    n_paths: int
    circles: dict[int, CircleFit]
    points: dict[int, list[tuple[float, float]]]
    heard: set[int]  # tags heard at any time
    paths: list[PathLog] = field(default_factory=list)
    center_xy_m: tuple[float, float] | None = None  # O' (four-path)


def search_path(world: DiscWorld, start, direction_rad: float, tracked: Sequence[int], step_m: float,
                max_path_m: float) -> PathLog:
    """Drive from ``start`` along ``direction_rad`` sampling ``tracked`` every ``step_m``
    until none of them is heard (or ``max_path_m``); see the module docstring.

    Closed form per disc: the ray P + s u is inside disc i for s in [s_in, s_out], so
    sample k (at s = k step) hears i iff s_in <= k step <= s_out."""
    p0 = np.asarray(start, dtype=float)
    u = np.array([math.cos(direction_rad), math.sin(direction_rad)])
    tracked = list(tracked)
    kmax = max(1, int(math.ceil(max_path_m / step_m - 1e-9)))
    ivals = []  # (first heard sample, last heard sample) per tracked disc, or None
    for i in tracked:
        w = p0 - world.targets[i]
        b = float(w @ u)
        disc = b * b - (float(w @ w) - float(world.radii[i]) ** 2)
        if disc < 0:
            ivals.append(None)
            continue
        q = math.sqrt(disc)
        s_in, s_out = -b - q, -b + q
        k0 = max(int(math.ceil(s_in / step_m - 1e-12)), 0)
        k1 = int(math.floor(s_out / step_m + 1e-12))
        ivals.append((k0, k1) if k1 >= k0 else None)
    # first sample k >= 1 heard by no tracked disc
    k_end, moved = 1, True
    while moved and k_end < kmax:
        moved = False
        for iv in ivals:
            if iv is not None and iv[0] <= k_end <= iv[1]:
                k_end, moved = iv[1] + 1, True
    k_end = min(k_end, kmax)
    points: dict[int, list[tuple[float, float]]] = {}
    for i, iv in zip(tracked, ivals):
        if iv is None:
            continue
        k0, k1 = iv
        pts = []
        if 0 < k0 <= k_end:  # entered on this path (start outside)
            m = p0 + (k0 - 0.5) * step_m * u
            pts.append((float(m[0]), float(m[1])))
        if k1 + 1 <= k_end and k1 >= max(k0, 0) and (k0 <= k_end):  # left on this path
            m = p0 + (k1 + 0.5) * step_m * u
            pts.append((float(m[0]), float(m[1])))
        if pts:
            points[i] = pts
    s = min(k_end * step_m, max_path_m)
    return PathLog((float(p0[0]), float(p0[1])), direction_rad, s, k_end, points)


def _fit_all(points: dict[int, list]) -> dict[int, CircleFit]:
    out = {}
    for i, pts in points.items():
        try:
            out[i] = fit_circle(pts)
        except ValueError:
            pass
    return out


def _merge(into: dict[int, list], more: dict[int, list]) -> None:
    for i, v in more.items():
        into.setdefault(i, []).extend(v)


def _run_paths(world, start, directions, tracked, step_m, max_path_m, speed_mps, t_sample_s, eps_s):
    logs = [search_path(world, start, a, tracked, step_m, max_path_m) for a in directions]
    travel = sum(2.0 * L.length_m for L in logs)
    samples = sum(L.samples for L in logs) * len(tracked)
    return logs, travel, samples * t_sample_s, travel / speed_mps + samples * t_sample_s + eps_s * len(logs)


def four_path(world: DiscWorld, origin, first: int, n_frequencies: int, *, speed_mps: float = 1.0,
              t_sample_s: float = 0.03, step_m: float = 2.0, eps_s: float = 0.0, alpha_rad: float = ALPHA_NORTH,
              max_path_m: float = 400.0) -> LocalSearchResult:
    """Four-Path (8.2.2, Figure 8.5b) from the first detection ``origin`` of tag ``first``;
    ``n_frequencies`` is the lake's list, sampled once at the centre O'."""
    o = np.asarray(origin, dtype=float)
    dirs = [alpha_rad + k * math.pi / 2.0 for k in range(4)]
    logs1, travel, samp, t = _run_paths(world, o, dirs, [first], step_m, max_path_m, speed_mps, t_sample_s, eps_s)
    points: dict[int, list] = {}
    for L in logs1:
        _merge(points, L.points)
    circles = _fit_all(points)
    heard = {first}
    if first not in circles:  # no circle: the search ends with nothing but X
        return LocalSearchResult("four-path", t, travel, samp, 4, circles, points, heard, logs1)
    c = np.array(circles[first].center_xy_m)
    d = float(np.hypot(*(c - o)))
    travel += d
    t += d / speed_mps + n_frequencies * t_sample_s
    samp += n_frequencies * t_sample_s
    here = [int(i) for i in np.nonzero(world.heard(c, range(len(world.radii))))[0]]
    heard |= set(here)
    logs2: list[PathLog] = []
    if here:
        logs2, tr2, s2, t2 = _run_paths(world, c, dirs, here, step_m, max_path_m, speed_mps, t_sample_s, eps_s)
        travel += tr2
        samp += s2
        t += t2
        for L in logs2:
            _merge(points, L.points)
    circles = _fit_all(points)
    return LocalSearchResult("four-path", t, travel, samp, 4 + len(logs2), circles, points, heard,
                             logs1 + logs2, (float(c[0]), float(c[1])))


def twelve_path(world: DiscWorld, origin, first: int, n_frequencies: int, *, speed_mps: float = 1.0,
                t_sample_s: float = 0.03, step_m: float = 2.0, eps_s: float = 0.0, alpha_rad: float = ALPHA_NORTH,
                max_path_m: float = 400.0) -> LocalSearchResult:
    """Twelve-Path (8.2.3, Figure 8.7): twelve paths pi/6 apart from ``origin``, each
    sampling the whole frequency list (``n_frequencies``; the tags of ``world`` are its
    first entries, the others are never heard here)."""
    o = np.asarray(origin, dtype=float)
    dirs = [alpha_rad + k * math.pi / 6.0 for k in range(12)]
    tracked = list(range(len(world.radii)))
    logs = [search_path(world, o, a, tracked, step_m, max_path_m) for a in dirs]
    travel = sum(2.0 * L.length_m for L in logs)
    samples = sum(L.samples for L in logs) * max(n_frequencies, len(tracked))
    t = travel / speed_mps + samples * t_sample_s + eps_s * len(logs)
    points: dict[int, list] = {}
    for L in logs:
        _merge(points, L.points)
    heard = {first} | set(points)
    return LocalSearchResult("twelve-path", t, travel, samples * t_sample_s, 12, _fit_all(points), points, heard, logs)


# --------------------------------------------------------------------------- 8.3 setup
@dataclass(frozen=True)
class Aggregation:
    """One aggregation (Definition 1): its tags' indices into the lake list, the world of
    its tags alone, and where the robot first detects it (O, the first tag)."""

    world: DiscWorld
    origin_xy_m: tuple[float, float]
    first: int  # index within ``world``


def is_aggregation(targets, radii) -> bool:
    """Definition 1: every pair closer than r* = min_i r_i."""
    t = np.asarray(targets, dtype=float).reshape(-1, 2)
    if len(t) < 2:
        return True
    d = np.hypot(t[:, None, 0] - t[None, :, 0], t[:, None, 1] - t[None, :, 1])
    return bool(np.all(d[np.triu_indices(len(t), 1)] < float(np.min(radii))))


def make_aggregation(rng: np.random.Generator, size: int, r_range_m=(50.0, 100.0),
                     approach_from_m: float = 1000.0, step_m: float = 2.0) -> Aggregation:
    """Section 8.3: radii uniform in ``r_range_m``; tags uniform in a disc of radius r*/2
    (so all pairs are closer than r*: Definition 1); the robot comes in from a direction
    uniform on the circle and detects the first disc its approach enters, at a sample up
    to ``step_m`` inside it."""
    radii = rng.uniform(r_range_m[0], r_range_m[1], size)
    rstar = float(radii.min())
    rho = 0.5 * rstar * np.sqrt(rng.uniform(0.0, 1.0, size)) * (1.0 - 1e-9)
    ang = rng.uniform(0.0, 2.0 * math.pi, size)
    targets = np.column_stack([rho * np.cos(ang), rho * np.sin(ang)])
    phi = rng.uniform(0.0, 2.0 * math.pi)
    u = np.array([math.cos(phi), math.sin(phi)])
    far = approach_from_m * u  # drive from far along -u towards the aggregation
    best = None
    for i in range(size):  # entry distance of the ray far - s u into disc i
        w = far - targets[i]
        b = float(w @ u)
        c = float(w @ w) - radii[i] ** 2
        disc = b * b - c
        if disc < 0:
            continue
        s_in = b - math.sqrt(disc)
        if best is None or s_in < best[0]:
            best = (s_in, i)
    s_in, first = best
    s_det = (math.floor(s_in / step_m) + 1) * step_m if step_m > 0 else s_in  # first sample inside
    o = far - s_det * u
    if not np.hypot(*(o - targets[first])) <= radii[first]:
        o = far - (s_in + 1e-6) * u
    return Aggregation(DiscWorld(targets, radii), (float(o[0]), float(o[1])), first)


def split_fish(rng: np.random.Generator, n_fish: int, n_aggregations: int) -> list[int]:
    """8.3: ``n_aggregations`` aggregations of at least one fish each; the remaining
    fish are assigned uniformly at random."""
    if not 1 <= n_aggregations <= n_fish:
        raise ValueError("need 1 <= n_aggregations <= n_fish")
    sizes = np.ones(n_aggregations, dtype=int)
    for k in rng.integers(0, n_aggregations, n_fish - n_aggregations):
        sizes[k] += 1
    return sizes.tolist()


@dataclass(frozen=True)
class TrialOutcome:
    """One strategy over one lake's aggregations: total time and what it initialized."""

    time_s: float
    travel_m: float
    initialized: int  # tags with a circle from >= 3 distinct points or a diameter
    consistent: int  # of those, true position inside the fitted circle (the 3-sigma prior)
    n_fish: int
    center_error_m: list[float]
    radius_error_m: list[float]


def evaluate(aggs: Sequence[Aggregation], strategy: str, n_frequencies: int, **kw) -> TrialOutcome:
    """Run ``strategy`` ("four-path" | "twelve-path") on each aggregation; sum the times."""
    fn = {"four-path": four_path, "twelve-path": twelve_path}[strategy]
    t = travel = 0.0
    init = cons = n = 0
    cerr, rerr = [], []
    for a in aggs:
        res = fn(a.world, a.origin_xy_m, a.first, n_frequencies, **kw)
        t += res.time_s
        travel += res.travel_m
        n += len(a.world.radii)
        for i, c in res.circles.items():
            init += 1
            e = float(np.hypot(*(np.array(c.center_xy_m) - a.world.targets[i])))
            cons += int(e <= c.radius_m)
            cerr.append(e)
            rerr.append(c.radius_m - float(a.world.radii[i]))
    return TrialOutcome(t, travel, init, cons, n, cerr, rerr)

"""Search coverage (thesis 8.1 and [16]): boustrophedon lanes over the lake or regions.

The search phase only has to bring the robot within detection range of every tag: with
a detection range ``r`` (thesis 8.1: 100-200 m, less for deep fish) parallel lanes
``2 r (1 - overlap)`` apart cover the area. ``lanes`` cuts straight lines at that spacing
with the navigable water (islands make holes, so a line may give several segments);
``order_lanes`` chains the segments into one tour, each driven in the direction that
starts nearest to where the robot is, choosing the next segment by water-route distance
(around islands). Nothing here is SimPy: the executive drives the tour and scans.

Units: metres, radians CCW from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, MultiLineString, Polygon

XY = tuple[float, float]

MAX_LANES = 100  # sweep lines per plan: planning a tour is quadratic in the lanes and takes
# seconds at 100 (a lake 20 km across at the default 100 m detection range)
MAX_SEGMENTS = 3 * MAX_LANES  # lane pieces once islands cut the lines


@dataclass(frozen=True)
class Lane:
    """One straight coverage segment, driven from ``start_xy`` to ``end_xy``."""

    start_xy: XY
    end_xy: XY
    lane: int  # index of the sweep line it lies on
    region: int = 0

    @property
    def length_m(self) -> float:
        return math.dist(self.start_xy, self.end_xy)

    def reversed(self) -> "Lane":
        return Lane(self.end_xy, self.start_xy, self.lane, self.region)


def lane_spacing_m(detection_range_m: float, overlap: float = 0.25) -> float:
    """Distance between lanes, m: 2 r (1 - overlap) (a sensing disc of radius r swept
    along each lane; ``overlap`` of the disc's width is shared with the neighbour lane
    against the detection range's spread)."""
    if detection_range_m <= 0:
        raise ValueError("detection_range_m must be positive")
    if not 0.0 <= overlap < 1.0:
        raise ValueError("overlap must be in [0, 1)")
    return 2.0 * detection_range_m * (1.0 - overlap)


def sweep_angle_rad(area) -> float:
    """Lane direction that minimizes turns: along the long side of the area's minimum
    rotated rectangle (rad, in [0, pi))."""
    rect = shapely.minimum_rotated_rectangle(area)
    c = np.asarray(rect.exterior.coords)[:4]
    e = np.diff(np.vstack([c, c[:1]]), axis=0)
    k = int(np.argmax(np.hypot(e[:, 0], e[:, 1])))
    return math.atan2(e[k, 1], e[k, 0]) % math.pi


def _segments(geom) -> list[LineString]:
    if geom.is_empty:
        return []
    if isinstance(geom, LineString):
        return [geom]
    if isinstance(geom, MultiLineString):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, LineString)]


def _sweep_lines(area, spacing_m: float, angle_rad: float | None):
    """(angle, centre, area rotated so lanes are horizontal, number of sweep lines)."""
    ang = sweep_angle_rad(area) if angle_rad is None else float(angle_rad)
    c = area.centroid
    rot = affinity.rotate(area, -ang, origin=c, use_radians=True)  # lanes become horizontal
    _, y0, _, y1 = rot.bounds
    return ang, c, rot, max(1, int(math.ceil((y1 - y0) / spacing_m)))


def lane_count(water, regions: Sequence[Sequence[XY]] | None, spacing_m: float,
               angle_rad: float | None = None) -> int:
    """How many sweep lines ``region_lanes`` would cut (without cutting them)."""
    areas = [Polygon(pts).intersection(water) for pts in regions] if regions else [water]
    return sum(_sweep_lines(a, spacing_m, angle_rad)[3] for a in areas if not a.is_empty)


def lanes(area, spacing_m: float, angle_rad: float | None = None, min_length_m: float = 1.0,
          region: int = 0, trim_m: float = 0.5) -> list[Lane]:
    """Lane segments covering ``area`` (a shapely (Multi)Polygon of navigable water, m).

    Sweep lines at ``angle_rad`` (default ``sweep_angle_rad``) are ``spacing_m`` apart,
    the first and last at most ``spacing_m / 2`` inside the area's extent, and are cut
    with the area: islands split a line into several segments. Segments shorter than
    ``min_length_m`` are dropped; each end is pulled ``trim_m`` inside (an end exactly on
    the shore would not see the rest of the water in a visibility test). Lanes are returned line by line, each line's segments
    in sweep order, all pointing the same way (``order_lanes`` orients them)."""
    if spacing_m <= 0:
        raise ValueError("spacing_m must be positive")
    if area.is_empty:
        return []
    ang, c, rot, n = _sweep_lines(area, spacing_m, angle_rad)
    if n > MAX_LANES:
        raise ValueError(f"{n:,} lanes {spacing_m:g} m apart (limit {MAX_LANES})")
    x0, y0, x1, y1 = rot.bounds
    height = y1 - y0
    # centre the n lines in the extent: gaps of at most spacing/2 at both ends
    ys = y0 + 0.5 * (height - (n - 1) * spacing_m) + spacing_m * np.arange(n)
    out: list[Lane] = []
    shapely.prepare(rot)
    for k, y in enumerate(ys):
        line = LineString([(x0 - 1.0, y), (x1 + 1.0, y)])
        segs = sorted(_segments(rot.intersection(line)), key=lambda s: min(s.coords[0][0], s.coords[-1][0]))
        for s in segs:
            if s.length < max(min_length_m, 2.0 * trim_m + 1e-9):
                continue
            (ax, ay), (bx, by) = s.coords[0], s.coords[-1]
            if ax > bx:
                (ax, ay), (bx, by) = (bx, by), (ax, ay)
            ax, bx = ax + trim_m, bx - trim_m
            back = affinity.rotate(LineString([(ax, ay), (bx, by)]), ang, origin=c, use_radians=True)
            p, q = back.coords[0], back.coords[-1]
            out.append(Lane((float(p[0]), float(p[1])), (float(q[0]), float(q[1])), k, region))
    return out


def region_lanes(water, regions: Sequence[Sequence[XY]] | None, spacing_m: float,
                 angle_rad: float | None = None) -> list[Lane]:
    """Lanes over each region (polygon, m) cut with ``water``; the whole ``water`` when
    ``regions`` is empty or None. Each region keeps its own lane direction. ValueError
    beyond ``MAX_LANES`` lines or ``MAX_SEGMENTS`` pieces."""
    n = lane_count(water, regions, spacing_m, angle_rad)
    if n > MAX_LANES:
        raise ValueError(f"{n:,} lanes {spacing_m:g} m apart (limit {MAX_LANES})")
    if not regions:
        out = lanes(water, spacing_m, angle_rad)
    else:
        out = []
        for i, pts in enumerate(regions):
            area = Polygon(pts).intersection(water)
            out += lanes(area, spacing_m, angle_rad, region=i)
    if len(out) > MAX_SEGMENTS:
        raise ValueError(f"islands cut the lanes into {len(out):,} pieces (limit {MAX_SEGMENTS})")
    return out


def share_lanes(segments: Sequence[Lane], index: int, count: int) -> list[Lane]:
    """Share ``index`` of ``count``: the sweep lines split into ``count`` contiguous strips
    of about equal lane length, so ``count`` robots each cover a strip of the lake."""
    if count <= 1:
        return list(segments)
    keys = sorted({(s.region, s.lane) for s in segments})
    length = dict.fromkeys(keys, 0.0)
    for s in segments:
        length[(s.region, s.lane)] += s.length_m
    total = sum(length.values()) or 1.0
    owner, done = {}, 0.0
    for k in keys:  # a line goes to the strip holding the middle of its length
        owner[k] = min(int((done + length[k] / 2) / total * count), count - 1)
        done += length[k]
    return [s for s in segments if owner[(s.region, s.lane)] == index]


def order_lanes(segments: Sequence[Lane], start_xy: XY,
                distance: Callable[[XY, XY], float] | None = None,
                line_penalty_m: float = 0.0, first: tuple[int, bool] | None = None) -> list[Lane]:
    """Chain lane segments into a tour from ``start_xy``: repeatedly take the unvisited
    segment with the cheapest entry and drive it from that end. The cost of an entry is
    its ``distance`` (default straight line; pass ``WaterMap.route_length`` to go around
    islands) plus ``line_penalty_m`` for every sweep line skipped beyond the neighbour
    (so the tour sweeps line by line, boustrophedon, instead of hopping to whatever
    lane end is nearest and stranding lanes behind). Ties favour the nearer line."""
    left = list(segments)
    tour: list[Lane] = []
    here = (float(start_xy[0]), float(start_xy[1]))
    last_lane = None
    while left:
        # candidates by straight-line distance (a lower bound of any route): evaluate
        # ``distance`` only while the bound can still beat the best found
        cands = []
        for i, s in enumerate(left):
            for flip in (False, True):
                entry = s.end_xy if flip else s.start_xy
                jump = 0 if last_lane is None else abs(s.lane - last_lane)
                pen = line_penalty_m * max(jump - 1, 0)
                cands.append((math.dist(here, entry) + pen, jump, i, flip, entry, pen))
        cands.sort(key=lambda c: (c[0], c[1]))
        best = None
        for lower, jump, i, flip, entry, pen in cands:
            if best is not None and lower > best[0][0] + 1e-6:
                break
            d = lower if distance is None else distance(here, entry) + pen
            key = (round(d, 6), jump)
            if best is None or key < best[0]:
                best = (key, i, flip)
        _, i, flip = best
        s = left.pop(i)
        s = s.reversed() if flip else s
        tour.append(s)
        here, last_lane = s.end_xy, s.lane
    return tour


def plan_tour(segments: Sequence[Lane], start_xy: XY,
              distance: Callable[[XY, XY], float] | None = None,
              line_penalty_m: float = 0.0, max_starts: int = 12) -> list[Lane]:
    """``order_lanes`` from the best first segment: tries the ``max_starts`` lane ends
    nearest ``start_xy`` as the entry and keeps the tour with the least transit."""
    if not segments:
        return []
    ends = sorted(((math.dist(start_xy, s.end_xy if f else s.start_xy), i, f)
                   for i, s in enumerate(segments) for f in (False, True)))[:max_starts]
    best = None
    for _, i, f in ends:
        tour = order_lanes(segments, start_xy, distance, line_penalty_m, first=(i, f))
        off = tour_length_m(tour, start_xy, distance)[1]
        if best is None or off < best[0] - 1e-6:
            best = (off, tour)
    return best[1]


def tour_length_m(tour: Sequence[Lane], start_xy: XY,
                  distance: Callable[[XY, XY], float] | None = None) -> tuple[float, float]:
    """(lane metres, transit metres) of a tour from ``start_xy``."""
    dist = distance or (lambda a, b: math.dist(a, b))
    here = start_xy
    on, off = 0.0, 0.0
    for s in tour:
        off += dist(here, s.start_xy)
        on += s.length_m
        here = s.end_xy
    return on, off


def covered_fraction(area, tour: Sequence[Lane], radius_m: float) -> float:
    """Fraction of ``area`` within ``radius_m`` of some lane (the disc-sensor coverage)."""
    if not tour:
        return 0.0
    swept = shapely.union_all([LineString([s.start_xy, s.end_xy]).buffer(radius_m) for s in tour])
    return float(swept.intersection(area).area / area.area)

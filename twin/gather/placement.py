"""PlaceSensors (thesis Algorithm 9.1, after Tekdas et al. [87]) over shapely regions.

``R = sqrt(U* / (pi sigma^2))``, ``R' = 2R / 4^(1/3)``. While some of the target area T
is left: pick a point x of it, put three measurement locations on the circle of radius
R' about x at 0, 120 and 240 degrees, and remove the disc D(x, 2R) from T. Lemma 9.1: a
target anywhere in D(x, 2R) is then localized by the three bearings of S(x) with an
uncertainty (Eq 9.4) under 5.5 U*.

"Pick a point" is done on a fine grid of T (spacing R/4, plus samples along its
boundary) in row order, removing the candidates within 2R - R/4 of x (so every point of
T near a removed candidate is within 2R of x); then the discs' exact union is subtracted
from T and any sliver left gets a covering point of its own, so every point of T is
within 2R of a covering point. Locations on land, outside the lake or closer to the
shore than the vehicle may go are moved to the nearest water reachable from the start,
and the uncertainty that the moved locations achieve over T is evaluated and reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from scipy.spatial import cKDTree

from .uncertainty import covering_radius_m, set_uncertainty

LEMMA_9_1_FACTOR = 5.5  # U(S(x), y) < 5.5 U* for y in D(x, 2R)
_QUAD_SEGS = 32  # polygon discs are inscribed: covered by the polygon implies by the disc


@dataclass(frozen=True)
class Placement:
    """The output of PlaceSensors: covering points, measurement locations and the check."""

    u_star_m2: float
    sigma_rad: float
    R_m: float  # the radius of D(x, R); targets within 2R of x are covered
    R_prime_m: float  # radius of the circle the three locations lie on
    disjoint_radius_m: float  # covering points are more than twice this apart (Lemma 9.2 discs)
    covering_xy_m: np.ndarray  # (k, 2) the points x
    locations_xy_m: np.ndarray  # (3k, 2) S = U S(x), in order x0s1, x0s2, x0s3, x1s1, ...
    planned_xy_m: np.ndarray  # (3k, 2) where Algorithm 9.1 put them, before moving into water
    moved_m: np.ndarray  # (3k,) how far each location was moved into the water
    checked_points: int  # points of T the uncertainty was evaluated at
    u_max_m2: float  # worst U_sigma(S, w) over those points with the locations as moved
    u_median_m2: float
    fraction_above_bound: float  # share of those points above 5.5 U*

    @property
    def bound_m2(self) -> float:
        return LEMMA_9_1_FACTOR * self.u_star_m2

    def summary(self) -> dict:
        return {"u_star_m2": self.u_star_m2, "sigma_deg": math.degrees(self.sigma_rad), "R_m": self.R_m,
                "R_prime_m": self.R_prime_m, "covering_points": len(self.covering_xy_m),
                "locations": len(self.locations_xy_m), "locations_moved": int((self.moved_m > 0.0).sum()),
                "max_moved_m": float(self.moved_m.max()) if len(self.moved_m) else 0.0,
                "checked_points": self.checked_points, "u_max_m2": self.u_max_m2, "u_median_m2": self.u_median_m2,
                "bound_m2": self.bound_m2, "fraction_above_bound": self.fraction_above_bound}


def _samples(area, spacing: float) -> np.ndarray:
    """Grid points of ``area`` in row order (y, then x), then points along its boundary."""
    x0, y0, x1, y1 = area.bounds
    xs = np.arange(x0 + spacing / 2, x1, spacing)
    ys = np.arange(y0 + spacing / 2, y1, spacing)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    grid = grid[shapely.contains_xy(area, grid[:, 0], grid[:, 1])] if len(grid) else grid.reshape(0, 2)
    edge = []
    for ring in shapely.get_parts(shapely.boundary(area)):
        n = max(int(math.ceil(ring.length / spacing)), 1)
        pts = shapely.line_interpolate_point(ring, np.linspace(0.0, ring.length, n, endpoint=False))
        edge.append(shapely.get_coordinates(pts))
    return np.vstack([grid, *edge]) if edge else grid


def _cover(area, R: float) -> np.ndarray:
    """Covering points x such that every point of ``area`` is within 2R of one of them,
    each more than 2R - R/4 from the others."""
    h = R / 4.0
    cand = _samples(area, h)
    alive = np.ones(len(cand), dtype=bool)
    tree = cKDTree(cand)
    chosen = []
    for i in range(len(cand)):  # row order: the "arbitrary point" of Algorithm 9.1
        if not alive[i]:
            continue
        chosen.append(cand[i])
        alive[tree.query_ball_point(cand[i], 2.0 * R - h)] = False
    chosen = [tuple(c) for c in chosen]
    discs = shapely.buffer(shapely.points(np.asarray(chosen).reshape(-1, 2)), 2.0 * R, quad_segs=_QUAD_SEGS)
    left = shapely.difference(area, shapely.union_all(discs)) if chosen else area
    for _ in range(100_000):  # slivers the grid missed: each step removes a disc of radius 2R
        if left.is_empty or left.area <= 1e-9 * max(area.area, 1.0):
            break
        p = left.representative_point()
        chosen.append((p.x, p.y))
        left = shapely.difference(left, p.buffer(2.0 * R, quad_segs=_QUAD_SEGS))
    return np.asarray(chosen, dtype=float).reshape(-1, 2)


def place_sensors(regions, u_star_m2: float, sigma_rad: float, water=None, start_xy=None) -> Placement:
    """Algorithm 9.1 over ``regions`` (a shapely (Multi)Polygon, metres) for the
    uncertainty threshold ``u_star_m2`` (m^2) and bearing sigma ``sigma_rad``.
    ``water``: a ``twin.physics.navigation.WaterMap``; T is clipped to the lake and the
    locations are moved to its navigable water (reachable from ``start_xy``)."""
    if not (u_star_m2 > 0.0 and math.isfinite(u_star_m2)):
        raise ValueError(f"U* must be a positive area in m^2, not {u_star_m2!r}")
    if not (0.0 < sigma_rad < math.pi / 2):
        raise ValueError(f"sigma must be between 0 and 90 deg, not {math.degrees(sigma_rad):g} deg")
    area = shapely.make_valid(regions)
    if water is not None:
        area = shapely.intersection(area, water.lake)
    area = shapely.union_all([g for g in shapely.get_parts(area) if g.geom_type in ("Polygon", "MultiPolygon")])
    if area.is_empty or area.area <= 0.0:
        raise ValueError("the regions cover no water")
    R = covering_radius_m(u_star_m2, sigma_rad)
    Rp = 2.0 * R / 4.0 ** (1.0 / 3.0)
    covering = _cover(area, R)
    ang = np.arange(3) * 2.0 * math.pi / 3.0
    ring = Rp * np.column_stack([np.cos(ang), np.sin(ang)])
    planned = (covering[:, None, :] + ring[None, :, :]).reshape(-1, 2)
    located = planned.copy()
    if water is not None:
        inside = water.contains(planned)
        for i in np.flatnonzero(~inside):
            located[i] = water.nearest_water_point(planned[i], from_xy=start_xy)
        if start_xy is not None:  # a location in water the start cannot reach: the nearest that it can
            part = water.part_of(start_xy)
            for i in range(len(located)):
                if part >= 0 and water.part_of(located[i]) != part:
                    located[i] = water.nearest_water_point(located[i], from_xy=start_xy)
    moved = np.hypot(*(located - planned).T)
    check = _samples(area, R / 2.0)
    u = set_uncertainty(located, check, sigma_rad)
    return Placement(u_star_m2=float(u_star_m2), sigma_rad=float(sigma_rad), R_m=R, R_prime_m=Rp,
                     disjoint_radius_m=R - R / 8.0,
                     covering_xy_m=covering, locations_xy_m=located, planned_xy_m=planned, moved_m=moved,
                     checked_points=len(check), u_max_m2=float(u.max()) if len(u) else 0.0,
                     u_median_m2=float(np.median(u)) if len(u) else 0.0,
                     fraction_above_bound=float(np.mean(u > LEMMA_9_1_FACTOR * u_star_m2)) if len(u) else 0.0)


__all__ = ["LEMMA_9_1_FACTOR", "Placement", "place_sensors"]

"""The GatherData tour (thesis 9.2): one closed tour from the start through every
measurement location, its cost (Eq 9.5) and the bounds it is judged by.

The tour is solved by LKH-3 (Helsgaun's Lin-Kernighan-Helsgaun heuristic, the reference
heuristic for Euclidean TSPs), as bundled by the ``elkai`` package. The instance goes to
LKH as TSPLIB ``EUC_2D`` coordinates in centimetres with a fixed ``SEED``, one run and one
trial, Delaunay candidate edges and 3-opt sequential moves, and no time limit: LKH is
deterministic under those settings, so the same locations give the same tour (a time
limit, as in fast-tsp, would make the tour depend on the machine's load). Measured by
hand on the loaded 2-core machine: 4,500 random points in 1.7 s within 2 % of the
Beardwood-Halton-Hammersley length; OR-Tools' routing local search took 20 s for 400
(``benchmarks/bench_gather.py`` times the whole plan).

elkai reads its problem text in time quadratic in its size (~20 s for 13,572 points),
so more than ``block`` locations are cut into square cells of about ``block``: the
cells are ordered by an LKH tour of their centroids from the start, each cell's
locations get their own closed LKH tour, and that tour is opened at the edge that best
joins the previous cell's last location to the next cell's centroid. Legs are straight
lines here; the vehicle routes them around islands, and ``tour_cost_s`` counts them
routed when given the ``WaterMap``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LEMMA_9_2_ALPHA = 0.4786  # any tour of n >= 3 disjoint discs of radius R is at least n alpha R / 2
THEOREM_9_1_BETA = 6.6687
THEOREM_9_1_FACTOR = 1.0 + 2.0 * THEOREM_9_1_BETA / LEMMA_9_2_ALPHA  # 28.9: GatherData within this of OPT
BLOCK = 2000  # locations solved as one LKH instance
_SCALE = 100.0  # EUC_2D distances are rounded to integers: centimetres
# LKH parameters (LKH-3 user guide): deterministic (fixed seed, no time limit) and fast on
# thousands of points: Delaunay candidates (no O(n^2) subgradient ascent), 3-opt moves, one trial
_LKH_PARAMS = ("RUNS = 1\nMAX_TRIALS = 1\nSEED = 1\nTRACE_LEVEL = 0\nCANDIDATE_SET_TYPE = DELAUNAY\n"
               "SUBGRADIENT = NO\nMOVE_TYPE = 3\nINITIAL_TOUR_ALGORITHM = GREEDY\nPROBLEM_FILE = :stdin:\n")


@dataclass(frozen=True)
class Tour:
    order: np.ndarray  # indices into the locations, in visiting order (the start not included)
    length_m: float  # closed: start -> locations in order -> start, straight legs

    def xy(self, start_xy, locations_xy) -> np.ndarray:
        """The tour as points, start first and last."""
        loc = np.asarray(locations_xy, dtype=float).reshape(-1, 2)
        s = np.asarray(start_xy, dtype=float).reshape(1, 2)
        return np.vstack([s, loc[self.order], s])


def _closed(points: np.ndarray) -> np.ndarray:
    """LKH's closed tour of ``points`` (n, 2) as indices, starting at index 0."""
    n = len(points)
    if n <= 3:
        return np.arange(n)
    from elkai import _elkai  # solve_problem(params, problem): LKH-3 on TSPLIB text

    cm = np.rint((points - points.min(axis=0)) * _SCALE).astype(np.int64)
    problem = (f"TYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
               + "".join(f"{i + 1} {x} {y}\n" for i, (x, y) in enumerate(cm.tolist())) + "EOF\n")
    order = np.asarray(_elkai.solve_problem(_LKH_PARAMS, problem), dtype=int) - 1
    if len(order) != n or not np.array_equal(np.sort(order), np.arange(n)):  # say so rather than guess
        raise RuntimeError(f"LKH returned {len(order)} of {n} points")
    return np.roll(order, -int(np.flatnonzero(order == 0)[0]))


def plan_tour(start_xy, locations_xy, block: int = BLOCK) -> Tour:
    """A closed tour from ``start_xy`` through every one of ``locations_xy`` (m), each
    visited once."""
    loc = np.asarray(locations_xy, dtype=float).reshape(-1, 2)
    s = np.asarray(start_xy, dtype=float).reshape(2)
    if len(loc) == 0:
        return Tour(np.zeros(0, dtype=int), 0.0)
    if len(loc) + 1 <= block:
        order = _closed(np.vstack([s, loc]))[1:] - 1
    else:
        order = _blocked_tour(s, loc, block)
    pts = np.vstack([s, loc[order], s])
    return Tour(order, float(np.hypot(*np.diff(pts, axis=0).T).sum()))


def _opened(pts: np.ndarray, cycle: np.ndarray, here: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """The closed ``cycle`` over ``pts`` as a path, cut at the edge (either direction)
    that makes ``here -> path -> toward`` shortest."""
    a, b = pts[cycle], pts[np.roll(cycle, -1)]  # edge k: cycle[k] -> cycle[k+1]
    edge = np.hypot(*(a - b).T)
    # forward path starts at cycle[k+1] and ends at cycle[k]; the reverse starts at cycle[k]
    fwd = np.hypot(*(b - here).T) + np.hypot(*(a - toward).T) - edge
    rev = np.hypot(*(a - here).T) + np.hypot(*(b - toward).T) - edge
    k = int(np.argmin(np.minimum(fwd, rev)))
    if fwd[k] <= rev[k]:
        return np.roll(cycle, -(k + 1))
    return np.roll(cycle, -(k + 1))[::-1]


def _blocked_tour(s: np.ndarray, loc: np.ndarray, block: int) -> np.ndarray:
    x0, y0 = loc.min(axis=0)
    x1, y1 = loc.max(axis=0)
    side = math.sqrt(max((x1 - x0) * (y1 - y0), 1.0) * block / len(loc))
    cx = np.floor((loc[:, 0] - x0) / side).astype(np.int64)
    cy = np.floor((loc[:, 1] - y0) / side).astype(np.int64)
    keys = cx * (int(cy.max()) + 1) + cy
    cells = [np.flatnonzero(keys == k) for k in np.unique(keys)]
    centroids = np.array([loc[c].mean(axis=0) for c in cells])
    cell_order = _closed(np.vstack([s, centroids]))[1:] - 1
    order, here = [], s
    for i, k in enumerate(cell_order):
        members = cells[k]
        toward = centroids[cell_order[i + 1]] if i + 1 < len(cell_order) else s
        path = _opened(loc[members], _closed(loc[members]), here, toward)
        order.extend(members[path].tolist())
        here = loc[order[-1]]
    return np.asarray(order, dtype=int)


def tour_cost_s(tour_xy, speed_mps: float, measurement_s: float, water=None) -> float:
    """Eq 9.5 in seconds: travel time of the closed tour plus ``n tau`` of measuring
    (``tour_xy`` from ``Tour.xy``: start first and last). With ``water`` (a WaterMap)
    each leg is its route around islands."""
    pts = np.asarray(tour_xy, dtype=float)
    return route_length_m(pts, water) / speed_mps + (len(pts) - 2) * measurement_s


def route_length_m(tour_xy, water=None) -> float:
    """Length of the polyline ``tour_xy`` (m); with ``water`` each leg routed around islands."""
    pts = np.asarray(tour_xy, dtype=float)
    if water is None:
        return float(np.hypot(*np.diff(pts, axis=0).T).sum())
    return float(sum(water.route_length(a, b) for a, b in zip(pts[:-1], pts[1:])))


def tsp_lower_bound_m(n_disjoint_discs: int, R_m: float) -> float:
    """Lemma 9.2: any tour visiting ``n >= 3`` disjoint discs of radius R is at least
    ``n alpha R / 2`` long (alpha = 0.4786); 0 for fewer discs."""
    return n_disjoint_discs * LEMMA_9_2_ALPHA * R_m / 2.0 if n_disjoint_discs >= 3 else 0.0


__all__ = ["BLOCK", "LEMMA_9_2_ALPHA", "THEOREM_9_1_FACTOR", "Tour", "plan_tour", "route_length_m", "tour_cost_s",
           "tsp_lower_bound_m"]

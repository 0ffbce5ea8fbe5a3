"""The GatherData tour (thesis 9.2): one closed tour from the start through every
measurement location, its cost (Eq 9.5) and the bounds it is judged by.

The tour is solved by Google OR-Tools' routing library (``ortools.constraint_solver``):
a well-kept, widely used solver whose cheapest-arc construction and 2-opt / Or-opt /
relocate local search give tours within a few per cent of optimal on Euclidean
instances, deterministically (no time limit: the local search runs to its local optimum,
so the same locations give the same tour on every machine). Up to ``block`` locations
are solved as one instance. More (a square kilometre at a small U* has thousands) are cut
into square cells of about ``block`` locations; the cells are ordered by a tour of their
centroids and each cell is an open path from the location nearest the previous cell's
exit, both solved by OR-Tools. Distances are straight lines; legs are routed around
islands by the vehicle (and counted routed in ``tour_cost_s`` when a ``WaterMap`` is given).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LEMMA_9_2_ALPHA = 0.4786  # any tour of n >= 3 disjoint discs of radius R is at least n alpha R / 2
THEOREM_9_1_FACTOR = 1.0 + 2.0 * 6.6687 / LEMMA_9_2_ALPHA  # 28.9: GatherData within this of OPT
_SCALE = 100.0  # OR-Tools takes integer arc costs: centimetres


@dataclass(frozen=True)
class Tour:
    order: np.ndarray  # indices into the locations, in visiting order (the start not included)
    length_m: float  # closed: start -> locations in order -> start, straight legs

    def xy(self, start_xy, locations_xy) -> np.ndarray:
        """The tour as points, start first and last."""
        loc = np.asarray(locations_xy, dtype=float).reshape(-1, 2)
        s = np.asarray(start_xy, dtype=float).reshape(1, 2)
        return np.vstack([s, loc[self.order], s])


def _dist(p: np.ndarray) -> np.ndarray:
    return np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1])


def _solve(points: np.ndarray, start: int, end: int | None) -> list[int]:
    """OR-Tools: visiting order of ``points`` from ``start``; closed (back to ``start``)
    when ``end`` is None, else an open path ending at ``end`` (a free end: pass a dummy
    node at zero distance from all, see ``_open_path``)."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = len(points)
    if n <= 2:
        return [i for i in range(n) if i != start] if end is None else [i for i in range(n) if i not in (start, end)]
    cost = np.rint(_dist(points) * _SCALE).astype(np.int64)
    if end is not None:
        cost[:, end] = 0
        cost[end, :] = 0
    manager = pywrapcp.RoutingIndexManager(n, 1, [start], [start if end is None else end])
    routing = pywrapcp.RoutingModel(manager)
    arc = routing.RegisterTransitMatrix(cost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(arc)
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    search.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    solution = routing.SolveWithParameters(search)
    if solution is None:  # cannot happen for a complete graph; say so rather than guess
        raise RuntimeError("OR-Tools found no tour")
    order, index = [], routing.Start(0)
    while not routing.IsEnd(index):
        node = manager.IndexToNode(index)
        if node != start:
            order.append(node)
        index = solution.Value(routing.NextVar(index))
    return order


def _open_path(points: np.ndarray, start: int) -> list[int]:
    """Order of ``points`` for a path from ``start`` that may end anywhere."""
    with_dummy = np.vstack([points, points[start]])
    return [i for i in _solve(with_dummy, start, len(points)) if i < len(points)]


def plan_tour(start_xy, locations_xy, block: int = 400) -> Tour:
    """A closed tour from ``start_xy`` through every one of ``locations_xy`` (m)."""
    loc = np.asarray(locations_xy, dtype=float).reshape(-1, 2)
    s = np.asarray(start_xy, dtype=float).reshape(2)
    if len(loc) == 0:
        return Tour(np.zeros(0, dtype=int), 0.0)
    if len(loc) + 1 <= block:
        order = np.asarray(_solve(np.vstack([s, loc]), 0, None), dtype=int) - 1
    else:
        order = _blocked_tour(s, loc, block)
    pts = np.vstack([s, loc[order], s])
    return Tour(order, float(np.hypot(*np.diff(pts, axis=0).T).sum()))


def _blocked_tour(s: np.ndarray, loc: np.ndarray, block: int) -> np.ndarray:
    x0, y0 = loc.min(axis=0)
    x1, y1 = loc.max(axis=0)
    side = math.sqrt(max((x1 - x0) * (y1 - y0), 1.0) * block / len(loc))
    cx = np.floor((loc[:, 0] - x0) / side).astype(int)
    cy = np.floor((loc[:, 1] - y0) / side).astype(int)
    keys = cx * 1_000_003 + cy
    cells = [np.flatnonzero(keys == k) for k in np.unique(keys)]
    centroids = np.array([loc[c].mean(axis=0) for c in cells])
    cell_order = np.asarray(_solve(np.vstack([s, centroids]), 0, None), dtype=int) - 1
    order, here = [], s
    for k in cell_order:
        members = cells[k]
        pts = loc[members]
        first = int(np.argmin(np.hypot(*(pts - here).T)))
        path = [first, *_open_path(pts, first)] if len(pts) > 1 else [first]
        order.extend(members[path])
        here = loc[order[-1]]
    return np.asarray(order, dtype=int)


def tour_cost_s(tour_xy, speed_mps: float, measurement_s: float, water=None) -> float:
    """Eq 9.5 in seconds: travel time of the closed tour plus ``n tau`` of measuring
    (``tour_xy`` from ``Tour.xy``: start first and last). With ``water`` (a WaterMap)
    each leg is its route around islands."""
    pts = np.asarray(tour_xy, dtype=float)
    if water is None:
        travel = float(np.hypot(*np.diff(pts, axis=0).T).sum())
    else:
        travel = sum(water.route_length(a, b) for a, b in zip(pts[:-1], pts[1:]))
    return travel / speed_mps + (len(pts) - 2) * measurement_s


def tsp_lower_bound_m(n_disjoint_discs: int, R_m: float) -> float:
    """Lemma 9.2: any tour visiting ``n >= 3`` disjoint discs of radius R is at least
    ``n alpha R / 2`` long (alpha = 0.4786); 0 for fewer discs."""
    return n_disjoint_discs * LEMMA_9_2_ALPHA * R_m / 2.0 if n_disjoint_discs >= 3 else 0.0


__all__ = ["LEMMA_9_2_ALPHA", "THEOREM_9_1_FACTOR", "Tour", "plan_tour", "tour_cost_s", "tsp_lower_bound_m"]

"""Geofence and shortest-path routing in a lake (local ENU metres).

The lake is a shapely ``Polygon`` (shoreline as exterior, islands as holes; a
``MultiPolygon`` of several basins works too). Navigable water is the lake shrunk by
``clearance_m`` with mitre joins, so every navigable point is at least ``clearance_m``
from land (the mitre is conservative at headlands and exact along straight shores).

Routing. A shortest path in a polygonal domain bends only at reflex vertices of the
domain (island corners, headlands). ``WaterMap`` keeps those vertices, their visibility
graph and the all-pairs shortest distances (Dijkstra, ``scipy.sparse.csgraph``), all
precomputed once. A query tests the straight line, then the visibility of start and goal
to every node in one vectorized sweep, then takes the minimum of
``|s-i| + D[i, j] + |j-g|`` over all (i, j): no per-query graph search. On a small lake
(the default: 16 edges, 5 nodes) the same tests, sums and first minimum are done in plain
floats, bit for bit the array answer and several times faster there; a map remembers its
routes (the budget asks the way home from the same points again), and ``water_map``
builds one map per lake geometry in a process (a sweep's runs share it).

Visibility tolerance. A segment is "visible" when it does not cross the boundary of the
navigable water grown by ``EPS_M`` (1 micrometre). The nodes lie strictly inside that
grown polygon, so segments that run along a shore or touch an island corner are legal,
and the test needs no special cases for touching or collinear edges. Routes therefore
stay inside the navigable water to within ``EPS_M``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient

CLEARANCE_M = 3.0  # default distance kept from any shore (see ``WaterMap``)
EPS_M = 1e-6  # visibility / geofence tolerance, metres
SNAP_INSET_M = 0.5  # how far inside the navigable water a snapped start or goal lands
_CHUNK = 1 << 18  # segment x edge pairs per vectorized block (memory bound)
SCALAR_EDGES = 128  # up to this many boundary edges, one segment is tested in plain floats
SCALAR_PAIRS = 512  # and up to this many nodes x edges, a route's graph stage too
_MEMO = 4096  # routes remembered per map (cleared when full)

XY = tuple[float, float]


class Unreachable(ValueError):
    """No water route: ``reason`` says why; ``suggestion`` is the nearest navigable point
    of the start's part of the lake (or None)."""

    def __init__(self, reason: str, point: Sequence[float] | None = None,
                 suggestion: XY | None = None):
        self.reason = reason
        self.point = None if point is None else (float(point[0]), float(point[1]))
        self.suggestion = suggestion
        super().__init__(f"{reason}: {self.point}" if point is not None else reason)


def path_length(points: Sequence[Sequence[float]]) -> float:
    """Length of a polyline, metres."""
    if 2 <= len(points) <= 8 and isinstance(points, list):  # a route: plain floats, the same sum as numpy's
        x0, y0 = float(points[0][0]), float(points[0][1])  # (below 8 terms numpy adds in order)
        dx, dy = [], []
        for q in points[1:]:
            x, y = float(q[0]), float(q[1])
            dx.append(x - x0)
            dy.append(y - y0)
            x0, y0 = x, y
        total = 0.0
        for h in np.hypot(dx, dy).tolist():
            total += h
        return total
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return 0.0
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def _parts(geom) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [orient(geom, 1.0)]
    return [orient(g, 1.0) for g in geom.geoms if isinstance(g, Polygon) and not g.is_empty]


def _rings(poly: Polygon):
    yield poly.exterior
    yield from poly.interiors


def _edge_table(edges: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-edge terms of the orientation tests: (qx1, qy1, qx2, qy2, ex, ey, c)."""
    qx1, qy1, qx2, qy2 = (np.ascontiguousarray(c) for c in edges.T)
    ex, ey = qx2 - qx1, qy2 - qy1
    return qx1, qy1, qx2, qy2, ex, ey, ex * qy1 - ey * qx1


def _blocked(ax, ay, bx, by, et: tuple[np.ndarray, ...]) -> np.ndarray:
    """(m,) bool: segment a-b intersects (or touches) any edge of table ``et``."""
    ax, ay, bx, by = (np.asarray(v, dtype=float).reshape(-1, 1) for v in (ax, ay, bx, by))
    qx1, qy1, qx2, qy2, ex, ey, c = et
    m = ax.shape[0]
    out = np.zeros(m, dtype=bool)
    if m == 0 or len(ex) == 0:
        return out
    step = max(1, _CHUNK // len(ex))
    for lo in range(0, m, step):
        sl = slice(lo, lo + step)
        axs, ays, bxs, bys = ax[sl], ay[sl], bx[sl], by[sl]
        d1 = ex * ays - ey * axs - c  # side of a w.r.t. each edge
        d2 = ex * bys - ey * bxs - c
        sx, sy = bxs - axs, bys - ays
        k = sx * ays - sy * axs
        d3 = sx * qy1 - sy * qx1 - k  # side of each edge end w.r.t. the segment
        d4 = sx * qy2 - sy * qx2 - k
        hit = (d1 * d2 <= 0.0)
        hit &= (d3 * d4 <= 0.0)
        out[sl] = hit.any(axis=1)
    return out


def _blocked_one(ax: float, ay: float, bx: float, by: float, rows: list) -> bool:
    """``_blocked`` for one segment in plain floats (the same products, differences and
    comparisons, so the same answer bit for bit), edges as rows of its table; faster on
    a small lake than the array code, whose cost there is the calls."""
    sx, sy = bx - ax, by - ay
    k = sx * ay - sy * ax
    for qx1, qy1, qx2, qy2, ex, ey, c in rows:
        if (ex * ay - ey * ax - c) * (ex * by - ey * bx - c) <= 0.0 \
                and (sx * qy1 - sy * qx1 - k) * (sx * qy2 - sy * qx2 - k) <= 0.0:
            return True
    return False


def navigable_water(polygon: Polygon | MultiPolygon, clearance_m: float, mitre_limit: float = 5.0) -> list[Polygon]:
    """The parts of ``polygon`` at least ``clearance_m`` from its boundary (mitre joins,
    conservative at headlands); empty when none is left."""
    lake = shapely.make_valid(polygon) if not polygon.is_valid else polygon
    water = lake.buffer(-clearance_m, join_style="mitre", mitre_limit=mitre_limit) if clearance_m > 0 else lake
    return _parts(water)


_MAPS: dict = {}  # (lake WKB, clearance, max snap, mitre limit) -> WaterMap, per process


def water_map(polygon: Polygon | MultiPolygon, clearance_m: float = CLEARANCE_M,
              max_snap_m: float | None = None, mitre_limit: float = 5.0) -> "WaterMap":
    """``WaterMap(polygon, ...)``, built once per process for each lake geometry (its
    exact coordinates, WKB) and parameters: a sweep's runs of one lake share it. A map is
    never changed after it is built (its route memo holds exact answers)."""
    key = (shapely.to_wkb(polygon), float(clearance_m), max_snap_m, float(mitre_limit))
    wm = _MAPS.get(key)
    if wm is None:
        if len(_MAPS) >= 16:
            _MAPS.clear()
        wm = _MAPS[key] = WaterMap(polygon, clearance_m, max_snap_m, mitre_limit)
    return wm


class WaterMap:
    """Navigable water of one lake: geofence, nearest water point, shortest routes.

    ``polygon``: lake outline with islands as holes, local metres. ``clearance_m``: the
    minimum distance kept from any shore (3 m default: about 1.5 hull lengths of the 2 m
    boat plus the ~1 m cross-track error of waypoint following; engineering assumption).
    ``max_snap_m``: how far from navigable water a route may start (default
    ``clearance_m + 10``: a pose estimate pushed ashore by ~5 m GPS error, thesis 7.2.2).
    """

    def __init__(self, polygon: Polygon | MultiPolygon, clearance_m: float = CLEARANCE_M,
                 max_snap_m: float | None = None, mitre_limit: float = 5.0):
        if clearance_m < 0:
            raise ValueError("clearance_m must be >= 0")
        self.clearance_m = float(clearance_m)
        self.max_snap_m = self.clearance_m + 10.0 if max_snap_m is None else float(max_snap_m)
        self.lake = shapely.make_valid(polygon) if not polygon.is_valid else polygon
        self.parts = navigable_water(self.lake, self.clearance_m, mitre_limit)
        if not self.parts:
            raise ValueError(f"no navigable water left with clearance {clearance_m} m")
        self.water = self.parts[0] if len(self.parts) == 1 else MultiPolygon(self.parts)
        # each part grown by EPS_M: the tolerance polygon every predicate uses
        self._tol = [p.buffer(EPS_M, join_style="mitre", mitre_limit=10.0) for p in self.parts]
        for g in (*self._tol, self.lake, self.water):
            shapely.prepare(g)
        self._tol_all = self._tol[0] if len(self._tol) == 1 else shapely.union_all(self._tol)
        shapely.prepare(self._tol_all)
        self._lake_tol = self.lake.buffer(EPS_M, join_style="mitre")
        shapely.prepare(self._lake_tol)
        # snapped starts and goals land a little inside the water, never on its edge, where
        # rounding can make every leg out of them graze the boundary and look blocked
        inner = self.water.buffer(-min(SNAP_INSET_M, self.clearance_m / 4 or SNAP_INSET_M))
        self._inner = inner if not inner.is_empty else self.water

        edges = []
        for tol in self._tol:
            for ring in _rings(tol):
                c = np.asarray(ring.coords, dtype=float)
                edges.append(np.hstack([c[:-1], c[1:]]))
        self._edges = _edge_table(np.vstack(edges))
        # a small lake (the default: 16 edges, 5 nodes) is routed in plain floats, faster there
        self._rows = list(zip(*(c.tolist() for c in self._edges))) if len(self._edges[0]) <= SCALAR_EDGES else None

        nodes, comp, nbrs = [], [], []
        for k, part in enumerate(self.parts):
            for ring in _rings(part):
                c = np.asarray(ring.coords, dtype=float)[:-1]
                prv, nxt = np.roll(c, 1, axis=0), np.roll(c, -1, axis=0)
                u, v = c - prv, nxt - c
                cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
                scale = np.hypot(*u.T) * np.hypot(*v.T)
                reflex = cross < -1e-12 * np.maximum(scale, 1e-300)  # right turn: water angle > pi
                nodes.append(c[reflex])
                nbrs.append(np.hstack([prv[reflex], nxt[reflex]]))
                comp.append(np.full(int(reflex.sum()), k))
        self.nodes = np.vstack(nodes) if nodes else np.zeros((0, 2))
        self._comp = np.concatenate(comp) if comp else np.zeros(0, dtype=int)
        self._nbrs = np.vstack(nbrs) if nbrs else np.zeros((0, 4))  # prev xy, next xy
        self._dist, self._pred = self._all_pairs()
        self._small = None
        if self._rows is not None and len(self.nodes) * len(self._rows) <= SCALAR_PAIRS:
            nb = self._nbrs - np.hstack([self.nodes, self.nodes])  # prev - node, next - node, as ``route`` takes them
            self._small = (self.nodes.tolist(), nb.tolist(), self._dist.tolist())
        self._routes: dict = {}  # (start, goal, snap_goal) -> route: the same query, the same answer

    # ---------------------------------------------------------------- precompute
    def _all_pairs(self):
        n = len(self.nodes)
        if n == 0:
            return np.zeros((0, 0)), np.zeros((0, 0), dtype=np.int32)
        i, j = np.triu_indices(n, k=1)
        keep = (self._comp[i] == self._comp[j]) & self._tangent(i, j) & self._tangent(j, i)
        i, j = i[keep], j[keep]  # bitangent pairs only: no shortest path uses the others
        a, b = self.nodes[i], self.nodes[j]
        ok = ~_blocked(a[:, 0], a[:, 1], b[:, 0], b[:, 1], self._edges)
        i, j = i[ok], j[ok]
        w = np.hypot(*(self.nodes[i] - self.nodes[j]).T)
        from scipy.sparse import csr_matrix  # here: ~0.3 s of imports a lake without islands never needs
        from scipy.sparse.csgraph import shortest_path

        graph = csr_matrix((w, (i, j)), shape=(n, n))
        self.n_edges = int(ok.sum())
        dist, pred = shortest_path(graph, method="D", directed=False, return_predecessors=True)
        return dist, pred

    def _tangent(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Line from node j to node i leaves both ring neighbours of i on one side."""
        v, w = self.nodes[i], self.nodes[i] - self.nodes[j]
        p, q = self._nbrs[i, :2] - v, self._nbrs[i, 2:] - v
        return (w[:, 0] * p[:, 1] - w[:, 1] * p[:, 0]) * (w[:, 0] * q[:, 1] - w[:, 1] * q[:, 0]) >= 0

    # ---------------------------------------------------------------- predicates
    def contains(self, xy) -> bool | np.ndarray:
        """True where ``xy`` ((2,) or (n, 2), metres) is navigable water (within EPS_M)."""
        if type(xy) is tuple and len(xy) == 2:
            return bool(shapely.lib.contains_xy(self._tol_all, float(xy[0]), float(xy[1])))
        p = np.asarray(xy, dtype=float)
        r = shapely.contains_xy(self._tol_all, p[..., 0], p[..., 1])
        return bool(r) if p.ndim == 1 else r

    def in_lake(self, xy) -> bool | np.ndarray:
        """True where ``xy`` is inside the lake outline itself (clearance band included)."""
        p = np.asarray(xy, dtype=float)
        r = shapely.contains_xy(self._lake_tol, p[..., 0], p[..., 1])
        return bool(r) if p.ndim == 1 else r

    def part_of(self, xy) -> int:
        """Index of the connected part of navigable water containing ``xy``, -1 if none."""
        x, y = float(xy[0]), float(xy[1])
        for k, tol in enumerate(self._tol):
            if shapely.contains_xy(tol, x, y):
                return k
        return -1

    def nearest_water_point(self, xy, from_xy=None) -> XY:
        """Nearest navigable point to ``xy`` (itself if navigable). With ``from_xy``, the
        nearest point of the part of the lake reachable from ``from_xy``."""
        x, y = float(xy[0]), float(xy[1])
        target = self.water
        if from_xy is not None:
            k = self.part_of(from_xy)
            if k < 0:
                k = self.part_of(self._nearest(self.water, from_xy))
            target = self.parts[k]
            if shapely.contains_xy(self._tol[k], x, y):
                return (x, y)
        elif self.contains((x, y)):
            return (x, y)
        return self._nearest(target, (x, y))

    @staticmethod
    def _nearest(geom, xy) -> XY:
        line = shapely.shortest_line(geom, Point(float(xy[0]), float(xy[1])))
        c = shapely.get_coordinates(line)[0]
        return (float(c[0]), float(c[1]))

    def visible(self, a, b) -> bool:
        """True if the straight segment a-b stays in navigable water (within EPS_M)."""
        a, b = (float(a[0]), float(a[1])), (float(b[0]), float(b[1]))
        if not (self.contains(a) and self.contains(b)):
            return False
        return not self._seg_blocked(a, b)

    # ---------------------------------------------------------------- routing
    def route(self, start_xy, goal_xy, snap_goal: bool = False) -> list[XY]:
        """Shortest water route from ``start_xy`` to ``goal_xy`` as [(x, y), ...] metres,
        start and goal included.

        A start off the navigable water (in the clearance band, or an estimate up to
        ``max_snap_m`` away, e.g. on land by GPS error) is joined to its nearest navigable
        point by a first straight leg; from within ``clearance_m`` that leg provably stays
        in the lake. A goal that is not navigable raises ``Unreachable`` ("goal on land"
        / "goal too close to shore", with ``suggestion``), unless ``snap_goal`` replaces
        it by the nearest reachable navigable point. A goal in another part of the lake
        raises ``Unreachable("goal in a disconnected part of the lake")``.
        """
        s = (float(start_xy[0]), float(start_xy[1]))
        g = (float(goal_xy[0]), float(goal_xy[1]))
        if 0.0 in s or 0.0 in g:  # 0.0 == -0.0 as a key, yet the route holds the one it was given
            return self._route(s, g, snap_goal)
        key = (s, g, bool(snap_goal))
        hit = self._routes.get(key)
        if hit is None:
            if len(self._routes) >= _MEMO:
                self._routes.clear()
            hit = self._routes[key] = tuple(self._route(s, g, snap_goal))
        return list(hit)

    def _route(self, s: XY, g: XY, snap_goal: bool) -> list[XY]:
        prefix: list[XY] = []
        if not self.contains(s):
            s2 = self._nearest(self._inner, s)
            d = math.dist(s, s2)
            if d > self.max_snap_m:
                why = "start too far from navigable water" if self.in_lake(s) else "start on land"
                raise Unreachable(why, s, s2)
            prefix, s = [s], s2
        if not self.contains(g):
            sugg = self.nearest_water_point(g, from_xy=s)
            if snap_goal:
                g = self._nearest(self._inner, sugg)
            else:
                why = "goal too close to shore" if self.in_lake(g) else "goal on land"
                raise Unreachable(why, g, sugg)
        if s == g or not self._seg_blocked(s, g):
            return prefix + [s, g]
        n = len(self.nodes)
        if n == 0:
            raise Unreachable("goal in a disconnected part of the lake", g,
                              self.nearest_water_point(g, from_xy=s))
        if self._small is not None:
            return prefix + self._route_small(s, g)
        px = np.array([s[0], g[0]]).repeat(n)
        py = np.array([s[1], g[1]]).repeat(n)
        nx = np.tile(self.nodes[:, 0], 2)
        ny = np.tile(self.nodes[:, 1], 2)
        # a first (last) bend is a tangent point: both ring neighbours of the node lie on
        # one side of the line to it; test visibility only for those (about half)
        wx, wy = nx - px, ny - py
        pvx, pvy = np.tile(self._nbrs[:, 0], 2) - nx, np.tile(self._nbrs[:, 1], 2) - ny
        nvx, nvy = np.tile(self._nbrs[:, 2], 2) - nx, np.tile(self._nbrs[:, 3], 2) - ny
        cand = (wx * pvy - wy * pvx) * (wx * nvy - wy * nvx) >= 0.0
        idx = np.flatnonzero(cand)
        d = np.full(2 * n, np.inf)
        vis = ~_blocked(px[idx], py[idx], nx[idx], ny[idx], self._edges)
        d[idx[vis]] = np.hypot(wx[idx[vis]], wy[idx[vis]])
        cost = d[:n, None] + self._dist + d[None, n:]
        k = int(np.argmin(cost))
        i, j = divmod(k, n)
        if not np.isfinite(cost[i, j]):
            raise Unreachable("goal in a disconnected part of the lake", g,
                              self.nearest_water_point(g, from_xy=s))
        seq = [j]
        while seq[-1] != i:
            seq.append(int(self._pred[i, seq[-1]]))
        mids = [(float(self.nodes[q, 0]), float(self.nodes[q, 1])) for q in reversed(seq)]
        return prefix + [s] + mids + [g]

    def _seg_blocked(self, a: XY, b: XY) -> bool:
        if self._rows is not None:
            return _blocked_one(a[0], a[1], b[0], b[1], self._rows)
        return bool(_blocked(a[0], a[1], b[0], b[1], self._edges)[0])

    def _route_small(self, s: XY, g: XY) -> list[XY]:
        """The graph stage of ``_route`` in plain floats: the same candidates, distances
        (``np.hypot``) and sums in the same order, and the first minimum as ``argmin``."""
        nodes, nb, dist = self._small
        n, rows = len(nodes), self._rows
        ends = []
        for px, py in (s, g):
            vis, wxs, wys = [], [], []
            for q in range(n):
                nx, ny = nodes[q]
                pvx, pvy, nvx, nvy = nb[q]
                wx, wy = nx - px, ny - py
                if (wx * pvy - wy * pvx) * (wx * nvy - wy * nvx) >= 0.0 and not _blocked_one(px, py, nx, ny, rows):
                    vis.append(q)
                    wxs.append(wx)
                    wys.append(wy)
            d = [math.inf] * n
            for q, h in zip(vis, np.hypot(wxs, wys).tolist()):
                d[q] = h
            ends.append(d)
        ds, dg = ends
        best, bi, bj = math.inf, 0, 0
        for i in range(n):
            a, row = ds[i], dist[i]
            for j in range(n):
                c = a + row[j] + dg[j]
                if c < best:
                    best, bi, bj = c, i, j
        if not best < math.inf:
            raise Unreachable("goal in a disconnected part of the lake", g,
                              self.nearest_water_point(g, from_xy=s))
        seq = [bj]
        while seq[-1] != bi:
            seq.append(int(self._pred[bi, seq[-1]]))
        return [s] + [(float(nodes[q][0]), float(nodes[q][1])) for q in reversed(seq)] + [g]

    path_length = staticmethod(path_length)

    def route_length(self, start_xy, goal_xy) -> float:
        """Length of ``route(start_xy, goal_xy)``, metres."""
        return path_length(self.route(start_xy, goal_xy))

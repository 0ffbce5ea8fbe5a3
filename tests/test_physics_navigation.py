"""WaterMap: routes never leave the water, are shortest, and fail clearly."""

import math

import numpy as np
import pytest
import shapely
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from shapely.geometry import LineString, Polygon, box

from twin.physics.navigation import EPS_M, SNAP_INSET_M, Unreachable, WaterMap, path_length


def _square_lake():
    """200 m square lake, 20 m square island in the middle."""
    return Polygon(box(0, 0, 200, 200).exterior.coords, [box(90, 90, 110, 110).exterior.coords])


def _two_island_lake():
    """Irregular non-convex lake (bays, a headland), a square and a pentagon island."""
    ang = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    r = 400 + 60 * np.sin(3 * ang) + 35 * np.cos(7 * ang)
    shell = np.c_[r * np.cos(ang), r * np.sin(ang)]
    isl1 = box(-150, -60, -60, 40).exterior.coords
    pent = [(120 + 70 * math.cos(a), 30 + 55 * math.sin(a))
            for a in np.linspace(0, 2 * np.pi, 5, endpoint=False)]
    return Polygon(shell, [isl1, pent])


@pytest.fixture(scope="module")
def lake2():
    return WaterMap(_two_island_lake(), clearance_m=3.0)


def _random_water_points(wm, rng, n):
    minx, miny, maxx, maxy = wm.water.bounds
    out = []
    while len(out) < n:
        p = rng.uniform([minx, miny], [maxx, maxy], size=(4 * n, 2))
        out.extend(p[wm.contains(p)].tolist())
    return np.array(out[:n])


def test_square_island_detour_is_the_analytic_optimum():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    r = wm.route((50, 100), (150, 100))
    # inflated island [87, 113]^2 (mitre join): tangent legs to its corners plus one side
    expected = 2 * math.hypot(87 - 50, 113 - 100) + 26.0
    assert abs(path_length(r) - expected) < 1e-6
    assert r[0] == (50.0, 100.0) and r[-1] == (150.0, 100.0)
    assert len(r) == 4


def test_route_no_longer_than_hand_made_detours_on_both_sides():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    water_tol = wm.water.buffer(EPS_M)
    s, g = (40.0, 95.0), (160.0, 108.0)
    best = path_length(wm.route(s, g))
    tried = 0
    for side in (+1, -1):  # north and south of the island
        for off in (0.0, 0.5, 2.0, 10.0, 30.0):
            y = 100 + side * (13 + off)
            for xa, xb in ((87 - off, 113 + off), (80.0, 120.0), (87.0, 113.0)):
                cand = [s, (xa, y), (xb, y), g]
                if water_tol.covers(LineString(cand)):
                    tried += 1
                    assert best <= path_length(cand) + 1e-9
    assert tried >= 10
    # the optimum touches the south corners here (goal is north but start is south)
    south = path_length([s, (87, 87), (113, 87), g])
    north = path_length([s, (87, 113), (113, 113), g])
    assert abs(best - min(south, north)) < 1e-6


def test_500_random_routes_never_leave_the_lake(lake2):
    rng = np.random.default_rng(7)
    pts = _random_water_points(lake2, rng, 1000)
    water_tol = lake2.water.buffer(1e-5)
    shapely.prepare(water_tol)
    segs, detours = [], 0
    for s, g in zip(pts[:500], pts[500:]):
        r = lake2.route(s, g)
        assert r[0] == tuple(s) and r[-1] == tuple(g)
        detours += len(r) > 2
        segs.extend(LineString([a, b]) for a, b in zip(r[:-1], r[1:]))
    inside = shapely.covers(water_tol, np.array(segs))
    assert inside.all(), f"{(~inside).sum()} segments leave the navigable water"
    assert shapely.covers(lake2.lake, np.array(segs)).all()
    assert detours > 100  # the islands and bays really are in the way


def _brute_force_length(wm, s, g):
    """Independent check: visibility graph over ALL water vertices + s, g, using shapely
    covers for visibility and Dijkstra."""
    verts = np.vstack([np.asarray(r.coords)[:-1] for p in wm.parts
                       for r in [p.exterior, *p.interiors]])
    pts = np.vstack([s, g, verts])
    n = len(pts)
    i, j = np.triu_indices(n, 1)
    lines = shapely.linestrings(np.stack([pts[i], pts[j]], axis=1))
    tol = wm.water.buffer(1e-7)
    shapely.prepare(tol)
    ok = shapely.covers(tol, lines)
    w = np.hypot(*(pts[i[ok]] - pts[j[ok]]).T)
    d = shortest_path(csr_matrix((w, (i[ok], j[ok])), shape=(n, n)), directed=False, indices=0)
    return d[1]


def test_routes_match_brute_force_shortest_paths(lake2):
    rng = np.random.default_rng(3)
    pts = _random_water_points(lake2, rng, 24)
    for s, g in zip(pts[:12], pts[12:]):
        assert path_length(lake2.route(s, g)) == pytest.approx(
            _brute_force_length(lake2, s, g), abs=1e-6)


def test_goal_on_land_and_near_shore_are_unreachable_with_suggestion():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    with pytest.raises(Unreachable) as e:
        wm.route((20, 20), (100, 100))  # middle of the island
    assert e.value.reason == "goal on land"
    assert e.value.suggestion is not None and wm.contains(e.value.suggestion)
    assert math.dist(e.value.suggestion, (100, 100)) == pytest.approx(13.0)
    with pytest.raises(Unreachable) as e:
        wm.route((20, 20), (199, 50))  # 1 m from shore, inside the 3 m band
    assert e.value.reason == "goal too close to shore"
    r = wm.route((20, 20), (199, 50), snap_goal=True)
    assert r[-1] == pytest.approx((197.0 - SNAP_INSET_M, 50.0))  # snapped a little inside the water


def test_disconnected_basins():
    # two basins joined by a 4 m channel: with 3 m clearance the channel closes
    lake = shapely.union_all([box(0, 0, 100, 100), box(100, 48, 150, 52), box(150, 0, 250, 100)])
    wm = WaterMap(lake, clearance_m=3.0)
    assert len(wm.parts) == 2
    with pytest.raises(Unreachable) as e:
        wm.route((50, 50), (200, 50))
    assert e.value.reason == "goal in a disconnected part of the lake"
    assert 0 <= e.value.suggestion[0] <= 100  # nearest point of the start's basin
    assert wm.nearest_water_point((125, 50), from_xy=(200, 20))[0] >= 150
    assert WaterMap(lake, clearance_m=1.0).route((50, 50), (200, 50))[-1] == (200.0, 50.0)


def test_start_in_clearance_band_and_slightly_ashore():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    r = wm.route((1.0, 50.0), (100, 150))
    assert r[0] == (1.0, 50.0) and r[1] == pytest.approx((3.0 + SNAP_INSET_M, 50.0))
    r = wm.route((101.0, 111.0), (100, 150))  # 1 m off the island's shore
    assert r[1] == pytest.approx((101.0, 113.0 + SNAP_INSET_M))
    r = wm.route((101.0, 108.0), (100, 150))  # estimate 2 m ashore on the island
    assert r[:2] == [(101.0, 108.0), pytest.approx((101.0, 113.0 + SNAP_INSET_M))]
    assert wm.path_length(r) == pytest.approx(5.0 + SNAP_INSET_M + math.hypot(1.0, 37.0 - SNAP_INSET_M))
    with pytest.raises(Unreachable, match="start on land"):
        wm.route((-20.0, 50.0), (20, 20))  # 23 m from water > max_snap_m = 13 m


def test_geofence_predicates():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    pts = np.array([[50, 50], [1, 50], [100, 100], [-5, 5], [3.0, 50.0]])
    assert wm.contains(pts).tolist() == [True, False, False, False, True]
    assert wm.in_lake(pts).tolist() == [True, True, False, False, True]
    assert wm.contains((50, 50)) is True
    assert wm.nearest_water_point((50, 50)) == (50.0, 50.0)
    assert wm.nearest_water_point((-10, 50)) == pytest.approx((3.0, 50.0))
    assert path_length([(0, 0), (3, 4), (3, 10)]) == 11.0


def test_rerouting_from_a_route_vertex():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    r = wm.route((50, 100), (150, 100))
    again = wm.route(r[1], (150, 100))  # robot stopped on the island corner
    assert again == r[1:]
    assert wm.route((50, 100), (50, 100)) == [(50.0, 100.0), (50.0, 100.0)]


def test_start_just_off_the_water_at_an_island_corner_routes_home():
    """Regression: a start snapped exactly onto the navigable edge near an island's mitred
    corner made every leg out of it look blocked ("disconnected part of the lake")."""
    from twin.scenario import lake_polygon, load_scenario

    root = __import__("pathlib").Path(__file__).parents[1]
    wm = WaterMap(lake_polygon(load_scenario(root / "scenarios" / "default.yaml")))
    route = wm.route((493.6, 452.8), (40, 40))
    assert route[0] == (493.6, 452.8) and wm.contains(route[1])
    assert 500 < path_length(route) < 700


def _outcome(wm, s, g, snap):
    try:
        return wm.route(s, g, snap_goal=snap)
    except Unreachable as exc:
        return (exc.reason, exc.suggestion)


@pytest.mark.parametrize("lake", [_square_lake, _two_island_lake])
def test_plain_float_routing_gives_the_array_routes_bit_for_bit(lake, monkeypatch):
    import twin.physics.navigation as nav

    monkeypatch.setattr(nav, "SCALAR_EDGES", 10**6)
    monkeypatch.setattr(nav, "SCALAR_PAIRS", 10**9)
    fast = WaterMap(lake(), clearance_m=3.0)
    monkeypatch.setattr(nav, "SCALAR_EDGES", 0)
    ref = WaterMap(lake(), clearance_m=3.0)
    assert fast._small is not None and ref._rows is None and ref._small is None
    rng = np.random.default_rng(11)
    minx, miny, maxx, maxy = fast.lake.bounds
    pts = rng.uniform([minx - 20, miny - 20], [maxx + 20, maxy + 20], size=(600, 2))
    pts[:200] = _random_water_points(fast, rng, 200)  # mostly routable pairs, some off the water
    detours = visible = 0
    for k in range(300):
        s, g = tuple(pts[2 * k]), tuple(pts[2 * k + 1])
        a, b = _outcome(fast, s, g, k % 2 == 0), _outcome(ref, s, g, k % 2 == 0)
        assert a == b
        seen = fast.visible(s, g)
        assert seen == ref.visible(s, g)
        visible += seen
        detours += isinstance(a, list) and len(a) > 2
        if isinstance(a, list) and k % 2:  # route_length does not snap the goal
            assert fast.route_length(s, g) == float(np.hypot(*np.diff(np.asarray(a), axis=0).T).sum())
    assert detours > 20 and visible > 20


def test_a_remembered_route_is_a_fresh_list():
    wm = WaterMap(_square_lake(), clearance_m=3.0)
    r = wm.route((50, 100), (150, 100))
    r.append((0.0, 0.0))
    assert wm.route((50, 100), (150, 100)) == r[:-1]


def test_path_length_of_a_short_list_sums_as_numpy():
    rng = np.random.default_rng(5)
    for n in range(2, 11):
        for _ in range(300):
            pts = [tuple(p) for p in (rng.random((n, 2)) * 10.0 ** rng.integers(-3, 5)).tolist()]
            assert path_length(pts) == float(np.hypot(*np.diff(np.asarray(pts), axis=0).T).sum())


def test_water_map_is_built_once_per_lake_geometry():
    from twin.physics.navigation import water_map

    a = water_map(_square_lake())
    assert water_map(_square_lake()) is a  # an equal polygon, another object
    assert water_map(_square_lake(), clearance_m=5.0) is not a
    moved = Polygon(box(0, 0, 200, 200.5).exterior.coords, [box(90, 90, 110, 110).exterior.coords])
    assert water_map(moved) is not a
    assert a.route((50, 100), (150, 100)) == WaterMap(_square_lake()).route((50, 100), (150, 100))


def test_a_remembered_route_keeps_the_sign_of_a_zero():
    wm = WaterMap(box(-100, -100, 100, 100), clearance_m=3.0)
    assert wm.route((0.0, 5.0), (20.0, 5.0))[0] == (0.0, 5.0)
    r = wm.route((-0.0, 5.0), (20.0, 5.0))
    assert math.copysign(1.0, r[0][0]) == -1.0

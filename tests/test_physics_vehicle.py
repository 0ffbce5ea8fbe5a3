"""Vehicle kinematics: closed-form profiles, turns, truncation, energy integrals."""

import math

import numpy as np
import pytest

from twin.physics.vehicle import BOAT, ROVER, KinematicLimits, _np_sum, plan_motion

LIM = KinematicLimits(max_speed_mps=1.5, accel_mps2=0.25, turn_rate_rad_s=math.radians(20))


def test_thesis_speeds():
    assert BOAT.cruise_speed_mps == 1.0 and ROVER.cruise_speed_mps == 1.0  # ch 2
    assert ROVER.max_speed_mps < 2.0  # Husky: "less than 2 m/s"


def test_trapezoid_on_a_straight_leg():
    p = plan_motion([(0, 0), (100, 0)], heading0_rad=0.0, speed_mps=1.0, limits=LIM, t0_s=10.0)
    assert p.t_end == pytest.approx(10 + 100 + 4)  # L/v + v/a
    assert p.position_at(10 + 4) == pytest.approx((2.0, 0.0))  # a t^2 / 2
    assert p.speed_at(10 + 2) == pytest.approx(0.5)
    assert p.position_at(10 + 54) == pytest.approx((52.0, 0.0))
    assert p.position_at(p.t_end - 2) == pytest.approx((100 - 0.5, 0.0))
    assert p.position_at(0.0) == (0.0, 0.0) and p.position_at(1e6) == (100.0, 0.0)
    assert p.speed_at(1e6) == 0.0 and p.distance_m == 100.0
    assert p.moving_time_s == pytest.approx(104.0) and p.turning_time_s == 0.0


def test_np_sum_is_numpys_sum_bit_for_bit():
    rng = np.random.default_rng(3)
    for n in list(range(0, 40)) + [127, 128, 129, 255, 256, 300, 1000]:
        x = (rng.uniform(-1, 1, n) * 10.0 ** rng.integers(-8, 8, n)).tolist()
        assert _np_sum(x) == float(np.sum(np.array(x, dtype=float))), n


def test_short_plans_integrate_and_pose_as_the_array_code():
    """A plan of few phases is integrated row by row and posed from one evaluation: the
    same floats as the array expressions (``_speed_integrals``, positions_at/headings_at)."""
    rng = np.random.default_rng(4)
    for _ in range(300):
        pts = rng.uniform(-300, 300, (int(rng.integers(2, 5)), 2))
        p = plan_motion(pts, float(rng.uniform(-4, 4)), limits=[BOAT, ROVER][int(rng.integers(2))], t0_s=7.5)
        p = p.truncate(float(rng.uniform(p.t0, p.t_end + 5)), brake=bool(rng.integers(2)))
        assert len(p._rows) <= 16
        a, b = sorted(rng.uniform(p.t0 - 5, p.t_end + 5, 2).tolist())
        for ta, tb in ((None, None), (a, b)):
            got = p.speed_integrals(ta, tb)
            want = p._speed_integrals(p.t0 if ta is None else ta, p.t_end if tb is None else tb)
            assert got.tobytes() == want.tobytes()
        ts = np.sort(rng.uniform(p.t0 - 5, p.t_end + 5, 20))
        xy, h = p.poses_at(ts)
        assert xy.tobytes() == p.positions_at(ts).tobytes() and h.tobytes() == p.headings_at(ts).tobytes()


def test_poses_at_fast_path_at_phase_edges_and_columns():
    """poses_at's one-take table path (more than 8 times) gives positions_at/headings_at
    bit for bit also at the phases' start times, before t0 and from t_end on; the columns
    are the rows' fields."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        pts = rng.uniform(-300, 300, (int(rng.integers(2, 9)), 2))
        p = plan_motion(pts, float(rng.uniform(-4, 4)), limits=[BOAT, ROVER][int(rng.integers(2))], t0_s=3.0)
        edges = np.array(p._tl)
        ts = np.concatenate([edges, np.nextafter(edges, -np.inf), [p.t0 - 1.0, p.t_end, p.t_end + 2.0],
                             rng.uniform(p.t0, p.t_end, 9)])
        xy, h = p.poses_at(ts)
        assert xy.shape == (ts.size, 2) and h.shape == (ts.size,)
        assert xy.tobytes() == p.positions_at(ts).tobytes() and h.tobytes() == p.headings_at(ts).tobytes()
        for i, field in enumerate(p._FIELDS):
            col = getattr(p, "_" + field)
            want = np.array([r[i] for r in p._rows], dtype=int if field == "kind" else float)
            assert col.dtype == want.dtype and col.tobytes() == want.tobytes() and col.flags.c_contiguous


def test_triangle_on_a_short_leg():
    p = plan_motion([(0, 0), (0, 2)], heading0_rad=math.pi / 2, limits=LIM)
    vp = math.sqrt(0.25 * 2)
    assert p.t_end == pytest.approx(2 * vp / 0.25)
    assert max(p.speeds_at(np.linspace(0, p.t_end, 1001))) == pytest.approx(vp, rel=1e-5)
    assert p.position_at(p.t_end / 2) == pytest.approx((0.0, 1.0))


def test_turn_in_place_takes_the_short_way():
    p = plan_motion([(0, 0), (-10, -10 * math.tan(math.radians(10)))],
                    heading0_rad=math.radians(170), limits=LIM)
    # leg heading -170 deg: +20 deg through 180, 1 s at 20 deg/s, not 340 deg
    assert p.turning_time_s == pytest.approx(1.0)
    assert p.heading_at(0.5) == pytest.approx(math.radians(180) - 2 * math.pi)
    assert p.position_at(0.9) == (0.0, 0.0)
    p = plan_motion([(0, 0), (0, 10), (10, 10)], heading0_rad=0.0, limits=LIM)
    assert p.turning_time_s == pytest.approx(2 * 4.5)  # two 90 deg turns
    t_turn2 = 4.5 + 10 + 4  # initial turn, first leg
    assert p.heading_at(t_turn2 + 2.25) == pytest.approx(math.radians(45))
    assert p.position_at(t_turn2 + 2.25) == pytest.approx((0.0, 10.0))


def test_collinear_waypoints_do_not_stop_and_arrivals():
    p = plan_motion([(0, 0), (30, 0), (60, 0), (60, 0), (100, 0)], limits=LIM)
    assert p.t_end == pytest.approx(104.0)
    assert p.arrival_times_s == pytest.approx([0.0, 2 + 30, 2 + 60, 104.0])


def test_speed_capped_and_instant_limits():
    fast = plan_motion([(0, 0), (300, 0)], speed_mps=5.0, limits=LIM)
    assert max(fast.speeds_at(np.linspace(0, fast.t_end, 100))) == pytest.approx(1.5)
    ideal = KinematicLimits(2.0, math.inf, math.inf)
    p = plan_motion([(0, 0), (30, 40), (30, 0)], heading0_rad=2.0, speed_mps=1.0, limits=ideal)
    assert p.t_end == pytest.approx(90.0)  # pure L / v: the thesis' cost model
    assert p.position_at(25) == pytest.approx((15.0, 20.0))


def test_vectorized_matches_scalar_bit_for_bit():
    rng = np.random.default_rng(1)
    pts = np.cumsum(rng.normal(0, 40, size=(30, 2)), axis=0)
    p = plan_motion(pts, heading0_rad=0.3, limits=ROVER, t0_s=5.0)
    t = rng.uniform(-10, p.t_end + 10, 2000)
    xy = p.positions_at(t)
    assert np.array_equal(xy, np.array([p.position_at(x) for x in t]))
    assert np.array_equal(p.headings_at(t), np.array([p.heading_at(x) for x in t]))
    assert np.array_equal(p.speeds_at(t), np.array([p.speed_at(x) for x in t]))
    # positions never jump: max step over 0.01 s is below max speed * 0.01 s
    tt = np.arange(p.t0, p.t_end, 0.01)
    steps = np.hypot(*np.diff(p.positions_at(tt), axis=0).T)
    assert steps.max() <= ROVER.max_speed_mps * 0.01 + 1e-9
    assert p.distance_m == pytest.approx(np.hypot(*np.diff(pts, axis=0).T).sum())


def test_truncate_freeze_and_brake():
    p = plan_motion([(0, 0), (100, 0), (100, 50)], heading0_rad=0.0, limits=LIM)
    q = p.truncate(50.0)
    assert q.t_end == 50.0 and q.end == pytest.approx(p.position_at(50.0))
    assert q.position_at(80.0) == q.end and q.speed_at(50.0) == 0.0
    b = p.truncate(50.0, brake=True)
    assert b.t_end == pytest.approx(54.0)  # 1 m/s at 0.25 m/s^2
    assert b.end == pytest.approx((p.position_at(50.0)[0] + 2.0, 0.0))  # v^2 / 2a
    late = p.truncate(103.0, brake=True)  # already braking: stops on the waypoint
    assert late.end[0] <= 100.0 + 1e-9
    assert p.truncate(p.t_end + 1) is p
    assert p.truncate(-1).end == (0.0, 0.0)
    mid_turn = p.truncate(104 + 2.0)
    assert mid_turn.end_heading == pytest.approx(math.radians(40))


def test_time_at_distance_inverts_distance_until():
    p = plan_motion([(0, 0), (100, 0), (100, 50), (0, 80)], limits=LIM)
    s = np.linspace(0, p.distance_m, 57)
    t = p.time_at_distance(s)
    assert np.allclose([p.distance_until(x) for x in t], s, atol=1e-9)
    assert np.all(np.diff(t) > 0)


def test_speed_integrals_are_exact_and_additive():
    v, a, L = 1.0, 0.25, 100.0
    p = plan_motion([(0, 0), (L, 0)], speed_mps=v, limits=LIM)
    turn_s, move_s, i1, i2, i3 = p.speed_integrals()
    t_acc = v / a
    assert move_s == pytest.approx(L / v + t_acc) and turn_s == 0.0
    assert i1 == pytest.approx(L)
    cruise_t = (L - v * t_acc) / v
    assert i2 == pytest.approx(cruise_t * v**2 + 2 * v**3 / (3 * a))
    assert i3 == pytest.approx(cruise_t * v**3 + 2 * v**4 / (4 * a))
    cuts = [0.0, 1.3, 4.0, 50.0, 101.0, 103.7, p.t_end]
    parts = sum(p.speed_integrals(x, y) for x, y in zip(cuts[:-1], cuts[1:]))
    assert np.allclose(parts, p.speed_integrals(), rtol=1e-12)
    # against a fine numerical quadrature of v^3
    tt = np.linspace(0, p.t_end, 200001)
    assert np.trapezoid(p.speeds_at(tt) ** 3, tt) == pytest.approx(i3, rel=1e-6)

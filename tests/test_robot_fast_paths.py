"""The robot side's inlined arithmetic gives the floats of the calls it replaces, bit for bit:
the simulated GPS's interpolation, the body's pose, the servo's move time, the battery's draw."""

import math

import numpy as np
import pytest
import simpy

from twin.physics.battery import Battery, BOAT_POWER
from twin.physics.gps import GpsErrorModel
from twin.physics.servo import ServoModel
from twin.physics.vehicle import BOAT, plan_motion
from twin.sim.body import Body
from twin.sim.gps import GridGps
from twin.sim.servo import SimServo


def _error_at_reference(gps: GridGps, t_s: float):
    """``GridGps.error_at`` as written before it was inlined: knots by index, max() for the clamp."""
    u = max(t_s, 0.0) / gps.grid_s
    k = int(u)
    a, b = gps._knot(k), gps._knot(k + 1)
    f = u - k
    return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2], a[3] + f * (b[3] - a[3]))


def test_grid_gps_interpolation_is_the_reference_bit_for_bit():
    env = simpy.Environment()
    model = GpsErrorModel(np.random.default_rng(4), dropout_rate_per_h=30.0, dropout_mean_s=40.0)
    gps = GridGps(env, None, model)
    ref = GridGps(env, None, GpsErrorModel(np.random.default_rng(4), dropout_rate_per_h=30.0, dropout_mean_s=40.0))
    times = [-3.0, -0.0, 0.0, 0, 1, 2.0, 3.999999, 4.0] + np.random.default_rng(1).uniform(0, 3000, 500).tolist()
    for t in sorted(times, key=lambda x: float(x)):  # knots drawn as the queries come (past ones too)
        assert gps.error_at(t) == _error_at_reference(ref, t)
    assert any(not gps.error_at(t)[2] for t in np.arange(0, 3000, 1.0))  # dropouts among them
    with pytest.raises(ValueError):
        gps.error_at(math.nan)  # as max(nan, 0.0) did: no knot at a nan time


def test_body_pose_at_is_the_plans_state():
    env = simpy.Environment()
    body = Body(env, "b", (3.0, 4.0), 0.3, Battery(100.0), BOAT_POWER)
    assert body.pose_at(0.0) == (3.0, 4.0, 0.3)
    plan = plan_motion([(3.0, 4.0), (50.0, 10.0), (20.0, 80.0)], 0.3, 1.0, BOAT, t0_s=5.0)
    body.start_plan(plan)
    for t in [0.0, 5, 5.0, 17.3, 60.0, plan.t_end, plan.t_end + 9.0] + np.linspace(5, plan.t_end, 97).tolist():
        want = (body._rest_xy[0], body._rest_xy[1], 0.3) if t < plan.t0 else plan.state_at(t)[:3]
        assert body.pose_at(t) == tuple(float(v) for v in want)


def test_servo_move_is_the_models_move_time():
    """``SimServo.rotate_to`` times its move as ``ServoModel.move_time`` (and clamps as
    ``clamp``), from angles inside, at and beyond the limits."""
    env = simpy.Environment()
    body = Body(env, "b", (0.0, 0.0), 0.0, Battery(100.0), BOAT_POWER)
    model = ServoModel()
    servo = SimServo(env, body, model, 4.5)
    rng = np.random.default_rng(2)
    targets = [0.0, 0.0, model.max_angle_rad, 10.0, -10.0, model.min_angle_rad, 1e-13] + rng.uniform(-4, 4, 200).tolist()
    for a in targets:
        a0, t0 = servo.angle(), env.now
        ev = servo.rotate_to(a)
        env.run(ev)
        assert ev.value == model.clamp(a) == servo.angle()
        assert env.now - t0 == pytest.approx(model.move_time(a0, a), abs=1e-9)
        assert ev._delay == model.move_time(a0, a)
    assert body.loads["servo"] == 0.0


def _draw_reference(b: Battery, power_w: float, dt_s: float) -> float:
    """``Battery.draw`` through ``time_to_cutoff``, as written before it was inlined."""
    if dt_s <= 0:
        return 0.0
    if power_w <= 0:
        return float(dt_s)
    if b.empty:
        return 0.0
    t_cut = b.time_to_cutoff(power_w)
    if t_cut <= dt_s + 1e-6:
        b._e_j -= power_w * t_cut
        b.empty = True
        return min(t_cut, float(dt_s))
    b._e_j -= power_w * dt_s
    return float(dt_s)


def test_battery_draw_is_the_reference_to_cutoff():
    rng = np.random.default_rng(3)
    a, b = Battery(2.0), Battery(2.0)
    powers = [40.0, 40.0, 0.0, -1.0, 200.0, 5.5] + rng.uniform(1, 300, 300).round(1).tolist()
    for p in powers:
        dt = float(rng.uniform(0, 30))
        assert a.draw(p, dt) == _draw_reference(b, p, dt)
        assert (a._e_j, a.empty) == (b._e_j, b.empty)
    assert a.empty  # the reference ran through to the cut-off

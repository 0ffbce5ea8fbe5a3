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


# ------------------------------------------------------------------ local search fits
def _disc_nll_reference(P, heard, c0, c1, r, width_m, p_out, dp):
    """``circles._disc_nll`` as written before (np.clip, np.sum, its own sign array)."""
    dx, dy = c0 - P[:, 0], c1 - P[:, 1]
    d = np.maximum(np.hypot(dx, dy), 1e-9)
    s = 1.0 / (1.0 + np.exp(np.clip((d - r) / width_m, -50.0, 50.0)))
    p = p_out + dp * s
    q = np.where(heard, p, 1.0 - p)
    sgn = np.where(heard, -1.0, 1.0)
    dpt = -dp * s * (1.0 - s) / width_m
    G = sgn * dpt / q
    K = G * G - sgn * (dpt * (1.0 - 2.0 * s) / width_m) / q
    nx, ny = dx / d, dy / d
    Gd = G / d
    Kx, Ky = K * nx, K * ny
    hxy = float(np.dot(Kx - Gd * nx, ny))
    hx2, hy2 = -float(np.sum(Kx)), -float(np.sum(Ky))
    H = np.array([[float(np.dot(Kx, nx) + np.dot(Gd, ny * ny)), hxy, hx2],
                  [hxy, float(np.dot(Ky, ny) + np.dot(Gd, nx * nx)), hy2],
                  [hx2, hy2, float(np.sum(K))]])
    return -float(np.sum(np.log(q))), np.array([np.dot(G, nx), np.dot(G, ny), -np.sum(G)]), H


def test_disc_likelihood_is_the_reference_bit_for_bit():
    from twin.missions.circles import _disc_nll

    rng = np.random.default_rng(6)
    for n in (1, 7, 86, 300):
        P = rng.uniform(-200, 200, (n, 2))
        heard = rng.random(n) < 0.4
        sgn = np.where(heard, -1.0, 1.0)
        for x in ([0.0, 0.0, 60.0], [150.0, -20.0, 5.0], [P[0, 0], P[0, 1], 1.0], [1e4, 1e4, 3.0]):  # far: clipped
            f, g, H = _disc_nll(P, heard, sgn, *x, 8.0, 0.01, 0.96)
            f0, g0, H0 = _disc_nll_reference(P, heard, *x, 8.0, 0.01, 0.96)
            assert f == f0 and g.tobytes() == g0.tobytes() and H.tobytes() == H0.tobytes()


def _fit_circle_reference(points, dedupe_m=0.5, collinear_ratio=0.02, refine_iter=10):
    """``circles.fit_circle`` as written before (a new Jacobian by column_stack each step)."""
    from twin.missions.circles import CircleFit, _dedupe, _diameter

    p = np.asarray(points, dtype=float).reshape(-1, 2)
    n = len(p)
    q = _dedupe(p, dedupe_m)
    if len(q) == 2:
        return _diameter(q, n)
    m = q.mean(axis=0)
    sv = np.linalg.svd(q - m, compute_uv=False)
    if sv[1] < collinear_ratio * sv[0]:
        return _diameter(q, n)
    z = p - m
    A = np.column_stack([z[:, 0], z[:, 1], np.ones(n)])
    b = -(z[:, 0] ** 2 + z[:, 1] ** 2)
    D, E, F = np.linalg.solve(A.T @ A, A.T @ b)
    c = np.array([-D / 2.0, -E / 2.0])
    r = math.sqrt(max(c @ c - F, 1e-12))
    for _ in range(refine_iter):
        diff = z - c
        dist = np.hypot(diff[:, 0], diff[:, 1])
        if np.any(dist < 1e-9):
            break
        J = np.column_stack([-diff[:, 0] / dist, -diff[:, 1] / dist, -np.ones(n)])
        res = dist - r
        step = np.linalg.solve(J.T @ J, -(J.T @ res))
        c = c + step[:2]
        r = r + step[2]
        if abs(step[0]) + abs(step[1]) + abs(step[2]) < 1e-6:
            break
    r = abs(r)
    res = np.hypot(*(z - c).T) - r
    cc = c + m
    return CircleFit((float(cc[0]), float(cc[1])), float(r), float(np.sqrt(np.mean(res**2))), n, "least-squares")


def test_circle_fit_is_the_reference_bit_for_bit():
    from twin.missions.circles import fit_circle

    rng = np.random.default_rng(8)
    cases = [[(0, 0), (10, 0), (0, 10)], [(1, 1), (1, 1), (5, 5), (9, 1)]]
    for n in (3, 4, 6, 12):
        a = rng.uniform(0, 2 * math.pi, n)
        r = 80 + rng.normal(0, 5, n)
        cases.append(np.column_stack([300 + r * np.cos(a), -40 + r * np.sin(a)]))
    cases.append([(0.0, 0.0), (100.0, 0.0), (0.0, 100.0), (50.0, 50.0)])  # one point far inside
    for pts in cases:
        assert fit_circle(pts) == _fit_circle_reference(pts)


def _conclude_reference(samples, pose0, t_start, duration, frequency_mhz, floor, params):
    """``bearing._conclude`` as written before: peak, count and weakest by numpy."""
    from twin.bearing import BearingResult, _wrap, fit_bearing

    def fail(reason):
        return BearingResult(False, reason, None, None, tuple(samples), pose0, t_start, duration, peak, frequency_mhz,
                             floor)

    rssi = np.array([s.rssi_dbm for s in samples])
    heard = np.isfinite(rssi)
    peak = float(np.max(rssi[heard])) if heard.any() else None
    if sum(s.n_pulses for s in samples) == 0:
        return fail(f"no pulses heard: {frequency_mhz:.4f} MHz")
    if heard.sum() < params.min_angles:
        return fail(f"too few angles heard: {int(heard.sum())} of {len(samples)} (need {params.min_angles})")
    weakest = float(np.min(rssi[heard]))
    if not heard.all() and floor is not None:
        weakest = min(weakest, floor)
    contrast = peak - weakest
    if contrast < params.min_contrast_db:
        return fail(f"flat sweep: {contrast:.1f} dB from weakest to strongest angle (need {params.min_contrast_db:g})")
    fit = fit_bearing([s.angle_world_rad for s in samples], rssi, params)
    if fit.z_rad is None:
        return fail(f"fit failed: {fit.reason}")
    if floor is not None and fit.peak_dbm - floor < params.min_snr_db:
        return fail(f"weak peak: {fit.peak_dbm - floor:.1f} dB above the noise floor (need {params.min_snr_db:g})")
    return BearingResult(True, "", fit.z_rad, _wrap(fit.z_rad + math.pi), tuple(samples), pose0, t_start, duration,
                         fit.peak_dbm, frequency_mhz, floor)


def test_bearing_conclusion_is_the_reference():
    """Sweeps heard fully, partly, barely, flat and not at all conclude as before."""
    from twin.bearing import BearingParams, BearingSample, _conclude
    from twin.devices import Pose

    rng = np.random.default_rng(9)
    angles = np.arange(24) * math.radians(15.0) - math.pi
    pose = Pose(1.0, 2.0, 0.3, 5.0)
    reasons = set()
    for trial in range(120):
        true = rng.uniform(-math.pi, math.pi)
        level = -60.0 - 25.0 * np.sin(angles - true) ** 2 + rng.normal(0, rng.choice([0.5, 3.0, 9.0]), 24)
        unheard = rng.random(24) < rng.choice([0.0, 0.3, 0.8, 1.0])
        if trial % 7 == 0:
            level[:] = -70.0  # flat
        samples = [BearingSample(float(a), float(a), math.nan if u else float(v), 0 if u else 3, 5.0 + 3 * i)
                   for i, (a, v, u) in enumerate(zip(angles, level, unheard))]
        floor = None if trial % 5 == 0 else -85.0
        got = _conclude(samples, pose, 5.0, 90.0, 48.1, floor, BearingParams())
        assert got == _conclude_reference(samples, pose, 5.0, 90.0, 48.1, floor, BearingParams())
        reasons.add(got.reason.split(":")[0])
    assert {"", "no pulses heard", "too few angles heard", "flat sweep"} <= reasons


def test_tracker_lost_is_every_orientation_missed():
    """``_Tracker.lost`` / ``all_lost`` (min over the orientations' miss counts) are the
    definition (all counts at ``confirm``), dwell by dwell, with one, two and no
    orientations given, and the cached orientation keys are ``_key``'s."""
    from twin.missions.local_search import _Tracker
    from twin.missions.scanning import Dwell

    rng = np.random.default_rng(10)
    for angles in ([math.pi / 2], [0.0, math.pi / 2], []):
        freqs = [48.1, 48.2]
        tr = _Tracker(freqs, {48.1}, 3, (0.0, 0.0), angles, 0.0)
        servo = angles or [0.0, 1.0, math.pi]
        for i in range(400):
            f = freqs[i % 2]
            tr.update(Dwell(f, 2.0 * i, (float(i), 0.0), int(rng.random() < 0.3), -80.0, servo[i % len(servo)], -100.0))
            for g in freqs:
                assert tr.lost(g) == all(m >= tr.confirm for m in tr.misses[g].values())
            assert tr.all_lost() == all(all(m >= tr.confirm for m in tr.misses[g].values()) for g in freqs)
        assert tr._keys == {a: _Tracker._key(a) for a in servo}

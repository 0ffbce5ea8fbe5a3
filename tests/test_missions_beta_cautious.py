"""The beta-cautious controller (Algorithm 5.1) as a SimPy process on ideal devices:
Theorem 5.1 over many seeded trials, agreement with the abstract core, off-water points."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import simpy
from shapely.geometry import Polygon

from twin import bounds
from twin.devices import GotoResult, Pose, Robot
from twin.missions.beta_cautious import BetaCautiousParams, localize
from twin.missions.beta_cautious_core import simulate_abstract
from twin.physics.navigation import WaterMap
from twin.record.telemetry import ListSink, Telemetry
from twin.runtime import MissionContext, TagInfo
from twin.scenario import load_scenario

SIG = math.radians(15.0)
T_M = 120.0


class IdealVehicle:
    """Straight lines at constant speed, exact pose."""

    def __init__(self, env, xy, speed=1.0):
        self.env, self.xy, self.speed = env, tuple(xy), speed

    def goto(self, x, y):
        def drive():
            d = math.dist(self.xy, (x, y))
            yield self.env.timeout(d / self.speed)
            self.xy = (float(x), float(y))
            return GotoResult(True, "", d)

        return self.env.process(drive())

    def stop(self):
        return self.env.timeout(0)

    def pose(self):
        return Pose(self.xy[0], self.xy[1], 0.0, self.env.now)


def ideal_bearings(target, rng):
    """t_m per bearing, Gaussian noise sigma_s, reported modulo pi (the symmetric loop)."""

    def bearing_fn(env, robot, f):
        pose = robot.vehicle.pose()
        yield env.timeout(T_M)
        z = math.atan2(target[1] - pose.y_m, target[0] - pose.x_m) + float(rng.normal(0.0, SIG))
        z = math.remainder(z, 2 * math.pi) % math.pi
        return SimpleNamespace(ok=True, reason="", z_rad=z, z_twin_rad=z - math.pi, sensor_pose=pose,
                               duration_s=T_M, samples=())

    return bearing_fn


def _setup(start_xy, telemetry=None, outline=None):
    scenario = load_scenario("tests/data/small.yaml")
    env = simpy.Environment()
    v = IdealVehicle(env, start_xy)
    robot = Robot("r", "boat", v, None, None, None, None, None, home_xy_m=tuple(start_xy))
    ctx = MissionContext(env, scenario, [robot], telemetry or Telemetry())
    ctx.estimator = "ekf"
    poly = Polygon(outline or [(-5000, -5000), (5000, -5000), (5000, 5000), (-5000, 5000)])
    return env, robot, ctx, WaterMap(poly)


ALG_5_1 = BetaCautiousParams(beta=0.1, gamma=0.1, final_fix="ekf", position_sigma_m=0.0, min_range_m=0.0,
                             gate_nis=None, max_measurements=64)


def test_theorem_5_1_holds_over_seeded_trials_and_matches_the_core():
    P0 = 100.0**2 * np.eye(2)
    targets = np.random.default_rng(20).normal(0.0, 100.0, (150, 2))  # Table 5.1: x* from the prior
    for i, x in enumerate(targets):
        env, robot, ctx, water = _setup((220.0, 0.0))
        tag = TagInfo("a", 48.5)
        proc = env.process(localize(env, robot, ctx, tag, (0.0, 0.0), P0, ALG_5_1, water,
                                    bearing_fn=ideal_bearings(x, np.random.default_rng(1000 + i))))
        env.run(until=proc)
        res = proc.value
        assert res.status == "localized"
        assert res.bound_s is not None and res.time_s <= res.bound_s + 1e-9, (i, res.time_s, res.bound_s)
        ref = simulate_abstract(np.random.default_rng(1000 + i), x, (0.0, 0.0), P0, (220.0, 0.0), 0.1, 0.1, SIG,
                                T_M, 1.0, "ekf")
        assert res.n_bearings == ref.n_measurements
        assert res.time_s == pytest.approx(ref.time_s, rel=1e-9)
        assert res.bound_s == pytest.approx(ref.bound_s, rel=1e-9)
        assert np.allclose(res.mean_xy_m, ref.final_mean, atol=1e-6)


def test_stops_at_the_absolute_precision_and_reports_the_estimate():
    env, robot, ctx, water = _setup((150.0, 0.0))
    p = BetaCautiousParams()  # gamma None: stop at ctx.precision_m, batch fix, GPS noise modelled
    tag = TagInfo("a", 48.5)
    proc = env.process(localize(env, robot, ctx, tag, (10.0, 5.0), 30.0**2 * np.eye(2), p, water,
                                bearing_fn=ideal_bearings((0.0, 0.0), np.random.default_rng(3))))
    env.run(until=proc)
    res = proc.value
    assert res.status == "localized" and res.final_sigma_m <= ctx.precision_m + 1e-9
    out = ctx.outcomes["a"]
    assert out.localized and out.n_bearings == res.n_bearings
    assert math.dist(out.estimate_xy_m, (0, 0)) < 3 * res.final_sigma_m


def test_measurement_points_off_the_water_are_moved_and_reported():
    sink = ListSink()
    # a narrow east-west channel: points perpendicular to the major (x) axis fall on land
    outline = [(-400, -15), (400, -15), (400, 15), (-400, 15)]
    env, robot, ctx, water = _setup((-200.0, 0.0), Telemetry([sink]), outline)
    P0 = np.diag([60.0**2, 20.0**2])
    proc = env.process(localize(env, robot, ctx, TagInfo("a", 48.5), (0.0, 0.0), P0, BetaCautiousParams(), water,
                                bearing_fn=ideal_bearings((5.0, 0.0), np.random.default_rng(4))))
    env.run(until=proc)
    res = proc.value
    assert res.moved and all(m["why"] == "off the water" for m in res.moved)
    for m in res.moved:
        assert water.contains(m["used_xy_m"]) and not water.contains(m["planned_xy_m"])
    plans = [r for r in sink.records if r["kind"] == "plan"]
    assert any("off the water" in r["why"] for r in plans)
    assert any("off the water" in e for e in ctx.events)
    assert all(water.contains(r["next_xy_m"]) for r in plans)


def test_a_failed_bearing_is_retried_closer_then_from_across_the_estimate():
    """A prior narrow enough that Eq 5.7 plans inside the stand-off: the first bearing
    (at the stand-off) fails, the retry comes in to half the stand-off (a deep tag is
    heard only close) and fails too; halfway in again is below that floor, i.e. the
    failed spot, so the third goes to the other candidate instead (same range, across
    the estimate), and says so."""
    sink = ListSink()
    env, robot, ctx, water = _setup((60.0, 0.0), Telemetry([sink]))
    good = ideal_bearings((2.0, 1.0), np.random.default_rng(5))
    spots = []

    def two_fail(env_, robot_, f):
        pose = robot_.vehicle.pose()
        spots.append((pose.x_m, pose.y_m))
        if len(spots) <= 2:
            yield env_.timeout(90.0)
            return SimpleNamespace(ok=False, reason="no pulses heard", z_rad=None, z_twin_rad=None,
                                   sensor_pose=pose, duration_s=90.0, samples=())
        return (yield from good(env_, robot_, f))

    p = BetaCautiousParams()
    proc = env.process(localize(env, robot, ctx, TagInfo("a", 48.5), (0.0, 0.0), 8.0**2 * np.eye(2), p, water,
                                bearing_fn=two_fail))
    env.run(until=proc)
    res = proc.value
    assert res.n_failed == 2 and res.status == "localized"
    assert math.dist(spots[0], (0, 0)) == pytest.approx(p.min_range_m)
    assert math.dist(spots[1], (0, 0)) == pytest.approx(0.5 * p.min_range_m)
    assert math.dist(spots[2], (0, 0)) == pytest.approx(0.5 * p.min_range_m)
    assert math.dist(spots[1], spots[2]) == pytest.approx(p.min_range_m)
    plans = [r for r in sink.records if r["kind"] == "plan"]
    assert "moved in to 5 m after a failed bearing" in plans[1]["why"]
    assert "retried from the other side of the estimate" in plans[2]["why"]


def test_a_tag_that_never_gives_a_bearing_is_discarded():
    env, robot, ctx, water = _setup((100.0, 0.0))

    def silent(env_, robot_, f):
        yield env_.timeout(90.0)
        return SimpleNamespace(ok=False, reason="no pulses heard", z_rad=None, z_twin_rad=None,
                               sensor_pose=robot_.vehicle.pose(), duration_s=90.0, samples=())

    proc = env.process(localize(env, robot, ctx, TagInfo("b", 49.5), (0.0, 0.0), 30.0**2 * np.eye(2),
                                BetaCautiousParams(max_failed=3), water, bearing_fn=silent))
    env.run(until=proc)
    res = proc.value
    assert res.status == "discarded" and res.n_failed == 3 and res.n_bearings == 0
    assert not ctx.outcomes["b"].localized and ctx.outcomes["b"].estimate_xy_m is None


def test_a_run_over_its_bound_says_what_the_fix_held_when_lemma_5_3_said_it_was_done():
    from twin.missions.beta_cautious import theorem_5_1_record

    kw = dict(beta=0.1, sigma0_m=25.0, target_sigma_m=5.0, sigma_rad=math.radians(20.0), d_s0_s1_m=30.0,
              t_m_s=90.0, speed_mps=0.8, n_failed=0, travel_m=60.0, drive_s=75.0, status="localized")
    ok = theorem_5_1_record(n_bearings=4, time_s=4 * 90.0 + 75.0, facts={"sigma_after_m": [20, 9, 6, 4.8]}, **kw)
    b = bounds.beta_cautious_bounds(**ok["bound_inputs"])
    assert ok["bound_n"] == b.N == 4 and ok["within_bound"] and ok["why_over"] is None
    assert ok["bound_s"] == b.T_upper_s and ok["bound_inputs"]["speed_mps"] == 0.8
    over = theorem_5_1_record(n_bearings=5, time_s=ok["bound_s"] + 30.0,
                              facts={"sigma_after_m": [20, 9, 6, 5.4, 4.6]}, **kw)
    assert over["within_bound"] is False
    assert over["why_over"].startswith("5 bearings against Lemma 5.3's N = 4")
    assert "after 4 the fix's 1-sigma was 5.4 m against the 5.0 m target" in over["why_over"]


def gps_bearings(target, rng, gps_sigma_m=2.5, compass_sigma_rad=math.radians(2.0)):
    """Like ``ideal_bearings``, with the pose the GPS reports (2.5 m per axis off the true
    spot) and a compass error: the errors the default controller models."""

    def bearing_fn(env, robot, f):
        pose = robot.vehicle.pose()
        yield env.timeout(T_M)
        z = (math.atan2(target[1] - pose.y_m, target[0] - pose.x_m)
             + float(rng.normal(0.0, math.hypot(SIG, compass_sigma_rad))))
        z = math.remainder(z, 2 * math.pi) % math.pi
        dx, dy = rng.normal(0.0, gps_sigma_m, 2)
        seen = Pose(pose.x_m + float(dx), pose.y_m + float(dy), 0.0, pose.t_s)
        return SimpleNamespace(ok=True, reason="", z_rad=z, z_twin_rad=z - math.pi, sensor_pose=seen,
                               duration_s=T_M, samples=())

    return bearing_fn


def _localize_drawn(start_xy, target, P0, params, seed):
    """One beta-cautious run from the prior N((0, 0), P0) on a tag at ``target``, bearings
    by ``gps_bearings`` seeded ``seed``: (its result, the context)."""
    env, robot, ctx, water = _setup(start_xy)
    proc = env.process(localize(env, robot, ctx, TagInfo("a", 48.5), (0.0, 0.0), P0, params, water,
                                bearing_fn=gps_bearings(target, np.random.default_rng(seed))))
    env.run(until=proc)
    return proc.value, ctx


def test_the_default_controllers_bound_is_the_bound_of_its_run_and_holds_or_says_why():
    """The default controller (exact posterior, GPS and compass error, 10 m stand-off) on
    12 seeded tags drawn from a 25 m prior: each record's bound is ``twin bounds`` at its
    inputs plus t_m per failed or outside bearing, its sigma is Lemma 5.2's for the
    run's model, and a run over its bound says why."""
    P0 = 25.0**2 * np.eye(2)
    p = BetaCautiousParams()
    recs = []
    for i, x in enumerate(np.random.default_rng(41).normal(0.0, 25.0, (12, 2))):
        res, ctx = _localize_drawn((90.0, 0.0), x, P0, p, 500 + i)
        rec = res.localization
        recs.append(rec)
        inp = rec["bound_inputs"]
        m = rec["lemma_5_2"]
        assert inp["sigma_rad"] == bounds.lemma_5_2_sigma_rad(
            inp["beta"], m["sigma_s_rad"], m["sigma_x_min_m"], position_sigma_m=m["position_sigma_m"],
            common_sigma_rad=m["common_sigma_rad"], min_range_m=m["min_range_m"])
        assert inp["sigma_rad"] > p.sigma_rad  # GPS and compass error cost information
        b = bounds.beta_cautious_bounds(**inp)
        assert rec["bound_s"] == pytest.approx(
            b.T_upper_s + (rec["bearings_failed"] + rec["bearings_outside"]) * inp["t_m_s"], rel=1e-12)
        assert rec["within_bound"] == (rec["time_s"] <= rec["bound_s"] * (1 + 1e-12))
        if not rec["within_bound"]:
            assert rec["why_over"], rec
        if res.status == "localized":
            assert res.final_sigma_m <= ctx.precision_m + 1e-9
    assert sum(r["status"] == "localized" for r in recs) >= 10
    assert sum(bool(r["within_bound"]) for r in recs) >= 10


def test_small_priors_end_within_their_bound_with_the_default_stand_off():
    """The winter rover's over-runs: priors of sigma_0 = 17 m at the 5 m precision, GPS
    and compass error. At a 7 m stand-off the GPS error at the range (sigma_pos / r =
    20 deg) exceeds the sensor's 15 deg, the exact posterior of a bearing near the
    estimate spreads along its line, and 8 of these 30 runs took more bearings than
    their bound's N = 4 allows. The default stand-off keeps sigma_pos / r under sigma_s;
    its runs take fewer bearings, and all end within their bound (whose N is 6: a bearing
    planned 10 m out gains less, Lemma 5.2 at the stand-off)."""
    p = BetaCautiousParams()
    assert p.position_sigma_m / p.min_range_m <= p.sigma_rad < p.position_sigma_m / 7.0
    P0 = 17.0**2 * np.eye(2)
    runs = {}
    for stand in (7.0, p.min_range_m):
        q = BetaCautiousParams(min_range_m=stand)
        out = [_localize_drawn((40.0, 0.0), x, P0, q, 900 + i)[0]
               for i, x in enumerate(np.random.default_rng(7).normal(0.0, 17.0, (30, 2)))]
        assert all(r.status == "localized" for r in out)
        runs[stand] = out
    old, new = runs[7.0], runs[p.min_range_m]
    assert sum(not r.bound_ok for r in old) >= 5
    assert all(r.bound_ok for r in new)
    assert sum(r.n_bearings for r in new) < sum(r.n_bearings for r in old)


def test_a_later_untrusted_or_wider_estimate_clears_the_localized_flag():
    """The summary's ``localized`` describes the estimate it reports: a fix that later
    turns out inconsistent with new bearings, or wider than the target, is no longer
    localized, and a new fix within the target localizes it again at its own time."""
    env, robot, ctx, water = _setup((0.0, 0.0))
    tag = TagInfo("a", 48.5)
    out = ctx.record_estimate(tag, (1.0, 2.0), 4.0 * np.eye(2), 4, "fix")
    assert out.localized and out.time_to_localize_s == 0.0 and out.reason == "localized"
    out = ctx.record_estimate(tag, (9.0, 2.0), 4.0 * np.eye(2), 5, "fix", untrusted="residual p = 0.001")
    assert not out.localized and out.time_to_localize_s is None and out.estimate_xy_m == [9.0, 2.0]
    assert out.reason == "not localized: residual p = 0.001"
    env.run(until=10.0)
    out = ctx.record_estimate(tag, (2.0, 2.0), 4.0 * np.eye(2), 6, "fix")
    assert out.localized and out.time_to_localize_s == 10.0
    out = ctx.record_estimate(tag, (2.0, 2.0), (2 * ctx.precision_m) ** 2 * np.eye(2), 6, "fix")
    assert not out.localized and out.reason.startswith("uncertainty")

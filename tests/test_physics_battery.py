"""Power model and battery: thesis' ~6 h life, exact cut-off, voltage behaviour."""

import math

import numpy as np
import pytest

from twin.physics.battery import (BOAT_CAPACITY_WH, BOAT_POWER, ROVER_CAPACITY_WH,
                                  ROVER_POWER, Battery, PowerModel, boat_battery,
                                  rover_battery)
from twin.physics.vehicle import BOAT, ROVER, plan_motion


def _reference_mission_power_w(limits, pm: PowerModel, hours=6.0):
    """6 km in 100 m legs at 1 m/s with 90 deg turns (a coverage run, thesis ch 2), the rest
    of the time taking bearings: servo sweeping half of it, radio sending 1 % of the time."""
    pts, h = [(0.0, 0.0)], 0.0
    for i in range(60):
        pts.append((pts[-1][0] + 100 * math.cos(h), pts[-1][1] + 100 * math.sin(h)))
        h += math.pi / 2 * (1 if i % 2 == 0 else -1)
    plan = plan_motion(pts, heading0_rad=-math.pi / 2, limits=limits)
    assert plan.distance_m == pytest.approx(6000.0)
    T = hours * 3600
    still = T - plan.t_end
    e = (pm.motion_energy_j(plan.speed_integrals()) + T * pm.hotel_w()
         + 0.5 * still * (pm.servo_moving_w - pm.servo_idle_w) + 0.01 * T * pm.radio_tx_w)
    return e / T


@pytest.mark.parametrize("limits, pm, battery", [(BOAT, BOAT_POWER, boat_battery),
                                                 (ROVER, ROVER_POWER, rover_battery)])
def test_defaults_give_the_thesis_six_hour_life(limits, pm, battery):
    p = _reference_mission_power_w(limits, pm)
    life_h = battery().time_to_cutoff(p) / 3600
    assert 5.75 <= life_h <= 6.25  # "approximately a six hour battery life" (ch 2)


def test_propulsion_figures():
    assert 60 <= BOAT_POWER.propulsion_w(1.0) <= 80  # 2 m boat at 1 m/s
    assert 100 <= ROVER_POWER.propulsion_w(1.0) <= 150  # Husky on ice at 1 m/s
    assert BOAT_POWER.propulsion_w(0.0) == 0.0
    assert BOAT_POWER.propulsion_w(1.5) == pytest.approx(10 + 60 * 1.5**3)
    v = np.array([0.0, 0.5, 1.0])
    assert ROVER_POWER.propulsion_w(v).tolist() == [0.0, 85.0, 120.0]
    assert BOAT_POWER.hotel_w() == pytest.approx(25 + 3 + 10 + 0.5 + 0.5)
    assert BOAT_POWER.hotel_w(receiver_on=False, servo_moving=True, transmitting=True) \
        == pytest.approx(25 + 3 + 5 + 0.5 + 1.5)


def test_motion_energy_matches_quadrature():
    plan = plan_motion([(0, 0), (40, 0), (40, 30)], heading0_rad=1.0, speed_mps=1.3, limits=BOAT)
    e = BOAT_POWER.motion_energy_j(plan.speed_integrals())
    tt = np.linspace(plan.t0, plan.t_end, 400_001)
    v = plan.speeds_at(tt)
    turning = np.zeros_like(tt, dtype=bool)
    ph = plan.phases
    for t0, d, k in zip(ph["t_s"], ph["duration_s"], ph["kind"]):
        if k == 0:
            turning |= (tt >= t0) & (tt < t0 + d)
    p = np.where(turning, BOAT_POWER.turn_w, BOAT_POWER.prop_base_w + 60.0 * v**3)
    assert np.trapezoid(p, tt) == pytest.approx(e, rel=1e-4)
    assert BOAT_POWER.motion_power_w(plan.speed_integrals()) == pytest.approx(e / plan.t_end)


@pytest.mark.parametrize("power_w", [5.0, 63.0, 250.0])
def test_life_at_constant_draw_is_usable_capacity_over_power(power_w):
    b = Battery(400.0, cutoff_soc=0.05)
    expected = 400.0 * 0.95 * 3600 / power_w
    assert b.time_to_cutoff(power_w) == pytest.approx(expected, rel=1e-12)
    t, step = 0.0, 997.0
    while not b.empty:
        t += b.draw(power_w, step)
    assert t == pytest.approx(expected, rel=1e-12)
    assert b.soc == pytest.approx(0.05) and b.energy_used_wh == pytest.approx(380.0)
    assert b.draw(power_w, 10.0) == 0.0 and b.time_to_cutoff(power_w) == 0.0


def test_voltage_curve_monotone_and_sag():
    b = Battery(400.0, cells_series=4, internal_resistance_ohm=0.05)
    soc = np.linspace(0, 1, 501)
    ocv = np.array([b.ocv(s) for s in soc])
    assert np.all(np.diff(ocv) > 0)
    assert ocv[-1] == pytest.approx(16.8) and ocv[0] == pytest.approx(12.0)
    loaded = np.array([b.voltage(100.0, s) for s in soc])
    assert np.all(np.diff(loaded) > 0) and np.all(loaded < ocv)
    v = b.voltage(100.0)  # full: 16.8 V, I ~ 6 A, sag ~ 0.3 V
    assert v == pytest.approx(16.8 - 0.05 * 100.0 / v, abs=1e-12)
    assert b.current(100.0) == pytest.approx(100.0 / v)
    # voltage falls as the pack discharges
    v_full = b.voltage(50.0)
    b.draw(50.0, 3600.0 * 4)
    assert b.soc == pytest.approx(0.5) and b.voltage(50.0) < v_full


def test_heavy_draw_hits_voltage_cutoff_before_soc_cutoff():
    b = Battery(100.0, cells_series=4, cutoff_soc=0.05, cutoff_v=13.2,
                internal_resistance_ohm=0.2)
    p = 300.0  # OCV must be 13.2 + 0.2 * 300 / 13.2 = 17.75 V > full: empty at once
    assert b.cutoff_soc_at(p) == 1.0 and b.time_to_cutoff(p) == 0.0
    p = 60.0  # OCV needed 14.109 V -> 3.527 V/cell -> soc 0.177
    s_cut = np.interp((13.2 + 0.2 * 60 / 13.2) / 4, [3.45, 3.55], [0.1, 0.2])
    assert b.cutoff_soc_at(p) == pytest.approx(s_cut)
    assert b.time_to_cutoff(p) == pytest.approx((1 - s_cut) * 100 * 3600 / p)
    t = b.draw(p, 1e9)
    assert b.empty and b.voltage(p) == pytest.approx(13.2, abs=1e-9)
    assert t == pytest.approx((1 - s_cut) * 100 * 3600 / p)


def test_default_packs():
    assert boat_battery().capacity_wh == BOAT_CAPACITY_WH and boat_battery().cells_series == 4
    assert rover_battery().capacity_wh == ROVER_CAPACITY_WH
    assert 22 < rover_battery().ocv(0.5) < 28  # 24 V class
    assert Battery(100.0, soc0=0.5).energy_wh == pytest.approx(50.0)


def test_draw_to_the_computed_cutoff_time_empties_despite_rounding():
    b = Battery(123.456, cutoff_soc=0.07)
    p = 47.3
    t_cut = b.time_to_cutoff(p)
    b.draw(p, 1000.0)
    t_left = t_cut - 1000.0
    assert b.draw(p, t_left * (1 - 1e-12)) == pytest.approx(t_left) and b.empty

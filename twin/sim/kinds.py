"""Defaults of each robot kind, and the physics objects a robot's config asks for.

``boat``: OceanScience QBoat, 2 m, ~1 m/s (thesis ch 2). ``rover``: Clearpath Husky A100
on lake ice, < 2 m/s, 1 m/s typical (thesis ch 2). A config field left at ``None`` takes
the kind's (or the physics model's) default.
"""

from __future__ import annotations

import math

from twin.physics import battery as battery_mod
from twin.physics import gps as gps_mod
from twin.physics.antenna import LoopAntenna
from twin.physics.receiver import ReceiverModel
from twin.physics.servo import ServoModel
from twin.physics.vehicle import BOAT, ROVER, KinematicLimits


def _pick(value, default):
    return default if value is None else value


def limits(rc) -> KinematicLimits:
    base = BOAT if rc.kind == "boat" else ROVER
    max_speed = _pick(rc.max_speed_mps, max(base.max_speed_mps, rc.speed_mps))
    return KinematicLimits(
        max_speed_mps=max_speed,
        accel_mps2=_pick(rc.accel_mps2, base.accel_mps2),
        turn_rate_rad_s=math.radians(rc.turn_rate_dps) if rc.turn_rate_dps is not None else base.turn_rate_rad_s,
        cruise_speed_mps=rc.speed_mps,
    )


def servo(rc) -> ServoModel:
    sc, d = rc.servo, ServoModel()
    return ServoModel(
        speed_rad_s=math.radians(sc.speed_dps) if sc.speed_dps is not None else d.speed_rad_s,
        step_rad=math.radians(sc.step_deg),
        settle_s=_pick(sc.settle_s, d.settle_s),
        min_angle_rad=math.radians(sc.min_deg) if sc.min_deg is not None else d.min_angle_rad,
        max_angle_rad=math.radians(sc.max_deg) if sc.max_deg is not None else d.max_angle_rad,
    )


def antenna(rc) -> LoopAntenna:
    ac, d = rc.antenna, LoopAntenna()
    return LoopAntenna(front_back_db=ac.front_back_db, null_depth_db=_pick(ac.null_depth_db, d.null_depth_db),
                       multipath=ac.multipath)


def receiver(rc) -> ReceiverModel:
    c, d = rc.receiver, ReceiverModel()
    return ReceiverModel(
        noise_floor_dbm=_pick(c.noise_floor_dbm, d.noise_floor_dbm),
        threshold_db=_pick(c.threshold_db, d.threshold_db),
        miss_prob=_pick(c.miss_prob, d.miss_prob),
        rssi_noise_db=_pick(c.rssi_noise_db, d.rssi_noise_db),
        tune_s=_pick(c.tune_s, d.tune_s),
    )


def power(rc) -> battery_mod.PowerModel:
    base = battery_mod.BOAT_POWER if rc.kind == "boat" else battery_mod.ROVER_POWER
    pc = rc.power
    changes = {
        name: getattr(pc, name)
        for name in ("computer_w", "receiver_w", "servo_moving_w", "radio_idle_w", "radio_tx_w")
        if getattr(pc, name) is not None
    }
    if pc.propulsion_w_at_1mps is not None:  # rescale the speed-dependent terms to this draw at 1 m/s
        at1 = base.propulsion_w(1.0)
        scale = (pc.propulsion_w_at_1mps - base.prop_base_w) / max(at1 - base.prop_base_w, 1e-9)
        changes["prop_lin_w_per_mps"] = base.prop_lin_w_per_mps * scale
        changes["prop_cubic_w_per_mps3"] = base.prop_cubic_w_per_mps3 * scale
    from dataclasses import replace

    return replace(base, **changes)


def battery(rc) -> battery_mod.Battery:
    bc = rc.battery
    make = battery_mod.boat_battery if rc.kind == "boat" else battery_mod.rover_battery
    kw = dict(cutoff_soc=bc.cutoff_soc, soc0=bc.initial_soc)
    if bc.internal_resistance_ohm is not None:
        kw["internal_resistance_ohm"] = bc.internal_resistance_ohm
    if bc.cells_series is not None:
        kw["cells_series"] = bc.cells_series
    if bc.capacity_wh is not None:
        kw["capacity_wh"] = bc.capacity_wh
    return make(**kw)


def gps_model(rc, rng) -> gps_mod.GpsErrorModel:
    g = rc.gps
    kw = {}
    for name in ("sigma_m", "tau_s", "dropout_rate_per_h", "dropout_mean_s"):
        if getattr(g, name) is not None:
            kw[name] = getattr(g, name)
    if g.heading_sigma_deg is not None:
        kw["heading_sigma_rad"] = math.radians(g.heading_sigma_deg)
    return gps_mod.GpsErrorModel(rng, **kw)


def link(lc, rng):
    """The link of a ``LinkConfig``: its kind's preset with the fields the file sets."""
    from twin.physics import comms as comms_mod

    from dataclasses import replace

    preset = comms_mod.PRESETS[lc.kind]
    changes = {
        name: getattr(lc, name)
        for name in ("range_m", "loss_at_half_range", "loss_at_range", "latency_s", "outage_rate_per_h", "outage_mean_s")
        if getattr(lc, name) is not None
    }
    return comms_mod.Link(replace(preset, **changes), rng)

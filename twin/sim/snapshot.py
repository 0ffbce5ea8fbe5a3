"""The world's state at a checkpoint, as JSON, and putting a world back into it.

What a resumed simulation (or HIL emulator) needs to continue exactly where a checkpoint
was taken: per robot the body at rest (position, heading, odometer, loads, the lazy
power integration), the battery's energy, the antenna servo's angle and the tuned
frequency. Everything else is a function of time (GPS error grid, tag schedules, keyed
receiver noise, fish tracks) and needs no saving. Floats survive JSON exactly.
"""

from __future__ import annotations

import math
from typing import Any


def body_state(body, t_s: float) -> dict[str, Any]:
    """A body's state at ``t_s`` without changing it (a plan still running is noted)."""
    plan = body.plan
    odo = body.odometer_m
    if plan is not None and t_s >= plan.t0:
        t = min(t_s, plan.t_end)
        xy, heading = plan.position_at(t), plan.heading_at(t)
        odo += float(plan.distance_until(t))
    else:
        xy, heading = body._rest_xy, body._rest_heading
    b = body.battery
    return {"t_s": float(t_s), "xy_m": [float(xy[0]), float(xy[1])], "heading_rad": float(heading), "odometer_m": float(odo),
            "moving": bool(plan is not None and t_s < plan.t_end), "loads_w": dict(body.loads),
            "t_power_s": float(body._t_power), "battery_j": float(b._e_j), "battery_empty": bool(b.empty),
            "empty_at_s": body.empty_at_s}


def restore_body(body, st: dict[str, Any]) -> None:
    """Put a body back at rest in the state ``body_state`` returned."""
    import numpy as np

    body.plan = None
    body._rest_xy = np.asarray(st["xy_m"], dtype=float)
    body._rest_heading = float(st["heading_rad"])
    body.odometer_m = float(st["odometer_m"])
    body.loads = {k: float(v) for k, v in st["loads_w"].items()}
    if st.get("moving"):
        body.loads.pop("propulsion", None)  # it stops where the checkpoint saw it
    body._t_power = float(st["t_power_s"])
    body.battery._e_j = float(st["battery_j"])
    body.battery.empty = bool(st["battery_empty"])
    body.empty_at_s = st.get("empty_at_s")


def truth_time(truth: dict[str, Any] | None, default: float | None) -> float | None:
    """The world time a truth snapshot was taken at (under HIL it is not the env time of
    the checkpoint record); ``default`` for snapshots without one."""
    for st in (truth or {}).values():
        if isinstance(st, dict) and st.get("t_s") is not None:
            return float(st["t_s"])
    return default


def world_truth(world) -> dict[str, Any]:
    """``{robot: state}`` of a ``twin.world.World`` now."""
    now = float(world.env.now)
    out = {}
    for robot in world.robots:
        st = body_state(world.bodies[robot.name], now)
        st["servo_rad"] = float(robot.servo.angle())
        st["tuned_mhz"] = getattr(robot.receiver, "_tuned", None)
        out[robot.name] = st
    return out


def restore_world(world, truth: dict[str, Any]) -> None:
    """Put a ``World`` (built with its env at the checkpoint's time) into ``truth``."""
    for robot in world.robots:
        st = truth.get(robot.name)
        if st is None:
            continue
        restore_body(world.bodies[robot.name], st)
        servo_rad = st.get("servo_rad")
        if servo_rad is not None and math.isfinite(servo_rad) and hasattr(robot.servo, "_angle"):
            robot.servo._angle = float(servo_rad)
        if hasattr(robot.receiver, "_tuned"):
            robot.receiver._tuned = st.get("tuned_mhz")

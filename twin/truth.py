"""The world's truth beside each bearing a mission takes.

``BearingTruth(world)`` is a telemetry sink: for every ``bearing`` record it keeps the
record joined with what only the simulated world knows, looked up as the record is
emitted (the robot holds station while it measures, so its true position then is the
sensor's; a moving fish is taken where it was at mid-bearing):

``true_sensor_xy_m``, ``true_tag_xy_m``, ``true_range_m`` (m), ``true_direction_rad``
(sensor to tag, rad CCW from east), ``sensor_error_m`` (GPS position error of the pose
the bearing reports), and, for a successful bearing, ``axis_error_true_rad`` (the fitted
axis against the true direction from the true position, in [-pi/2, pi/2): the sensor's
own error, thesis Fig 3.3) and ``axis_error_seen_rad`` (against the direction from the
reported pose: what an estimator sees), and ``used_off_rad`` (|used half - true
direction| in [0, pi], None when no half was used: above pi/2 the wrong half).
"""

from __future__ import annotations

import math

import numpy as np


def _wrap(a: float, period: float = 2.0 * math.pi) -> float:
    return (a + 0.5 * period) % period - 0.5 * period


class BearingTruth:
    """Telemetry sink (``twin.record.telemetry.Sink``) over a ``twin.world.World``."""

    def __init__(self, world) -> None:
        self.world = world
        self.fish = {t.name: f for t, _, f in world.tags}
        self.tag_depth_m = {t.name: t.depth_m for t, _, _ in world.tags}
        self.bearings: list[dict] = []

    def write(self, rec: dict) -> None:
        if rec["kind"] != "bearing":
            return
        true_sensor = self.world.bodies[rec["robot"]].position_at(rec["t_s"])
        true_tag = self.fish[rec["tag"]].position_at(rec["t_s"] - 0.5 * rec["duration_s"])
        d = true_tag - true_sensor
        truth = math.atan2(d[1], d[0])
        seen = np.asarray(rec["sensor_xy_m"], dtype=float)
        ds = true_tag - seen
        out = {**{k: rec[k] for k in ("robot", "tag", "t_s", "ok", "reason", "z_rad", "used_rad", "duration_s",
                                      "sensor_xy_m")},
               "true_sensor_xy_m": true_sensor.tolist(), "true_tag_xy_m": true_tag.tolist(),
               "true_range_m": float(np.hypot(*d)), "true_direction_rad": truth,
               "sensor_error_m": float(np.hypot(*(seen - true_sensor))), "tag_depth_m": self.tag_depth_m[rec["tag"]],
               "axis_error_true_rad": None, "axis_error_seen_rad": None, "used_off_rad": None}
        if rec["ok"]:
            out["axis_error_true_rad"] = _wrap(rec["z_rad"] - truth, math.pi)
            out["axis_error_seen_rad"] = _wrap(rec["z_rad"] - math.atan2(ds[1], ds[0]), math.pi)
        if rec["used_rad"] is not None:
            out["used_off_rad"] = abs(_wrap(rec["used_rad"] - truth))
        self.bearings.append(out)

    def close(self) -> None:
        pass


def run_with_truth(scenario):
    """Simulate ``scenario``; returns ``(summary, bearings)`` with each bearing's truth."""
    from twin.record.telemetry import Telemetry
    from twin.world import World

    world = World(scenario, Telemetry())
    sink = BearingTruth(world)
    world.telemetry.add(sink)
    return world.run(), sink.bearings

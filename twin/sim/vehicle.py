"""Simulated vehicle: waypoint navigation on the robot's own pose estimate.

``goto`` routes around islands on the water map (the geofence) and drives the body
along a closed-form motion plan: one SimPy timeout per call, not per step. The robot
steers by its estimate, so it arrives where its GPS says the goal is: the true stop is
off by the GPS error, as in the field. Propulsion power follows the plan's speed
profile exactly (``PowerModel.motion_energy_j`` over the plan's speed integrals),
spread evenly over the drive.
"""

from __future__ import annotations


import simpy

from twin.devices import GotoResult, Pose
from twin.physics.navigation import Unreachable
from twin.physics.vehicle import plan_motion


class SimVehicle:
    def __init__(self, env, body, water, limits, speed_mps: float, gps, telemetry) -> None:
        self.env, self.body, self.water, self.limits = env, body, water, limits
        self.speed_mps = speed_mps
        self.gps = gps
        self.telemetry = telemetry
        self._drive_proc: simpy.Process | None = None
        self._last = None  # (time, plan, rest position, Pose) of the last pose

    def pose(self) -> Pose:
        """The estimate now: the body's true pose plus the GPS's error. Kept for the time it
        was taken, the plan and the rest pose it came from (a pose is asked again at the same
        time, e.g. as a drive ends and the next begins: a tenth of the ~6,000 a run), so a
        repeat is the same Pose."""
        now = self.env.now
        body = self.body
        plan, rest = body.plan, body._rest_xy
        last = self._last
        if last is not None and last[0] == now and last[1] is plan and last[2] is rest:
            return last[3]
        x, y, h = body.pose_at(now)
        ex, ey, fix, eh = self.gps.error_at(now)
        pose = Pose(x + ex, y + ey, h + eh, float(now), fix)
        self._last = (now, plan, rest, pose)
        return pose

    def goto(self, x_m: float, y_m: float) -> simpy.Event:
        self._drive_proc = self.env.process(self._drive(float(x_m), float(y_m)))
        return self._drive_proc

    def stop(self) -> simpy.Event:
        if self._drive_proc is not None and self._drive_proc.is_alive:
            self._drive_proc.interrupt("stopped")
        return self.env.timeout(0)

    def _drive(self, x: float, y: float):
        env, body = self.env, self.body
        if body.empty:
            return GotoResult(False, "battery empty")
        if not self.water.contains((x, y)):
            return GotoResult(False, "outside geofence")
        pose = self.pose()
        # steer so that the estimate arrives at the goal: the true goal is offset by the error
        true_xy = body.position_at(env.now)
        gx, gy = x - (pose.x_m - true_xy[0]), y - (pose.y_m - true_xy[1])
        try:
            route = self.water.route(true_xy, (gx, gy), snap_goal=True)
        except Unreachable as exc:
            return GotoResult(False, f"unreachable: {exc}")
        plan = plan_motion(route, body.heading_at(env.now), self.speed_mps, self.limits, t0_s=env.now)
        if self.telemetry.enabled:
            self.telemetry.emit("path", env.now, robot=body.name, name="route", points_xy_m=[list(p) for p in route])
        mean_w = self._propulsion_mean_w(plan)
        duration = plan.t_end - env.now
        left = body.time_left_s(extra_w=mean_w)
        reason, reached = "", True
        if left < duration:
            plan = plan.truncate(env.now + left)
            duration, reason, reached = left, "battery empty", False
        body.start_plan(plan)
        body.set_load("propulsion", mean_w)
        try:
            yield env.timeout(duration)
        except simpy.Interrupt:
            body.plan = body.plan.truncate(env.now, brake=False)
            reason, reached = "stopped", False
        body.set_load("propulsion", 0.0)
        start_odo = body.odometer_m
        body.settle()
        return GotoResult(reached, reason, body.odometer_m - start_odo)

    def _propulsion_mean_w(self, plan) -> float:
        span = plan.t_end - plan.t0
        if span <= 0:
            return 0.0
        return self.body.power.motion_energy_j(plan.speed_integrals()) / span

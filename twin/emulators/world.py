"""The simulated world behind the wire-level emulators: the twin's own ``World`` (same
lake, tags, tag radios, fish, bodies, GPS error processes, battery and receiver models,
from the same seeded streams as ``twin.world.run``), clocked by wall time.

The emulators' clock: ``t = (monotonic() - m0) / factor`` simulated seconds (``factor``
wall seconds per simulated second, as ``simpy.rt``). The world's objects read ``env.now``;
here that is this clock. All emulator threads touch the world under ``lock``.

What each emulator does with it: the vehicle emulator (the autopilot) drives the robot's
``Body`` along closed-form motion plans (``twin.physics.vehicle.plan_motion``) towards the
targets it is sent, steering by its own estimate (truth + the GPS error process), and
reports that estimate; the NMEA emulator reports truth + GPS error; the RSSI emulator
evaluates ``twin.physics.radio.listen`` with the body's true track and the antenna angle
of the Dynamixel emulator at each pulse.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from twin.physics import radio
from twin.physics.vehicle import plan_motion
from twin.sim import kinds


class EmuClock:
    """Simulated seconds from the wall clock; ``now`` makes it a stand-in for ``env``."""

    def __init__(self, factor: float) -> None:
        self.factor = float(factor)
        self.m0 = time.monotonic()
        self.u0 = time.time()

    def __call__(self) -> float:
        return (time.monotonic() - self.m0) / self.factor

    @property
    def now(self) -> float:
        return self()

    def unix(self, t_s: float) -> float:
        """UNIX time of simulated time ``t_s`` (what a device stamps its records with)."""
        return self.u0 + t_s * self.factor

    def wall_s(self, sim_s: float) -> float:
        return sim_s * self.factor


class EmuRobot:
    """One robot's truth and models, as the emulators see it."""

    def __init__(self, world: "EmuWorld", robot, body, rc) -> None:
        self.world = world
        self.name = robot.name
        self.kind = robot.kind
        self.body = body
        self.cfg = rc
        self.gps = robot.gps  # twin.sim.gps.GridGps: error_at(t)
        self.battery = robot.battery  # twin.sim.battery.SimBattery
        self.sim_receiver = robot.receiver
        self.sim_vehicle = robot.vehicle
        self.limits = kinds.limits(rc)
        self.speed_mps = rc.speed_mps
        self.servo_model = kinds.servo(rc)
        self.antenna_angle = lambda t: 0.0  # replaced by the Dynamixel emulator's angle_at
        self.target_xy: tuple[float, float] | None = None  # true goal of the present plan
        self.commanded_xy: tuple[float, float] | None = None  # the target as commanded (estimate frame)
        self.gps_forced_loss = False  # fault: the receiver reports no fix

    # -- truth and estimate ----------------------------------------------------------------
    def true_xy(self, t: float) -> np.ndarray:
        return np.asarray(self.body.position_at(t), dtype=float)

    def estimate(self, t: float) -> tuple[float, float, float, bool, float]:
        """(x, y, heading, fix, speed) as the autopilot believes: truth + GPS/compass error."""
        ex, ey, fix, eh = self.gps.error_at(t)
        xy = self.body.position_at(t)
        plan = self.body.plan
        speed = float(plan.speed_at(t)) if plan is not None and t <= plan.t_end else 0.0
        return float(xy[0] + ex), float(xy[1] + ey), self.body.heading_at(t) + eh, bool(fix), speed

    def gps_reading(self, t: float) -> tuple[float, float, bool]:
        ex, ey, fix, _ = self.gps.error_at(t)
        xy = self.body.position_at(t)
        return float(xy[0] + ex), float(xy[1] + ey), bool(fix) and not self.gps_forced_loss

    # -- the autopilot's actions -------------------------------------------------------------
    def drive_to(self, t: float, x: float, y: float) -> None:
        """Head straight for the estimated point (x, y) from where we are at ``t``."""
        body = self.body
        if self.commanded_xy is not None and math.hypot(x - self.commanded_xy[0], y - self.commanded_xy[1]) < 0.05:
            return  # the same target again (the GCS resends it): keep driving the present plan
        self.commanded_xy = (x, y)
        ex, ey, _, _ = self.gps.error_at(t)
        goal = (x - ex, y - ey)  # steer so that the estimate arrives there
        body.settle(t)
        start = body.position_at(t)
        if math.hypot(goal[0] - start[0], goal[1] - start[1]) < 1e-3:
            self.target_xy = goal
            return
        plan = plan_motion([tuple(start), goal], body.heading_at(t), self.speed_mps, self.limits, t0_s=t)
        body.start_plan(plan)
        mean_w = self.sim_vehicle._propulsion_mean_w(plan)  # the simulated vehicle's power model
        body.set_load("propulsion", mean_w)
        self.target_xy = goal

    def hold(self, t: float) -> None:
        body = self.body
        if body.plan is not None:
            plan = body.plan
            if t < plan.t_end:
                body.plan = plan.truncate(t, brake=False)
            body.settle(t)
        body.set_load("propulsion", 0.0)
        self.target_xy = self.commanded_xy = None

    def tick(self, t: float) -> None:
        """End a finished plan (so the propulsion load stops)."""
        plan = self.body.plan
        if plan is not None and t >= plan.t_end:
            self.body.settle(t)
            self.body.set_load("propulsion", 0.0)

    # -- the radio --------------------------------------------------------------------------
    def pulses(self, f_mhz: float, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Pulses the receiver reports on ``f_mhz`` in [t0, t1): the sim receiver's physics
        with the true track and the antenna angle of the servo emulator at each pulse."""
        rx = self.sim_receiver
        heard = [(tag, fish, depth) for tag, fish, depth in rx.sources if rx.model.hears(f_mhz, tag.frequency_mhz)]
        if not heard or t1 <= t0:
            return np.empty(0), np.empty(0)
        body = self.body
        sources = [(tag, fish.position_at(0.5 * (t0 + t1)), depth) for tag, fish, depth in heard]

        def rx_xy(ts):
            return np.array([body.position_at(float(x)) for x in ts], dtype=float).reshape(-1, 2)

        def alpha(ts):
            return np.array([body.heading_at(float(x)) + self.antenna_angle(float(x)) for x in ts])

        return radio.listen(f_mhz, t0, t1, sources, rx_xy, alpha, rx.antenna, rx.propagation, rx.model, rx.rng)


class EmuWorld:
    """The twin's ``World`` for ``scenario``, re-clocked to wall time for the emulators."""

    def __init__(self, scenario, factor: float) -> None:
        from twin.world import World

        self.scenario = scenario
        self.clock = EmuClock(factor)
        self.lock = threading.RLock()
        self.world = World(scenario)
        w = self.world
        for body in w.bodies.values():
            body.env = self.clock
            body._t_power = 0.0
        self.robots: dict[str, EmuRobot] = {}
        for robot, rc in zip(w.robots, scenario.robots):
            for dev in (robot.gps, robot.receiver, robot.vehicle, robot.servo):
                if hasattr(dev, "env"):
                    dev.env = self.clock
            self.robots[robot.name] = EmuRobot(self, robot, w.bodies[robot.name], rc)
        self.tags = w.tags  # (TagConfig, TagRadio, FishMotion)
        self.water = w.water

    def now(self) -> float:
        return self.clock()

    def true_tag_xy(self, name: str, t: float | None = None) -> list[float]:
        for cfg, _, fish in self.tags:
            if cfg.name == name:
                return fish.position_at(self.now() if t is None else t).tolist()
        raise KeyError(name)

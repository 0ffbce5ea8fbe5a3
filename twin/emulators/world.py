"""The simulated world behind the wire-level emulators: the twin's own ``World`` (same
lake, tags, tag radios, fish, bodies, GPS error processes, battery and receiver models,
from the same seeded streams as ``twin.world.run``), clocked by wall time.

The emulators' clock (``EmuClock``, the world's ``env``): simulated seconds, ``factor``
wall seconds per simulated second (as ``simpy.rt``). It stands still at ``t0_s`` (0, or
a resumed checkpoint's time) until ``start()``, which ``hardware.runtime`` calls as the
mission starts, so the world's time and the simulation's agree: a HIL mission sees the
same GPS error, pulse times and keyed receiver noise (``twin.sim.pulses``) at the same
mission time as ``twin.world.run``. All emulator threads touch the world under ``lock``.

What each emulator does with it: the vehicle emulator (the autopilot) drives the robot's
``Body`` along closed-form motion plans (``twin.physics.vehicle.plan_motion``) towards the
targets it is sent, steering by its own estimate (truth + the GPS error process) and,
stopped farther than ``wp_radius_m`` from the target by that estimate (the GPS error
drifted during the drive), driving on until it is within it once, as an autopilot
closing the loop on its EKF does (the simulated vehicle stops where its plan ends); then
it stays until the next target. It reports that estimate; the NMEA emulator reports truth + GPS error; the RSSI emulator
evaluates ``twin.physics.radio.listen`` with the body's true track and the antenna angle
of the Dynamixel emulator at each pulse.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from twin.physics.vehicle import plan_motion
from twin.sim import kinds


class EmuClock:
    """Simulated seconds from the wall clock, standing at ``t0_s`` until ``start()``;
    ``now`` makes it a stand-in for ``env``."""

    def __init__(self, factor: float, t0_s: float = 0.0) -> None:
        self.factor = float(factor)
        self.t0 = float(t0_s)
        self.m_created, self.u_created = time.monotonic(), time.time()
        self._start: tuple[float, float] | None = None  # (monotonic, unix) at start()
        self.started = threading.Event()

    def start(self) -> None:
        """Let the world's time run (from ``t0_s``, now)."""
        if self._start is None:
            self._start = (time.monotonic(), time.time())
            self.started.set()

    def __call__(self) -> float:
        st = self._start
        return self.t0 if st is None else self.t0 + (time.monotonic() - st[0]) / self.factor

    @property
    def now(self) -> float:
        return self()

    def unix(self, t_s: float) -> float:
        """UNIX time of simulated time ``t_s`` (what a device stamps its records with)."""
        st = self._start
        return (time.time() if st is None else st[1]) + (t_s - self.t0) * self.factor

    def time_of_unix(self, u: float) -> float:
        """The world time a UNIX stamp of ``unix`` stands for (its inverse)."""
        st = self._start
        return self.t0 + (u - (time.time() if st is None else st[1])) / self.factor

    def device_s(self) -> float:
        """A device's own clock (UNIX s, running ``1/factor`` fast since creation; never stands still)."""
        return self.u_created + (time.monotonic() - self.m_created) / self.factor

    def wall_s(self, sim_s: float) -> float:
        return sim_s * self.factor


class Pacer:
    """Wall-clock pacing of an emulator loop: ``wait(stop)`` sleeps to the next tick every
    ``period_sim_s`` of simulated time (False when ``stop`` is set)."""

    def __init__(self, clock: EmuClock, period_sim_s: float) -> None:
        self.period = clock.wall_s(period_sim_s)
        self.next = time.monotonic()

    def wait(self, stop: threading.Event) -> bool:
        self.next += self.period
        wait = self.next - time.monotonic()
        if wait < -self.period:  # fell behind (a loaded machine): do not burst to catch up
            self.next, wait = time.monotonic(), 0.0
        return not (wait > 0 and stop.wait(wait)) and not stop.is_set()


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
        self.arrived = False  # within wp_radius_m of the commanded target once
        self.wp_radius_m = 2.0  # the autopilot's WP_RADIUS (twin hil sets the rig's arrive_radius_m)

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
        if self.commanded_xy is not None and math.hypot(x - self.commanded_xy[0], y - self.commanded_xy[1]) < 0.05:
            return  # the same target again (the GCS resends it): keep driving the present plan
        self.commanded_xy = (x, y)
        self.arrived = False
        self._plan_to(t, x, y)

    def _plan_to(self, t: float, x: float, y: float) -> None:
        body = self.body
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
        """End a finished plan (so the propulsion load stops); stopped off the target by
        the estimate, drive on to it."""
        plan = self.body.plan
        if plan is not None and t >= plan.t_end:
            self.body.settle(t)
            self.body.set_load("propulsion", 0.0)
            plan = None
        if plan is None and self.commanded_xy is not None and not self.arrived:
            x, y, _, fix, _ = self.estimate(t)
            cx, cy = self.commanded_xy
            if not fix:
                return
            if math.hypot(cx - x, cy - y) > self.wp_radius_m:
                self._plan_to(t, cx, cy)
            else:
                self.arrived = True

    # -- the radio --------------------------------------------------------------------------
    def pulses(self, f_mhz: float, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Pulses the receiver reports on ``f_mhz`` in [t0, t1): the sim receiver's physics
        and keyed noise with the true track and the servo emulator's angle at each pulse."""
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

        return rx.keyed.listen(f_mhz, t0, t1, sources, rx_xy, alpha, rx.antenna, rx.propagation)

    def state(self, t: float, servo_rad: float, tuned_mhz: float | None) -> dict:
        """The checkpoint truth of this robot (``twin.sim.snapshot``)."""
        from twin.sim.snapshot import body_state

        st = body_state(self.body, t)
        st["servo_rad"], st["tuned_mhz"] = float(servo_rad), tuned_mhz
        return st


class EmuWorld:
    """The twin's ``World`` for ``scenario`` on an ``EmuClock``; ``truth``: a checkpoint's
    world state to start from (at ``t0_s``), as a resumed simulation does."""

    def __init__(self, scenario, factor: float, t0_s: float = 0.0, truth: dict | None = None) -> None:
        from twin.sim.snapshot import restore_world
        from twin.world import World

        self.scenario = scenario
        self.clock = EmuClock(factor, t0_s)
        self.lock = threading.RLock()
        self.world = w = World(scenario, env=self.clock)
        if truth:
            restore_world(w, truth)
        self.robots: dict[str, EmuRobot] = {}
        for robot, rc in zip(w.robots, scenario.robots):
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

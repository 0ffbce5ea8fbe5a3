"""The SimPy world: build a lake, its tags and robots from a scenario, run the mission,
and summarize it with the truth.

``run(scenario)`` is the whole simulation; the mission itself runs in
``twin.runtime.execute`` over simulated device bundles, exactly as it would over real
ones. Randomness: one named stream per model from the scenario seed (``twin.rng``).
"""

from __future__ import annotations

import math
import time

import numpy as np
import simpy

from twin import rng as rngs
from twin.devices import Robot
from twin.physics.fish import FishMotion
from twin.physics.navigation import water_map
from twin.physics.propagation import Propagation
from twin.physics.radio import TagRadio
from twin.record.telemetry import Telemetry
from twin.runtime import execute, uncertainty_m
from twin.scenario import Scenario, lake_polygon
from twin.sim import kinds
from twin.sim.battery import SimBattery
from twin.sim.body import Body
from twin.sim.gps import GridGps
from twin.sim.radio import Network, SimRadio
from twin.sim.receiver import SimReceiver
from twin.sim.servo import SimServo
from twin.sim.vehicle import SimVehicle


# The recording's pose and battery cadence in simulation, s of simulated time: a 1 m/s boat's
# track points 10 m apart, six times finer than the base station's reports (comms
# report_period_s, 60 s). It was 5 s; at 10 s the two records are a third of a journal
# instead of three quarters, and ``--journal`` costs about half as much (README "Performance").
RECORD_PERIOD_S = 10.0


class CountingEnvironment(simpy.Environment):
    """A SimPy environment that counts the events it processes: those it scheduled (SimPy
    numbers each, ``_eid``) less those still queued, so counting costs nothing per event
    (a ``step`` override cost 0.4 us an event)."""

    def __init__(self, initial_time: float = 0) -> None:
        super().__init__(initial_time)
        self._peeks = 0  # numbers taken from ``_eid`` by ``events_processed`` (a gap keeps the order)

    @property
    def events_processed(self) -> int:
        scheduled = next(self._eid) - self._peeks
        self._peeks += 1
        return scheduled - len(self._queue)


class World:
    """Everything true about one run, and the simulated devices over it."""

    def __init__(self, scenario: Scenario, telemetry: Telemetry | None = None,
                 env: simpy.Environment | None = None) -> None:
        """``env``: the SimPy environment to build in (default: a fresh counting one;
        the hardware-in-the-loop emulators pass a ``simpy.rt.RealtimeEnvironment``)."""
        self.scenario = s = scenario
        self.telemetry = telemetry or Telemetry()
        self.env = env = CountingEnvironment() if env is None else env
        self.recorder_events = 0  # events of the recording's own pose process (not the world's)
        self._reporters: dict[str, simpy.Process] = {}  # status reports to the base (none while docked)
        self.water_polygon = lake_polygon(s)
        self.water = water_map(self.water_polygon)  # built once per lake in a process
        seed = s.seed
        self.propagation = Propagation(ice_m=s.lake.ice_m, snow_m=s.lake.snow_m,
                                       conductivity_us_cm=s.lake.water_conductivity_us_cm)
        self.tags = []  # (TagConfig, TagRadio, FishMotion)
        for t in s.tags:
            radio = TagRadio.build(t.frequency_mhz, rngs.stream_seed(seed, "tag", t.name), self.propagation,
                                   period_s=t.pulse_period_s, jitter_s=t.pulse_jitter_s, width_s=t.pulse_width_s,
                                   tx_power_dbm=t.tx_power_dbm)
            m = t.motion
            fish = FishMotion(t.position, self.water_polygon, m.model, m.speed_sigma_mps, m.step_s,
                              rngs.stream(seed, "fish", t.name), max_speed_mps=m.max_speed_mps, sites=m.sites,
                              cruise_mps=m.cruise_mps, day_start_h=m.day_start_h, night_start_h=m.night_start_h,
                              strategy=m.strategy, flee_range_m=m.flee_range_m, robots_xy=self._robots_xy)
            self.tags.append((t, radio, fish))
        sources = [(radio, fish, t.depth_m) for t, radio, fish in self.tags]
        freqs = tuple(t.frequency_mhz for t in s.tags)

        self.bodies: dict[str, Body] = {}
        self.robots: list[Robot] = []
        positions = {}
        for rc in s.robots:
            body = Body(env, rc.name, (rc.start.x_m, rc.start.y_m), math.radians(rc.start.heading_deg),
                        kinds.battery(rc), kinds.power(rc))
            self.bodies[rc.name] = body
            positions[rc.name] = (lambda b=body: b.position_at(b.env.now))
            gps = GridGps(env, body, kinds.gps_model(rc, rngs.stream(seed, "gps", rc.name)))
            vehicle = SimVehicle(env, body, self.water, kinds.limits(rc), rc.speed_mps, gps, self.telemetry)
            servo_model = kinds.servo(rc)
            servo = SimServo(env, body, servo_model, body.power.servo_moving_w - body.power.servo_idle_w)
            antenna = kinds.antenna(rc)
            rx_args = (env, body, servo, sources, antenna, self.propagation, kinds.receiver(rc),
                       rngs.stream(seed, "receiver", rc.name), freqs)
            if rc.receiver.fidelity == "iq":  # synthesized samples through the SDR's detector (slow)
                from twin.sim.iq_receiver import IQSimReceiver

                receiver = IQSimReceiver(*rx_args, sdr=rc.receiver.sdr)
            else:
                receiver = SimReceiver(*rx_args)
            body.set_load("hotel", body.power.hotel_w())  # computer, sensors, receiver, idle servo and radio
            self.robots.append(Robot(rc.name, rc.kind, vehicle, servo, receiver, gps, None, SimBattery(body),
                                     home_xy_m=(rc.start.x_m, rc.start.y_m)))
        base = s.comms.base if s.comms.base is not None else (s.robots[0].start.x_m, s.robots[0].start.y_m)
        self.base_xy = base
        positions["base"] = lambda: base
        links = {tuple(sorted((lc.a, lc.b))): kinds.link(lc, rngs.stream(seed, "link", lc.a, lc.b)) for lc in s.comms.links}
        self.network = Network(env, links, positions, self.telemetry)
        for robot in self.robots:
            robot.radio = SimRadio(env, robot.name, self.network)

    def _robots_xy(self, t_s: float) -> np.ndarray:
        """The robots' true positions at ``t_s`` (now, or ahead on their motion plans), (N, 2) m."""
        return np.array([b.position_at(t_s) for b in self.bodies.values()]).reshape(-1, 2)

    # -- processes -------------------------------------------------------------------
    def _evader(self, fish):
        """An evader decides each step when it starts, from where the robots are then."""
        while True:
            fish.position_at(self.env.now)
            yield self.env.timeout(fish.step_s)

    def _reporter(self, robot: Robot, period_s: float):
        """Each robot reports its pose and battery to the base, as the field system does
        (while docked it does not: ``_dock`` interrupts this process, and starts it again
        when the robot leaves the dock)."""
        while True:
            try:
                yield self.env.timeout(period_s)
            except simpy.Interrupt:
                return
            pose = robot.vehicle.pose()
            robot.radio.send("base", {"pose": (pose.x_m, pose.y_m), "soc": robot.battery.state().soc}, topic="status")

    def _recorder(self, period_s: float) -> None:
        """Poses, battery and moving tags' truth for the recording (only with a telemetry sink
        attached), every ``period_s`` from now. A pose evaluates the motion plan once: the true
        position, and the GPS's error on it for the estimate (``SimVehicle.pose``), which the
        links' distances use too. One event per pass, scheduled as a process's start and
        timeouts would be (the same order among equal times), but a bare callback: no
        process to resume. The summary's ``events`` leaves them out (``recorder_events``), so
        it is the same with or without a sink."""
        env, tel, positions = self.env, self.telemetry, self.network.positions
        write = tel.write
        moving = [(t.name, fish) for t, _, fish in self.tags if fish.model != "fixed"]
        next_step = {name: max(1, math.ceil(env.now / fish.step_s)) for name, fish in moving}
        robots = [(r.name, self.bodies[r.name], r.gps.error_at) for r in self.robots]
        index = {name: i for i, (name, _, _) in enumerate(robots)}
        # per comm link: its ends, each one's index in ``robots`` (None: not a robot), the link, its range,
        # and whether it was up at the last pass (None before the first)
        links = [[a, b, index.get(a), index.get(b), link, link.model.range_m, None]
                 for (a, b), link in self.network.links.items()]
        tick = _Tick(env)

        def sample(_event) -> None:
            self.recorder_events += 1
            now = env.now
            t = float(now)
            poses = [(name, body, body.pose_at(now), error_at(now)) for name, body, error_at in robots]
            for ln in links:  # comm links, drawn while up
                a, b, ia, ib, link, range_m, was_up = ln
                pa = positions[a]() if ia is None else poses[ia][2]  # (x, y, heading)
                pb = positions[b]() if ib is None else poses[ib][2]
                d = math.hypot(pa[0] - pb[0], pa[1] - pb[1])  # Network.distance
                up = d <= range_m and link.up_at(now)
                if was_up != up:
                    ln[6] = up
                    tel.emit("link", now, a=a, b=b, up=up, distance_m=d)
            for name, fish in moving:  # a moving tag's truth at each motion step passed
                while next_step[name] * fish.step_s <= now:
                    k_t = next_step[name] * fish.step_s
                    tel.emit("tag", k_t, tag=name, true_xy_m=fish.position_at(k_t).tolist())
                    next_step[name] += 1
            for name, body, (x, y, h), (ex, ey, fix, eh) in poses:
                write({"kind": "pose", "t_s": t, "robot": name, "true_xy_m": [x, y], "est_xy_m": [x + ex, y + ey],
                       "heading_rad": h + eh, "fix": fix})
                soc, v, p, used, _ = body.battery_reading()
                write({"kind": "battery", "t_s": t, "robot": name, "soc": soc, "voltage_v": v, "power_w": p,
                       "energy_used_wh": used})
            tick.again(sample, period_s)

        tick.again(sample, 0, simpy.events.URGENT)

    def run(self, until_s: float | None = None, resume=None) -> dict:
        """Run the mission; ``resume`` (``twin.record.resume.ResumePoint``): continue that
        journaled mission in a world restored at its checkpoint (see ``run``)."""
        s, env, tel = self.scenario, self.env, self.telemetry
        wall0 = time.perf_counter()
        if resume is not None:
            from twin.runtime import resume_refusal

            why = resume_refusal(s) or next((f"tag {t.name!r} is an evader: its track depends on where the robots "
                                              "were, which a resumed world does not hold" for t in s.tags
                                              if t.motion.model == "evader"), None)
            if why:  # before the journal is touched
                raise ValueError(why)
        if tel.enabled:
            if resume is None:
                tel.emit("run_start", 0.0, **self._run_start())
            else:
                tel.emit("resume", env.now, **resume.record())
            self._recorder(RECORD_PERIOD_S)
        for robot in self.robots:
            if self.network.link(robot.name, "base") is not None:
                self._reporters[robot.name] = env.process(self._reporter(robot, s.comms.report_period_s))
        for _, _, fish in self.tags:
            if fish.model == "evader":
                env.process(self._evader(fish))
        ctx = execute(env, self.robots, s, tel, until_s, resumed=resume, truth=self.truth, on_dock=self._dock)
        for body in self.bodies.values():
            body.integrate()  # energy up to the end
        summary = self.summary(ctx, time.perf_counter() - wall0)
        if tel.enabled:
            tel.emit("run_end", env.now, summary=summary)
        return summary

    def _dock(self, name: str, docked: bool) -> None:
        """A robot docked: its hotel load becomes the scenario's ``power.docked_w`` and its
        status reports stop; out again (``docked`` False): both come back."""
        rc = self.scenario.robot(name)
        body = self.bodies[name]
        body.set_load("hotel", float(rc.power.docked_w) if docked else body.power.hotel_w())
        proc = self._reporters.get(name)
        if proc is None:
            return
        if docked and proc.is_alive:
            proc.interrupt()
        elif not docked and not proc.is_alive:
            robot = next(r for r in self.robots if r.name == name)
            self._reporters[name] = self.env.process(self._reporter(robot, self.scenario.comms.report_period_s))

    def truth(self) -> dict:
        """The world's state now, for a journal checkpoint (``twin.sim.snapshot``)."""
        from twin.sim.snapshot import world_truth

        return world_truth(self)

    def _tag_xy(self, name: str, t_s: float) -> list[float]:
        """Tag ``name``'s true position at ``t_s``, m (for a controller's summary sections)."""
        return next(fish for t, _, fish in self.tags if t.name == name).position_at(t_s).tolist()

    def _run_start(self) -> dict:
        s = self.scenario
        origin = s.lake.origin
        from twin.record.attach import scenario_digest

        return dict(scenario=s.name, seed=s.seed, scenario_digest=scenario_digest(s),
                    origin_lat_lon=None if origin is None else [origin.lat_deg, origin.lon_deg],
                    lake_outline_xy_m=[list(p) for p in s.lake.outline],
                    islands_xy_m=[[list(p) for p in isl] for isl in s.lake.islands],
                    tags=[{"name": t.name, "frequency_mhz": t.frequency_mhz, "true_xy_m": list(t.position)} for t in s.tags],
                    robots=[{"name": r.name, "kind": r.kind, "home_xy_m": [r.start.x_m, r.start.y_m]} for r in s.robots],
                    base_xy_m=list(self.base_xy), precision_m=s.mission.precision_m, duration_s=s.mission.duration_s)

    def summary(self, ctx, wall_s: float) -> dict:
        s, env = self.scenario, self.env
        robots = {}
        for robot in self.robots:
            body = self.bodies[robot.name]
            b = robot.battery.state()
            robots[robot.name] = {
                "kind": robot.kind,
                "distance_m": body.distance_m(),
                "energy_wh": b.energy_used_wh,
                "battery_soc_end": b.soc,
                "battery_empty": b.empty,
                "bearings": ctx.bearings[robot.name],
                "failed_bearings": ctx.failed_bearings[robot.name],
                "failed_bearing_reasons": dict(ctx.failures[robot.name]),
                "returned_home": ctx.returned_home[robot.name],
                "docked_s": ctx.docked_s[robot.name],
                "messages": {k: self.network.by_sender[robot.name][k] for k in ("sent", "delivered", "dropped")},
                "final_xy_m": body.position_at(env.now).tolist(),
            }
        tags = {}
        for t, _, fish in self.tags:
            out = ctx.outcomes[t.name]
            # a moving fish is judged where it was when the estimate was made
            true_xy = fish.position_at(env.now if out.estimate_t_s is None else out.estimate_t_s)
            err = nees = None
            if out.estimate_xy_m is not None:
                e = np.asarray(out.estimate_xy_m, dtype=float) - true_xy
                err = float(np.hypot(*e))
                nees = _nees(e, out.cov_m2)
            tags[t.name] = {
                "frequency_mhz": t.frequency_mhz,
                "true_xy_m": true_xy.tolist(),
                "true_xy_at_estimate_m": None if out.estimate_t_s is None else true_xy.tolist(),
                "true_xy_end_m": fish.position_at(env.now).tolist(),
                "estimate_t_s": out.estimate_t_s,
                "estimate_xy_m": out.estimate_xy_m,
                "cov_m2": out.cov_m2,
                "uncertainty_m": None if out.cov_m2 is None else uncertainty_m(np.asarray(out.cov_m2)),
                "error_m": err,
                "nees": nees,
                "detected": out.detected,
                "localized": out.localized,
                "time_to_localize_s": out.time_to_localize_s,
                "bearings": out.n_bearings,
                "method": out.method,
                "reason": out.reason,
            }
        from twin.missions.registry import controller_module

        extra = getattr(controller_module(s.mission.controller), "summary_sections", None)
        return {
            "scenario": s.name,
            "source": s.source,
            "seed": s.seed,
            "controller": s.mission.controller,
            "sim_time_s": float(env.now),
            "wall_time_s": wall_s,
            "events": None if getattr(env, "events_processed", None) is None
            else env.events_processed - self.recorder_events,
            "tags_detected": sum(t["detected"] for t in tags.values()),
            "tags_localized": sum(t["localized"] for t in tags.values()),
            "robots": robots,
            "tags": tags,
            "localization": [dict(r) for r in ctx.localizations],
            **ctx.sections,
            "messages": self.network.totals(),
            "log": ctx.events[-50:],
            **({} if extra is None else extra(ctx, truth_xy=self._tag_xy)),
        }


class _Tick(simpy.Event):
    """One event object scheduled again and again, each time with one callback (an event
    from ``schedule``: one eid, as a ``Timeout`` or a process's start would take)."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self._ok, self._value = True, None

    def again(self, callback, delay: float, priority=simpy.events.NORMAL) -> None:
        self.callbacks = [callback]
        self.env.schedule(self, priority, delay)


def _nees(error_xy_m: np.ndarray, cov_m2) -> float | None:
    """e' P^-1 e of an estimate's error against its covariance (chi-square(2) when the
    covariance is honest); None without a usable covariance."""
    if cov_m2 is None:
        return None
    P = np.asarray(cov_m2, dtype=float)
    det = P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0]
    if not det > 0.0:
        return None
    return float(error_xy_m @ np.linalg.solve(P, error_xy_m))


def run(scenario: Scenario, *, telemetry: Telemetry | None = None, until_s: float | None = None,
        resume=None) -> dict:
    """Simulate ``scenario`` and return its summary (deterministic but for ``wall_time_s``).
    ``resume``: a ``twin.record.resume.ResumePoint``; the world starts at its checkpoint's
    time and state, so the rest of the mission is the same as without the interruption."""
    if resume is None:
        return World(scenario, telemetry).run(until_s)
    from twin.sim.snapshot import restore_world, truth_time

    truth = resume.truth
    world = World(scenario, telemetry, env=CountingEnvironment(truth_time(truth, resume.t_s)) if truth else None)
    if truth:
        restore_world(world, truth)
    return world.run(until_s, resume=resume)

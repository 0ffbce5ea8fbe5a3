"""Run a scenario's mission on real devices, in wall-clock time.

``run_hardware(scenario, rig)`` builds one ``twin.devices.Robot`` per rig robot from the
drivers of this package, in a ``simpy.rt.RealtimeEnvironment`` (``factor`` wall seconds
per mission second: 1 on the boat; smaller under ``twin hil``), waits for every device to
come up (vehicle heartbeat and position, servo set up, a first GPS fix), and hands the
bundles to ``twin.runtime.execute``, exactly as the simulation does. Safety is on
whatever the controller does: the driver's geofence check before every goto and HOLD on
link loss, and ``hardware.safety`` returns home on low battery. Controllers handle device
failures themselves (a failed bearing, a held vehicle); a ``DeviceError`` that escapes
the controller ends the mission: every vehicle is told to HOLD, and the summary says why
(``aborted``).

Journal: with a ``JournalWriter(fsync=True)`` among the telemetry sinks every record is
with the OS as it happens, and on disk with every checkpoint and bearing and within about
a second otherwise (group commit, ``twin.record.journal``). ``resume`` (a ``twin.record.resume.
ResumePoint``): the mission continues from the journal's last checkpoint, appending to
the same journal with times going on from its last record; the robot is wherever it is.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from twin.devices import Robot
from twin.physics.navigation import WaterMap
from twin.record.telemetry import Telemetry
from twin.runtime import execute, uncertainty_m
from twin.scenario import Scenario, lake_polygon

from .battery import MavlinkBattery
from .bridge import Bridge, realtime_env
from .dynamixel_servo import DynamixelServo
from .errors import DeviceError
from .gps import GpsdGps, NmeaGps, VehicleGps
from .mavlink_vehicle import MavlinkVehicle
from .rig import Rig, RigError, check_against
from .rssi_receiver import LineReceiver
from .safety import GuardedVehicle, battery_guard
from .udp_radio import UdpRadio


class HardwareError(RuntimeError):
    """The rig could not be brought up (one line, says which device)."""


@dataclass
class Truth:
    """What a hardware-in-the-loop world knows and a boat does not (for the summary)."""

    tag_xy: Callable[[str], list[float]]
    robot_xy: Callable[[str], list[float]]
    robot_distance_m: Callable[[str], float]
    extra: dict = field(default_factory=dict)
    snapshot: Callable[[], dict] | None = None  # the world's state for journal checkpoints


def scenario_origin(scenario: Scenario, default: tuple[float, float] | None = None) -> tuple[float, float]:
    o = scenario.lake.origin
    if o is not None:
        return (o.lat_deg, o.lon_deg)
    if default is not None:
        return default
    raise HardwareError(f"{scenario.source}: lake.origin is needed to run on hardware (GPS speaks lat/lon)")


class HardwareRun:
    """The devices of one hardware run and the environment they live in."""

    def __init__(self, scenario: Scenario, rig: Rig, telemetry: Telemetry, factor: float | None = None,
                 origin: tuple[float, float] | None = None, initial_time_s: float = 0.0) -> None:
        check_against(rig, scenario)
        if rig.uses_emulator():
            raise RigError(rig.source, "-", rig.uses_emulator()[0], "'emulator' only works under twin hil")
        self.scenario, self.rig, self.telemetry = scenario, rig, telemetry
        self.factor = factor or rig.time_factor
        self.env = realtime_env(self.factor, initial_time_s)
        self.bridge = Bridge(self.env, rig.poll_wall_s)
        self.origin = origin or scenario_origin(scenario)
        self.water = WaterMap(lake_polygon(scenario))
        self.robots: list[Robot] = []
        self.vehicles: dict[str, MavlinkVehicle] = {}
        self.servos: dict[str, DynamixelServo] = {}
        self.guards: dict[str, GuardedVehicle] = {}
        self._early: list | None = []  # log records of the bring-up, emitted after run_start
        try:
            for rr in rig.robots:
                self._build(rr)
        except Exception:
            self.bridge.close()
            raise

    def report(self, level: str, text: str, robot: str | None = None) -> None:
        """A log record; those of the bring-up wait for the run's first record (``run_start``)."""
        if self._early is not None:
            self._early.append((self.env.now, level, text, robot))
            return
        self.telemetry.emit("log", self.env.now, level=level, text=text, robot=robot)

    def _build(self, rr) -> None:
        rc = self.scenario.robot(rr.name)
        rep = lambda level, text, n=rr.name: self.report(level, text, n)  # noqa: E731
        key = rr.vehicle.signing_key(self.rig.base_dir)
        vehicle = MavlinkVehicle(self.bridge, rr.vehicle, self.origin, geofence=self.water, speed_mps=rc.speed_mps,
                                 signing_key=key, report=rep, name=rr.name)
        self.vehicles[rr.name] = vehicle
        servo = DynamixelServo(self.bridge, rr.servo, report=rep, name=f"{rr.name} servo")
        self.servos[rr.name] = servo
        freqs = tuple(t.frequency_mhz for t in self.scenario.tags)
        if rr.receiver.transport == "sdr":
            from twin.sdr.source import SourceError

            try:
                receiver = self._sdr_receiver(rr.receiver, freqs)
            except SourceError as exc:  # no dongle, no library, no recording: one line
                raise HardwareError(f"{rr.name} receiver: {exc}") from None
        else:
            receiver = LineReceiver(self.bridge, rr.receiver, freqs)
        if rr.gps.source == "gpsd":
            gps = GpsdGps(self.bridge, rr.gps, self.origin)
        elif rr.gps.source == "nmea":
            gps = NmeaGps(self.bridge, rr.gps, self.origin)
        else:
            gps = VehicleGps(vehicle, rr.gps, self.origin)
        battery = MavlinkBattery(vehicle, rr.battery)
        radio = UdpRadio(self.bridge, rr.name, rr.radio, self.telemetry)
        guarded = GuardedVehicle(vehicle)
        self.guards[rr.name] = guarded
        self.robots.append(Robot(rr.name, rc.kind, guarded, servo, receiver, gps, radio, battery,
                                 home_xy_m=(rc.start.x_m, rc.start.y_m)))

    def _sdr_receiver(self, cfg, freqs):
        """``twin.sdr.device.SdrReceiver`` on the rig's dongle or recording."""
        import time as _time

        from twin.sdr.detector import DetectorConfig
        from twin.sdr.device import SdrReceiver
        from twin.sdr.sigmf_io import RecordingError, RecordingWriter, open_recording
        from twin.sdr.source import RecordingSource, SourceError

        widths = {t.pulse_width_s for t in self.scenario.tags}
        det = DetectorConfig(calibration_db=cfg.calibration_db, pulse_width_s=min(widths) if widths else 0.02)
        base = self.rig.base_dir
        if cfg.sdr_source == "emulator":  # twin hil: the emulated world's samples (twin.emulators.iq)
            from twin.emulators.iq import lookup

            source = lookup(cfg.recording)
            source.attach(self.bridge.unix_of_env_time, self.bridge.env_time_of_unix)
            det = DetectorConfig(calibration_db=source.front.calibration_db, pulse_width_s=det.pulse_width_s)
        elif cfg.sdr_source == "sigmf":
            try:
                source = RecordingSource(open_recording(base / cfg.recording), float(self.env.now))
            except RecordingError as exc:
                raise SourceError(str(exc)) from None
        else:
            from twin.sdr.rtlsdr import RtlSdrSource, open_rtlsdr

            dev = open_rtlsdr(cfg.device_index, cfg.serial_number)
            source = RtlSdrSource(dev, lambda: self.bridge.env_time_of_unix(_time.time()), cfg.sample_rate_hz,
                                  freqs[0] if freqs else 49.0, "auto" if cfg.gain_db is None else cfg.gain_db, cfg.ppm)
        self.bridge.on_close(source.close)
        recorder = None
        if cfg.record_to:
            recorder = RecordingWriter(base / cfg.record_to, source.sample_rate_hz, source.center_mhz, "ci16_le",
                                       cfg.calibration_db, description=f"twin: {self.scenario.name} live reception")
        names = {t.frequency_mhz: t.name for t in self.scenario.tags}
        rx = SdrReceiver(self.env, source, freqs, det, silence_s=cfg.silence_s, recorder=recorder, names=names,
                         fixed_tuning=cfg.sdr_source == "sigmf")
        self.bridge.on_close(rx.close)
        if recorder is not None:
            self.bridge.on_close(rx.close_recording)
        return rx

    def bring_up(self, gps_timeout_s: float = 5.0) -> None:
        """Wait for every vehicle's real position (``MavlinkVehicle.wait_ready``: heartbeat,
        message rates, failsafe parameters, GPS fix, EKF, home; at most the rig's
        ``ready_timeout_s``), set every servo up, and wait (at most ``gps_timeout_s``, then
        a warning) for a first fix from every GPS."""
        env = self.env
        waits = []
        for name, v in self.vehicles.items():
            waits.append((f"{name} vehicle", v.wait_ready()))
        for name, s in self.servos.items():
            waits.append((f"{name} servo", s.setup()))
        for what, ev in waits:
            try:
                ok = env.run(until=ev)
            except DeviceError as exc:
                raise HardwareError(f"{what}: {exc}") from None
            if ok is False:
                name = what.split()[0]
                raise HardwareError(f"{what}: {self.vehicles[name].not_ready_reason} "
                                    f"({self.rig.robot(name).vehicle.connection})")
        t_end = env.now + self.bridge.timeout_s(gps_timeout_s, 1.0)
        while env.now < t_end and any(r.gps.fix() is None for r in self.robots):
            env.run(until=env.now + self.bridge.poll_s)
        for r in self.robots:
            if r.gps.fix() is None:
                self.report("warn", f"{r.name}: no GPS fix yet ({self.rig.robot(r.name).gps.source}); starting anyway",
                            r.name)

    def _recorder(self, period_s: float, truth: Truth | None):
        tel = self.telemetry
        while True:
            now = self.env.now
            for robot in self.robots:
                p = robot.vehicle.pose()
                tel.emit("pose", now, robot=robot.name, true_xy_m=truth.robot_xy(robot.name) if truth else None,
                         est_xy_m=[p.x_m, p.y_m] if math.isfinite(p.x_m) else None, heading_rad=p.heading_rad,
                         fix=robot.gps.fix() is not None)
                b = robot.battery.state()
                tel.emit("battery", now, robot=robot.name, soc=b.soc, voltage_v=b.voltage_v, power_w=b.power_w,
                         energy_used_wh=b.energy_used_wh)
            yield self.env.timeout(period_s)

    def run(self, until_s: float | None = None, truth: Truth | None = None, robots: list[Robot] | None = None,
            record_period_s: float = 5.0, resume=None, on_start: Callable[[], float | tuple[float, float]] | None = None) -> dict:
        """Run the mission. ``until_s``: mission time to stop at; ``on_start()`` is called
        as the mission starts (HIL: starts the world's clock) and returns the mission time
        then (default: env time), or (that time, the UNIX time of it on the devices' clock)."""
        s, env, tel = self.scenario, self.env, self.telemetry
        wall0 = time.perf_counter()
        robots = robots or self.robots
        if tel.enabled and resume is None:  # (before the clock runs: it takes a moment)
            from twin.record.attach import scenario_digest

            self.digest = scenario_digest(s)
        self.bridge.resync()  # start on time, not racing through the bring-up's and imports' stalls
        started = on_start() if on_start is not None else None
        # on_start may also give the UNIX time its clock started at (the HIL world's clock,
        # whose devices stamp records by it): then the offset is exact, not two clock reads
        # with a busy machine's preemption between them
        mission_t0, unix0 = started if isinstance(started, tuple) else (started, None)
        # mission (HIL: world) time = env time - offset; env time by the wall clock, as device stamps are
        if unix0 is not None:
            env_t0 = self.bridge.env_time_of_unix(unix0)
        else:
            env_t0 = self.bridge.wall_now_env() if mission_t0 is not None else env.now
        self.mission_clock = {"env_t_s": env_t0, "mission_t_s": env.now if mission_t0 is None else mission_t0}
        until_env = None if until_s is None else (
            until_s if mission_t0 is None else env.now + until_s - mission_t0)
        if tel.enabled:
            if resume is None:
                tel.emit("run_start", env.now, **self._run_start(truth))
            else:
                tel.emit("resume", env.now, **resume.record())
        early, self._early = self._early or [], None
        for t, level, text, robot in early:  # (stamped now: a journal's times never go back)
            self.report(level, f"{text} (at bring-up, {t:.1f} s)" if t < env.now else text, robot)
        if tel.enabled:
            env.process(self._recorder(record_period_s, truth))
        for robot in self.robots:
            rc = s.robot(robot.name)
            env.process(battery_guard(env, robot, self.guards[robot.name], rc.battery.reserve_soc,
                                      lambda lv, tx, n=robot.name: self.report(lv, tx, n)))
        aborted = None
        ctx = None
        try:
            ctx = execute(env, robots, s, tel, until_env, resumed=resume,
                          truth=truth.snapshot if truth is not None else None)
        except DeviceError as exc:
            aborted = f"{type(exc).__name__}: {exc}"
            self.report("error", f"mission aborted: {aborted}; holding and disarming all vehicles")
        self.finish()
        summary = self.summary(ctx, time.perf_counter() - wall0, truth, aborted)
        if tel.enabled:
            tel.emit("run_end", env.now, summary=summary)
        return summary

    def finish(self) -> None:
        """End of mission: every vehicle HOLD, then disarmed; forged or unsigned MAVLink
        packets counted on a signed link are logged."""
        env = self.env
        env.run(until=env.all_of([v.finish() for v in self.vehicles.values()]))
        for name, v in self.vehicles.items():
            rej = v.link.rejected()
            if v.signed and (rej["forged"] or rej["unsigned"]):
                self.report("warn", f"{name}: MAVLink packets ignored: {rej['forged']} with a wrong signature, "
                                    f"{rej['unsigned']} unsigned", name)

    def _run_start(self, truth: Truth | None) -> dict:
        s = self.scenario
        return dict(scenario=s.name, seed=s.seed, scenario_digest=self.digest, origin_lat_lon=list(self.origin),
                    lake_outline_xy_m=[list(p) for p in s.lake.outline],
                    islands_xy_m=[[list(p) for p in isl] for isl in s.lake.islands],
                    tags=[{"name": t.name, "frequency_mhz": t.frequency_mhz,
                           "true_xy_m": truth.tag_xy(t.name) if truth else None} for t in s.tags],
                    robots=[{"name": r.name, "kind": r.kind, "home_xy_m": [r.start.x_m, r.start.y_m]} for r in s.robots],
                    precision_m=s.mission.precision_m, duration_s=s.mission.duration_s,
                    hardware={"rig": self.rig.name, "time_factor": self.factor})

    def summary(self, ctx, wall_s: float, truth: Truth | None, aborted: str | None) -> dict:
        s, env = self.scenario, self.env
        robots = {}
        for robot in self.robots:
            b = robot.battery.state()
            p = robot.vehicle.pose()
            robots[robot.name] = {
                "kind": robot.kind,
                "distance_m": truth.robot_distance_m(robot.name) if truth else None,
                "energy_wh": b.energy_used_wh,
                "battery_soc_end": b.soc,
                "battery_empty": b.empty,
                "bearings": ctx.bearings[robot.name] if ctx else 0,
                "failed_bearings": ctx.failed_bearings[robot.name] if ctx else 0,
                "failed_bearing_reasons": dict(ctx.failures[robot.name]) if ctx else {},
                "returned_home": ctx.returned_home[robot.name] if ctx else None,
                "docked_s": ctx.docked_s[robot.name] if ctx else None,
                # UDP has no acknowledgements: what reached the peers is not known here
                "messages": {"sent": robot.radio.sent, "delivered": None, "dropped": None},
                "final_xy_m": truth.robot_xy(robot.name) if truth else [p.x_m, p.y_m],
                "servo_stalls": self.servos[robot.name].stalls,
                "vehicle_link_up": self.vehicles[robot.name].link_up,
                "autopilot": self.vehicles[robot.name].autopilot_summary(),
            }
        tags = {}
        for t in s.tags:
            out = ctx.outcomes[t.name] if ctx else None
            true_xy = truth.tag_xy(t.name) if truth else None
            est = out.estimate_xy_m if out else None
            err = None if est is None or true_xy is None else float(np.hypot(*(np.asarray(est) - true_xy)))
            tags[t.name] = {
                "frequency_mhz": t.frequency_mhz, "true_xy_m": true_xy, "estimate_xy_m": est,
                "cov_m2": out.cov_m2 if out else None,
                "uncertainty_m": None if not out or out.cov_m2 is None else uncertainty_m(np.asarray(out.cov_m2)),
                "error_m": err, "detected": bool(out and out.detected), "localized": bool(out and out.localized),
                "time_to_localize_s": out.time_to_localize_s if out else None,
                "bearings": out.n_bearings if out else 0, "method": out.method if out else None,
                "reason": out.reason if out else (aborted or ""),
            }
        return {
            "scenario": s.name, "source": s.source, "seed": s.seed, "controller": s.mission.controller,
            "hardware": {"rig": self.rig.name, "rig_source": self.rig.source, "time_factor": self.factor},
            "aborted": aborted,
            "mission_clock": getattr(self, "mission_clock", None),
            "sim_time_s": float(env.now), "wall_time_s": wall_s, "events": 0,
            "tags_detected": sum(t["detected"] for t in tags.values()),
            "tags_localized": sum(t["localized"] for t in tags.values()),
            "robots": robots, "tags": tags, **(ctx.sections if ctx else {}),
            # UDP gives no acknowledgement: what was delivered or dropped is not known here (as
            # per robot); what the robots' radios took in is
            "messages": {"sent": sum(r.radio.sent for r in self.robots), "delivered": None, "dropped": None,
                         "received": sum(r.radio.received for r in self.robots), "by_reason": {}},
            "log": (ctx.events[-50:] if ctx else []),
            **(self._controller_sections(ctx) if ctx else {}),
        }

    def _controller_sections(self, ctx) -> dict:
        """The controller's own summary sections (``summary_sections``), without the truth at past times."""
        from twin.missions.registry import controller_module

        extra = getattr(controller_module(self.scenario.mission.controller), "summary_sections", None)
        return {} if extra is None else extra(ctx)

    def close(self) -> None:
        self.bridge.close()


def run_hardware(scenario: Scenario, rig: Rig, *, telemetry: Telemetry | None = None, until_s: float | None = None,
                 factor: float | None = None, resume=None, truth: Truth | None = None,
                 origin: tuple[float, float] | None = None, on_start: Callable[[], float] | None = None) -> dict:
    """Bring the rig up, run the mission, close the devices; returns the run summary.
    ``resume``: a ``twin.record.resume.ResumePoint`` (env time goes on from its last record)."""
    import twin.warm  # noqa: F401 - the mission's lazy imports, before the devices stream (see there)

    telemetry = telemetry or Telemetry()
    telemetry.wall_clock = time.time  # hardware records carry wall_time for the wall-clock timeline
    hw = HardwareRun(scenario, rig, telemetry, factor, origin,
                     initial_time_s=0.0 if resume is None else float(resume.last_t_s))
    try:
        hw.bring_up()
        return hw.run(until_s, truth, None, resume=resume, on_start=on_start)
    finally:
        hw.close()

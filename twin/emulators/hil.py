"""Hardware-in-the-loop: the twin's world behind wire-level emulators, the real drivers of
``hardware/`` in front of them, one scenario and seed.

``HilSession(scenario, rig, factor)`` starts, per scenario robot, a MAVLink vehicle
(UDP; the twin's emulator, or with ``vehicle="sitl"`` ArduPilot's real Rover SITL whose
SIMSTATE the other emulators follow), a Dynamixel servo (pty), an NMEA GPS (pty) read
by one real gpsd, and an RSSI stream (UDP), all over one ``EmuWorld`` clocked at ``factor`` wall seconds per simulated
second, plus a UDP "base" that takes the robots' messages; ``driver_rig`` is the rig
with every ``emulator`` field replaced by the real endpoint. ``run_hil`` runs the mission
through ``hardware.runtime`` and returns its summary, with the emulator's truth. The
world's clock starts with the mission (``EmuClock.start``), so mission time is world
time; fault times are world times. Resumed (``resume``): the world starts from the
journal checkpoint's truth and time, as a resumed simulation does.

A rig robot named ``"*"`` applies to every scenario robot. Without gpsd installed, a rig
asking for gpsd is switched to the NMEA serial driver reading the pty directly
(``gps_fallback``), and the summary says so.
"""

from __future__ import annotations

import dataclasses
import shutil
import socket
import threading

from hardware.rig import EMULATOR, RIGS_DIR, Rig, load_rig, with_endpoints
from twin.record.telemetry import Telemetry

from .dynamixel import DynamixelEmulator
from .mavlink_vehicle import MavlinkVehicleEmulator, free_udp_port
from .nmea import Gpsd, NmeaEmulator
from .radio import RadioRelay
from .rssi import RssiEmulator
from .world import EmuWorld

DEFAULT_RIG = RIGS_DIR / "emulators.yaml"
VEHICLES = ("emulator", "sitl")
SITL_MAX_SPEEDUP = 30.0  # what ardurover keeps up with on an idle 2-core machine
SITL_READY_S = 600.0  # bring-up wait for SITL (env s)
DEFAULT_ORIGIN = (44.9778, -93.2650)  # used when the scenario has no lake.origin


def free_udp_address() -> str:
    return f"127.0.0.1:{free_udp_port()}"


def expand_rig(rig: Rig, scenario) -> Rig:
    """Clone a ``"*"`` robot entry for every scenario robot without its own entry."""
    star = [r for r in rig.robots if r.name == "*"]
    if not star:
        return rig
    own = {r.name: r for r in rig.robots if r.name != "*"}
    robots = [own.get(rc.name) or dataclasses.replace(star[0], name=rc.name) for rc in scenario.robots]
    new = dataclasses.replace(rig, robots=robots)
    new.source = rig.source
    return new


class BaseStation:
    """Counts the datagrams the robots send to ``base``."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.messages = 0
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._loop, daemon=True, name="emu-base")
        self._t.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.sock.recvfrom(65536)
                self.messages += 1
            except (socket.timeout, TimeoutError):
                continue
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._t.join(timeout=1.0)
        self.sock.close()


class HilSession:
    def __init__(self, scenario, rig: Rig | None = None, factor: float = 1.0, use_gpsd: bool | None = None,
                 resume=None, vehicle: str = "emulator") -> None:
        if vehicle not in VEHICLES:
            raise ValueError(f"vehicle must be one of {', '.join(VEHICLES)}, not {vehicle!r}")
        self.scenario = scenario
        self.factor = factor
        self.vehicle_kind = vehicle
        self.rig = expand_rig(rig or load_rig(DEFAULT_RIG), scenario)
        o = scenario.lake.origin
        self.origin = (o.lat_deg, o.lon_deg) if o is not None else DEFAULT_ORIGIN
        from twin.sim.snapshot import truth_time

        self.truth0 = resume.truth if resume is not None else None
        t0 = truth_time(self.truth0, resume.t_s) if self.truth0 else 0.0
        self.world = EmuWorld(scenario, factor, t0_s=t0, truth=self.truth0)
        self.vehicles: dict[str, MavlinkVehicleEmulator] = {}
        self.servos: dict[str, DynamixelEmulator] = {}
        self.gps: dict[str, NmeaEmulator] = {}
        self.rssi: dict[str, RssiEmulator] = {}
        self.gpsd: Gpsd | None = None
        self.gps_fallback = False
        self.base = BaseStation()
        self.radio = RadioRelay(self.world)
        self._closers = [self.base.close, self.radio.close]
        wants_gpsd = any(r.gps.source == "gpsd" for r in self.rig.robots)
        if use_gpsd is None:
            use_gpsd = shutil.which("gpsd") is not None
        try:
            self._start(wants_gpsd and use_gpsd)
        except Exception:
            self.close()
            raise
        self.gps_fallback = wants_gpsd and not use_gpsd

    def _start(self, with_gpsd: bool) -> None:
        endpoints: dict[str, dict] = {}
        radio_addr = {r.name: (free_udp_address() if r.radio.address == EMULATOR else r.radio.address)
                      for r in self.rig.robots}
        for rr in self.rig.robots:
            robot = self.world.robots[rr.name]
            robot.wp_radius_m = rr.vehicle.arrive_radius_m  # the autopilot and the GCS agree on "arrived"
            key = rr.vehicle.signing_key(self.rig.base_dir)
            if self.vehicle_kind == "sitl":
                from .sitl_vehicle import SitlVehicle

                v = SitlVehicle(self.world, robot, self.origin, self.factor, self.scenario.robot(rr.name).start)
                self._closers.append(v.close)
                if key is not None:  # a fresh SITL has no key: put the rig's on it, as a user would
                    from hardware.signing import provision

                    provision(dataclasses.replace(rr.vehicle, connection=v.connection, bind_address=None), key,
                              timeout_s=30.0)
                vehicle_ep = {"vehicle.connection": v.connection}
            else:
                gcs = rr.vehicle.bind_address if rr.vehicle.bind_address not in (None, EMULATOR) \
                    else free_udp_address()
                v = MavlinkVehicleEmulator(self.world, robot, self.origin, signing_key=key,
                                           system_id=rr.vehicle.system_id, peer=gcs)
                self._closers.append(v.close)
                vehicle_ep = {"vehicle.connection": f"udpout:{v.endpoint}",
                              "vehicle.bind_address": gcs}  # the emulator answers this address only
            self.vehicles[rr.name] = v
            s = DynamixelEmulator(self.world.clock, rr.servo.id, robot.servo_model, rr.servo.zero_ticks,
                                  rr.servo.direction)
            self.servos[rr.name] = s
            self._closers.append(s.close)
            if self.truth0 and rr.name in self.truth0:
                s.set_angle(self.truth0[rr.name]["servo_rad"])
            robot.antenna_angle = s.angle_at
            g = NmeaEmulator(self.world, robot, self.origin)
            self.gps[rr.name] = g
            self._closers.append(g.close)
            if rr.receiver.transport == "sdr" and rr.receiver.sdr_source == "emulator":
                from .iq import EmuIQSource  # the SDR's samples, in-process (twin.emulators.iq)

                r = EmuIQSource(self.world, robot, rr.receiver.sample_rate_hz)
                rx_ep = {"receiver.recording": r.token}
            else:
                rx_addr = free_udp_address() if rr.receiver.address in (None, EMULATOR) else rr.receiver.address
                r = RssiEmulator(self.world, robot, rx_addr)
                rx_ep = {"receiver.address": rx_addr}
            self.rssi[rr.name] = r
            self._closers.append(r.close)
            peers = {}
            linked = {lc.b if lc.a == rr.name else lc.a for lc in self.scenario.comms.links if rr.name in (lc.a, lc.b)}
            wire = dict.fromkeys(sorted(linked & set(radio_addr)), EMULATOR)  # the robots it has a link with
            for name, addr in {**wire, **rr.radio.peers}.items():
                if addr != EMULATOR:
                    peers[name] = addr
                    continue
                to = self.base.address if name == "base" else radio_addr.get(name, addr)
                # over the emulated air: the scenario's link between the two decides what arrives
                peers[name] = self.radio.channel(rr.name, name, to) if self.radio.knows(name) else to
            endpoints[rr.name] = {
                **vehicle_ep,
                "servo.port": s.device,
                **rx_ep,
                "gps.device": g.device,
                "radio.address": radio_addr[rr.name],
                "radio.peers": peers,
            }
        if with_gpsd:
            self.gpsd = Gpsd([g.device for g in self.gps.values()])
            self._closers.append(self.gpsd.close)
            self.gpsd.wait_fix([g.device for g in self.gps.values()])
            for ep in endpoints.values():
                ep["gps.gpsd"] = self.gpsd.endpoint
        self.radio.start()
        rig = with_endpoints(self.rig, endpoints)
        if self.vehicle_kind == "sitl":  # SITL's EKF needs ~50 s of its time, and it lags on a busy machine
            rig = dataclasses.replace(rig, robots=[dataclasses.replace(r, vehicle=dataclasses.replace(
                r.vehicle, ready_timeout_s=max(r.vehicle.ready_timeout_s, SITL_READY_S))) for r in rig.robots])
            rig.source = self.rig.source
        if not with_gpsd:  # no gpsd here: read the NMEA pty directly
            rig = dataclasses.replace(rig, robots=[
                dataclasses.replace(r, gps=dataclasses.replace(r.gps, source="nmea", gpsd="127.0.0.1:2947"))
                if r.gps.source == "gpsd" else r for r in rig.robots])
            rig.source = self.rig.source
        self.driver_rig = rig

    def truth(self):
        from hardware.runtime import Truth

        w = self.world
        return Truth(tag_xy=lambda name: w.true_tag_xy(name),
                     robot_xy=lambda name: w.robots[name].true_xy(w.now()).tolist(),
                     robot_distance_m=lambda name: float(w.robots[name].body.distance_m()),
                     snapshot=self.snapshot)

    def snapshot(self) -> dict:
        """The world's state now, for a journal checkpoint (``twin.sim.snapshot``)."""
        w = self.world
        with w.lock:
            t = w.now()
            return {n: r.state(t, self.servos[n].angle_at(t), self.rssi[n].tuned) for n, r in w.robots.items()}

    def start(self) -> tuple[float, float]:
        """The mission starts: the world's clock runs. Returns the world (mission) time and
        the UNIX time the emulators stamp it with."""
        clock = self.world.clock
        clock.start()
        return clock.t0, clock.unix(clock.t0)

    def close(self) -> None:
        for fn in reversed(self._closers):
            try:
                fn()
            except Exception:  # noqa: BLE001
                pass
        self._closers = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def run_hil(scenario, rig: Rig | None = None, *, factor: float = 1.0, telemetry=None, until_s: float | None = None,
            resume=None, faults=None, use_gpsd: bool | None = None, inspect=None, vehicle: str = "emulator") -> dict:
    """Run ``scenario`` through the real drivers against the emulators; the summary has
    the emulator's truth and a ``hil`` section (time factor, gpsd, fallbacks).
    ``until_s``: mission (world) time; ``resume``: a ``twin.record.resume.ResumePoint``;
    ``faults``: [(when, fn(session))], ``when`` a world time (s) or a predicate on telemetry
    records (the fault fires, once, on the first record it accepts: a fault tied to what
    happened, not to how long it took on a busy machine); ``inspect(session)`` runs before
    the emulators close; ``vehicle``: "emulator" (the twin's MAVLink emulator) or "sitl"
    (ArduPilot's Rover SITL, ``twin.emulators.sitl_vehicle``)."""
    import twin.warm  # noqa: F401 - before the emulators' threads run (see there)
    from hardware.runtime import run_hardware

    with HilSession(scenario, rig, factor, use_gpsd, resume, vehicle) as session:
        stop = threading.Event()
        faults = list(faults or [])
        timed = [f for f in faults if not callable(f[0])]
        on_record = [f for f in faults if callable(f[0])]
        if timed:
            threading.Thread(target=_fault_loop, args=(session, timed, stop), daemon=True).start()
        if on_record:
            telemetry = telemetry if telemetry is not None else Telemetry()
            telemetry.add(_RecordFaults(session, on_record))
        try:
            summary = run_hardware(scenario, session.driver_rig, telemetry=telemetry, until_s=until_s, factor=factor,
                                   resume=resume, truth=session.truth(), origin=session.origin,
                                   on_start=session.start)
        finally:
            stop.set()
        drivers_counted = summary["messages"]  # what the drivers know: sent and received, no fates
        for name, r in summary["robots"].items():  # what the emulated air delivered (the drivers cannot know)
            r["messages"] = session.radio.counts(name)
        summary["messages"] = session.radio.totals()
        summary["hil"] = {"time_factor": factor, "gpsd": session.gpsd is not None, "driver_messages": drivers_counted,
                          "gps_fallback_nmea": session.gps_fallback,
                          "vehicle_messages_in": {n: dict(v.received) for n, v in session.vehicles.items()},
                          "vehicle": vehicle,
                          "vehicle_foreign_datagrams": {n: getattr(v, "foreign", 0) for n, v in session.vehicles.items()},
                          "vehicle_forged_packets": {n: v.link.rejected()["forged"] for n, v in session.vehicles.items()
                                                     if hasattr(v, "link")},
                          "servo_packets": {n: s.packets for n, s in session.servos.items()},
                          "base_messages": session.base.messages}
        if inspect is not None:
            inspect(session)
        return summary


class _RecordFaults:
    """A telemetry sink that injects each fault on the first record its predicate accepts."""

    def __init__(self, session: HilSession, faults) -> None:
        self.session, self.pending = session, list(faults)

    def write(self, record: dict) -> None:
        for fault in [f for f in self.pending if f[0](record)]:
            self.pending.remove(fault)
            fault[1](self.session)

    def close(self) -> None:
        pass


def _fault_loop(session: HilSession, faults, stop: threading.Event) -> None:
    """``faults``: [(t_s, fn(session))] at world (mission) times."""
    clock = session.world.clock
    for t_s, fn in sorted(faults, key=lambda f: f[0]):
        while not stop.is_set() and clock() < t_s:
            stop.wait(min(clock.wall_s(t_s - clock()), 0.05))
        if stop.is_set():
            return
        fn(session)

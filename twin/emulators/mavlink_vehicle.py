"""An ArduPilot-Rover-like vehicle on MAVLink 2 over UDP loopback (pymavlink), made to
behave as ArduPilot's Rover SITL does on the wire (``tests/test_vehicle_conformance.py``
runs the same checks against both).

Vehicle side (system 1, component 1, MAV_TYPE_SURFACE_BOAT or MAV_TYPE_GROUND_ROVER,
MAV_AUTOPILOT_ARDUPILOTMEGA). We bind ``udpin:127.0.0.1:PORT`` and serve one peer only:
``peer`` (HOST:PORT), or the first address that talks to us; datagrams from anyone else
are counted (``foreign``) and dropped, and nothing is sent to them.

Boot (``boot_s`` simulated seconds from creation, on the device clock): MANUAL and
disarmed; GLOBAL_POSITION_INT at (0, 0), GPS_RAW_INT without a fix, EKF_STATUS_REPORT
uninitialised, no HOME_POSITION, the pre-arm bit unhealthy, and arming refused
(COMMAND_ACK FAILED with STATUSTEXT "Arm: AHRS: waiting for home"); modes change.

Sent, on the emulator's simulated clock: HEARTBEAT 1 Hz (base_mode as ArduPilot's:
custom-mode flag, MANUAL_INPUT in MANUAL, GUIDED in GUIDED/RTL, SAFETY_ARMED;
system_status STANDBY in HOLD, ACTIVE in other modes, CRITICAL in failsafe),
GLOBAL_POSITION_INT at ``position_hz`` (truth + GPS error), GPS_RAW_INT, SYS_STATUS (the
pre-arm check bit healthy once booted), BATTERY_STATUS and EKF_STATUS_REPORT 1 Hz,
HOME_POSITION 0.5 Hz, COMMAND_ACK for every COMMAND_LONG, PARAM_VALUE for
PARAM_REQUEST_READ and PARAM_SET (``PARAMS``, WP_SPEED the scenario's speed as a boat
set up for it; unknown names get no answer, as from ArduPilot).

Honoured: SET_MODE and MAV_CMD_DO_SET_MODE (HOLD 4, GUIDED 15, RTL 11, MANUAL 0; every
mode change resets the speed to WP_SPEED), MAV_CMD_COMPONENT_ARM_DISARM,
MAV_CMD_DO_CHANGE_SPEED (at once), MAV_CMD_SET_MESSAGE_INTERVAL (GLOBAL_POSITION_INT's
rate), SET_POSITION_TARGET_GLOBAL_INT in GUIDED (kept while disarmed, driven to once
armed), MAV_CMD_NAV_RETURN_TO_LAUNCH, SETUP_SIGNING (ignored while armed, with a
STATUSTEXT). GCS failsafe as ArduPilot's: with FS_GCS_ENABLE, armed, and no HEARTBEAT
from system MAV_GCS_SYSID for FS_GCS_TIMEOUT (at least ``LIVENESS_WALL_S`` of wall time)
after one was seen: FS_ACTION (2 Hold, 1 RTL), with a STATUSTEXT. Signing: with
``signing_key`` every message is signed and unsigned ones are dropped (signatures
checked before the stream's timestamp, ``hardware.mavlink_link``). Faults: ``silence()``
stops everything we send (a dead radio or autopilot), ``resume()`` starts again;
``arming_refusal = "Arm: ..."`` refuses arming with that reason.
"""

from __future__ import annotations

import math
import socket
import threading

from hardware.bridge import LIVENESS_WALL_S
from hardware.mavlink_link import ROVER_MODES, MavlinkLink, connect, mavlink
from twin.scenario.geo import enu_to_latlon, latlon_to_enu

HOLD, GUIDED, RTL, MANUAL = ROVER_MODES["HOLD"], ROVER_MODES["GUIDED"], ROVER_MODES["RTL"], ROVER_MODES["MANUAL"]
INITIALISING = ROVER_MODES["INITIALISING"]
EKF_READY = (mavlink.EKF_ATTITUDE | mavlink.EKF_VELOCITY_HORIZ | mavlink.EKF_POS_HORIZ_REL
             | mavlink.EKF_POS_HORIZ_ABS | mavlink.EKF_PRED_POS_HORIZ_REL | mavlink.EKF_PRED_POS_HORIZ_ABS)
# ArduPilot Rover's defaults for what a GCS reads (name: (value, MAV_PARAM_TYPE))
PARAMS = {
    "FS_GCS_ENABLE": (0.0, mavlink.MAV_PARAM_TYPE_INT8), "FS_GCS_TIMEOUT": (5.0, mavlink.MAV_PARAM_TYPE_REAL32),
    "FS_ACTION": (2.0, mavlink.MAV_PARAM_TYPE_INT8), "FS_TIMEOUT": (1.5, mavlink.MAV_PARAM_TYPE_REAL32),
    "MAV_GCS_SYSID": (255.0, mavlink.MAV_PARAM_TYPE_INT16), "WP_SPEED": (5.0, mavlink.MAV_PARAM_TYPE_REAL32),
    "WP_RADIUS": (2.0, mavlink.MAV_PARAM_TYPE_REAL32), "CRUISE_SPEED": (5.0, mavlink.MAV_PARAM_TYPE_REAL32),
}


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class MavlinkVehicleEmulator:
    def __init__(self, world, robot, origin_deg, port: int = 0, signing_key: bytes | None = None,
                 system_id: int = 1, position_hz: float = 4.0, peer: str | None = None, boot_s: float = 2.0,
                 params: dict[str, float] | None = None) -> None:
        self.world, self.robot, self.origin = world, robot, origin_deg
        self.clock = world.clock
        self.port = port or free_udp_port()
        self.endpoint = f"127.0.0.1:{self.port}"
        self.system_id = system_id
        self.position_hz = position_hz
        self.params = {k: v for k, (v, _) in PARAMS.items()}
        # as a boat set up for the scenario (README: WP_SPEED near the scenario's speed); SITL's
        # defaults say 5 m/s, which the conformance tests ask for with params={"WP_SPEED": 5}
        self.params["WP_RADIUS"], self.params["WP_SPEED"] = robot.wp_radius_m, robot.speed_mps
        self.params.update(params or {})
        self.boot_s = boot_s
        self._born = self.clock.device_s()
        self.mode = MANUAL
        self.armed = False
        self.failsafe = False
        self.last_gcs_hb: float | None = None
        self.silent = False
        self.arming_refusal: str | None = None  # fault: arming refused with this STATUSTEXT
        self.received: dict[str, int] = {}
        self.foreign = 0  # datagrams from anyone but the peer
        self.targets: list[tuple[float, float]] = []
        self._pending: tuple[float, float] | None = None  # GUIDED target sent while disarmed
        self.home = tuple(robot.true_xy(0.0))
        self._reset_speed()
        self.peer: tuple[str, int] | None = None
        if peer:
            host, _, p = peer.rpartition(":")
            self.peer = (host, int(p))
        self.conn = connect(f"udpin:127.0.0.1:{self.port}", source_system=system_id, source_component=1,
                            signing_key=signing_key, link_id=1)
        self.conn.recv, self.conn.write = self._recv_from_peer, self._write_to_peer
        self.link = MavlinkLink(self.conn, self._on_message, name="emu-vehicle")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._telemetry_loop, name="emu-vehicle-tx", daemon=True)
        self._thread.start()

    # -- the one peer --------------------------------------------------------------------------
    def _recv_from_peer(self, n=None):
        try:
            data, addr = self.conn.port.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return b""
        if self.peer is None:
            self.peer = addr
        if addr != self.peer:
            self.foreign += 1
            return b""
        return data

    def _write_to_peer(self, buf) -> None:
        if self.peer is not None and not self.silent:
            try:
                self.conn.port.sendto(buf, self.peer)
            except OSError:
                pass

    # -- faults ------------------------------------------------------------------------------
    def silence(self) -> None:
        self.silent = True

    def resume(self) -> None:
        self.silent = False

    # -- state ---------------------------------------------------------------------------------
    def booted(self) -> bool:
        """The EKF has a position and home is set (``boot_s`` after creation)."""
        return self.clock.device_s() - self._born >= self.boot_s

    def _reset_speed(self) -> None:
        """ArduPilot resets the speed to WP_SPEED on every mode change."""
        self.robot.speed_mps = min(self.params["WP_SPEED"], self.robot.limits.max_speed_mps)

    # -- inbound ---------------------------------------------------------------------------------
    def _on_message(self, msg) -> None:
        kind = msg.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        t = self.clock()
        with self.world.lock:
            if kind == "HEARTBEAT":
                if msg.get_srcSystem() == int(self.params["MAV_GCS_SYSID"]):
                    self.last_gcs_hb = t
            elif kind == "SET_MODE":
                self._set_mode(t, msg.custom_mode)
            elif kind == "COMMAND_LONG":
                self._command(t, msg)
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                if self.mode == GUIDED:
                    xy = self._enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
                    self.targets.append(xy)
                    if self.armed:
                        self.robot.drive_to(t, *xy)
                    else:
                        self._pending = xy
            elif kind == "PARAM_REQUEST_READ":
                self._param_value(msg.param_id)
            elif kind == "PARAM_SET":
                if msg.param_id in self.params:
                    self.params[msg.param_id] = float(msg.param_value)
                self._param_value(msg.param_id)
            elif kind == "SETUP_SIGNING":
                if self.armed:
                    self._text(mavlink.MAV_SEVERITY_WARNING, "ignoring setup_signing while armed")
                else:
                    key = bytes(msg.secret_key)
                    if any(key):
                        self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=None,
                                                initial_timestamp=msg.initial_timestamp, link_id=1)
                    else:
                        self.conn.disable_signing()

    def _param_value(self, name: str) -> None:
        if name in self.params:
            names = list(self.params)
            self._send(self.conn.mav.param_value_encode(name.encode(), self.params[name],
                                                        PARAMS.get(name, (0, mavlink.MAV_PARAM_TYPE_REAL32))[1],
                                                        len(names), names.index(name)))

    def _text(self, severity: int, text: str) -> None:
        self._send(self.conn.mav.statustext_encode(severity, text.encode()[:50]))

    def _enu(self, lat: float, lon: float) -> tuple[float, float]:
        x, y = latlon_to_enu([[lat, lon]], self.origin)[0]
        return float(x), float(y)

    def _set_mode(self, t: float, mode: int) -> bool:
        if mode not in ROVER_MODES.values() or mode == INITIALISING:
            return False
        if int(mode) != self.mode:
            self._reset_speed()
        self.mode = int(mode)
        self._pending = None
        if self.mode in (HOLD, MANUAL):
            self.robot.hold(t)
        elif self.mode == RTL:
            self.robot.drive_to(t, *self._home_estimate(t))
        return True

    def _home_estimate(self, t: float) -> tuple[float, float]:
        ex, ey, _, _ = self.robot.gps.error_at(t)
        return self.home[0] + ex, self.home[1] + ey

    def _command(self, t: float, msg) -> None:
        cmd, result = msg.command, mavlink.MAV_RESULT_ACCEPTED
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not self._set_mode(t, int(msg.param2)):
                result = mavlink.MAV_RESULT_FAILED
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            refusal = "Arm: AHRS: waiting for home" if not self.booted() else self.arming_refusal
            if msg.param1 >= 0.5 and refusal:
                result = mavlink.MAV_RESULT_FAILED
                self._text(mavlink.MAV_SEVERITY_CRITICAL, refusal)
            elif msg.param1 >= 0.5:
                self.armed = True
                if self.mode == GUIDED and self._pending is not None:
                    self.robot.drive_to(t, *self._pending)
                    self._pending = None
            else:
                self.armed, self.failsafe = False, False
                self.robot.hold(t)
        elif cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            if msg.param2 > 0:
                speed = min(float(msg.param2), self.robot.limits.max_speed_mps)
                plan = self.robot.body.plan
                moving = plan is not None and t < plan.t_end and self.robot.commanded_xy is not None
                changed = abs(speed - self.robot.speed_mps) > 1e-9
                self.robot.speed_mps = speed
                if changed and moving:  # at once, as ArduPilot
                    self.robot._plan_to(t, *self.robot.commanded_xy)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(msg.param1) == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT and msg.param2 > 0:
                self.position_hz = 1e6 / msg.param2
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(t, RTL)
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send(self.conn.mav.command_ack_encode(cmd, result))

    # -- outbound --------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        if not self.silent and self.peer is not None:
            self.link.send(msg)

    def _telemetry_loop(self) -> None:
        """Periodic messages, paced on the wall clock at simulated rates (they flow while
        the world's clock stands before the mission): ``position_hz`` position, 1 Hz slow set."""
        from .world import Pacer

        pace = Pacer(self.clock, 1.0 / self.position_hz)
        k, slow_every, hz = 0, max(1, round(self.position_hz)), self.position_hz
        while pace.wait(self._stop):
            if self.position_hz != hz:  # MAV_CMD_SET_MESSAGE_INTERVAL
                hz = self.position_hz
                pace.period, slow_every, k = self.clock.wall_s(1.0 / hz), max(1, round(hz)), 0
            t = self.clock()
            try:
                msgs = self._due(t, k % slow_every == 0, k % (2 * slow_every) == 0)
            except Exception as exc:  # noqa: BLE001 - an emulator bug must not look like a dead link
                import sys

                print(f"vehicle emulator: {type(exc).__name__}: {exc}", file=sys.stderr)
                continue
            finally:
                k += 1
            for m in msgs:
                self._send(m)

    def _due(self, t: float, slow: bool, home: bool) -> list:
        with self.world.lock:
            booted = self.booted()
            self.robot.tick(t)
            msgs = [self._gcs_failsafe(t), self._position(t, booted)]
            if slow:
                msgs = [self._heartbeat(), *self._status(t, booted), *msgs]
            if home and booted:
                msgs.append(self._home())
        return [m for m in msgs if m is not None]

    def _gcs_failsafe(self, t: float):
        """ArduPilot's GCS failsafe (Rover ``failsafe_gcs_check``); a STATUSTEXT or None."""
        p = self.params
        # FS_GCS_TIMEOUT, but never under the drivers' liveness floor of wall time: at a HIL
        # time factor of 0.02 its 5 s are 0.1 s, less than a busy machine stalls a thread
        timeout = max(p["FS_GCS_TIMEOUT"], LIVENESS_WALL_S / self.clock.factor)
        lost = (p["FS_GCS_ENABLE"] >= 1 and self.armed and self.last_gcs_hb is not None
                and t - self.last_gcs_hb > timeout)
        if lost and not self.failsafe:
            self.failsafe = True
            action = int(p["FS_ACTION"])
            if action == 2:
                self._set_mode(t, HOLD)
            elif action == 1:
                self._set_mode(t, RTL)
            return self.conn.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Failsafe. Short event on: GCS")
        if not lost and self.failsafe:
            self.failsafe = False
            return self.conn.mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING, b"Failsafe. Short event off: GCS")
        return None

    def _heartbeat(self):
        kind = mavlink.MAV_TYPE_SURFACE_BOAT if self.robot.kind == "boat" else mavlink.MAV_TYPE_GROUND_ROVER
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.mode == MANUAL:
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        elif self.mode in (GUIDED, RTL):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = (mavlink.MAV_STATE_CRITICAL if self.failsafe else  # as Rover: STANDBY in HOLD, armed or not
                  mavlink.MAV_STATE_STANDBY if self.mode == HOLD else mavlink.MAV_STATE_ACTIVE)
        return self.conn.mav.heartbeat_encode(kind, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.mode, status)

    def _position(self, t: float, booted: bool):
        x, y, heading, _fix, speed = self.robot.estimate(t)
        lat, lon = enu_to_latlon([[x, y]], self.origin)[0]
        if not booted:  # ArduPilot before its EKF has a position
            lat = lon = 0.0
        hdg = int(round(math.degrees(math.pi / 2 - heading) * 100)) % 36000
        vx = speed * math.sin(heading) * 100  # north, cm/s
        vy = speed * math.cos(heading) * 100  # east
        return self.conn.mav.global_position_int_encode(int(t * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)),
                                                        int(round(lon * 1e7)), 0, 0, int(vx), int(vy), 0, hdg)

    def _home(self):
        lat, lon = enu_to_latlon([list(self._home_estimate(self.clock()))], self.origin)[0]
        return self.conn.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0.0, 0.0, 0.0,
                                                  [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)

    def _status(self, t: float, booted: bool):
        b = self.robot.battery.state()
        x, y, fix = self.robot.gps_reading(t)
        fix = fix and booted
        lat, lon = enu_to_latlon([[x, y]], self.origin)[0] if fix else (0.0, 0.0)
        current_ca = int(round(b.power_w / max(b.voltage_v, 1e-3) * 100)) if b.voltage_v > 0 else -1
        remaining = int(round(100 * b.soc))
        cells = self.robot.cfg.battery.cells_series or 4
        per_cell_mv = int(round(1000 * b.voltage_v / cells))
        volts = [per_cell_mv] * cells + [65535] * (10 - cells)
        sensors = mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        healthy = sensors if booted else mavlink.MAV_SYS_STATUS_SENSOR_GPS
        ekf = EKF_READY if booted else mavlink.EKF_UNINITIALIZED
        return [
            self.conn.mav.sys_status_encode(sensors, sensors, healthy, 200, int(round(1000 * b.voltage_v)),
                                            current_ca, remaining, 0, 0, 0, 0, 0, 0),
            self.conn.mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION,
                                                32767, volts, current_ca, int(b.energy_used_wh * 36), -1, remaining),
            self.conn.mav.gps_raw_int_encode(int(t * 1e6), 3 if fix else 1, int(round(lat * 1e7)),
                                             int(round(lon * 1e7)), 0, 100, 100, 0, 0, 10 if fix else 0),
            self.conn.mav.ekf_status_report_encode(ekf, 0.1, 0.1, 0.1, 0.1, 0.0),
        ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.link.close()

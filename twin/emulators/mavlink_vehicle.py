"""An ArduPilot-Rover-like vehicle on MAVLink 2 over UDP loopback (pymavlink).

Vehicle side (system 1, component 1, MAV_TYPE_SURFACE_BOAT or MAV_TYPE_GROUND_ROVER,
MAV_AUTOPILOT_ARDUPILOTMEGA). We bind ``udpin:127.0.0.1:PORT`` and answer whoever talks to
us. Sent, on the emulator's simulated clock: HEARTBEAT 1 Hz (base_mode armed flag,
custom_mode = Rover mode number), GLOBAL_POSITION_INT 4 Hz (the autopilot's estimate:
truth + GPS error; hdg in cdeg clockwise from north; vx/vy cm/s), GPS_RAW_INT,
SYS_STATUS and BATTERY_STATUS 1 Hz, COMMAND_ACK for every COMMAND_LONG.

Honoured: SET_MODE and MAV_CMD_DO_SET_MODE (custom modes: HOLD 4, GUIDED 15, RTL 11...),
MAV_CMD_COMPONENT_ARM_DISARM, SET_POSITION_TARGET_GLOBAL_INT (GUIDED and armed only: the
vehicle heads straight for it), MAV_CMD_NAV_RETURN_TO_LAUNCH. HOLD stops the vehicle.
GCS failsafe (ArduPilot FS_GCS_ENABLE): no GCS HEARTBEAT for ``gcs_timeout_s`` while
GUIDED -> HOLD. Signing: with ``signing_key`` every message is signed and unsigned ones
are dropped. Faults: ``silence()`` stops everything we send (a dead radio or autopilot),
``resume()`` starts again.
"""

from __future__ import annotations

import math
import threading

from hardware.mavlink_link import ROVER_MODES, MavlinkLink, connect, mavlink
from twin.scenario.geo import enu_to_latlon

HOLD, GUIDED, RTL = ROVER_MODES["HOLD"], ROVER_MODES["GUIDED"], ROVER_MODES["RTL"]


class MavlinkVehicleEmulator:
    def __init__(self, world, robot, origin_deg, port: int = 0, signing_key: bytes | None = None,
                 system_id: int = 1, gcs_timeout_s: float = 5.0, position_hz: float = 4.0) -> None:
        import socket

        self.world, self.robot, self.origin = world, robot, origin_deg
        self.clock = world.clock
        if port == 0:  # pick a free loopback port
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
            s.close()
        self.port = port
        self.endpoint = f"127.0.0.1:{port}"
        self.system_id = system_id
        self.gcs_timeout_s = gcs_timeout_s
        self.position_hz = position_hz
        self.mode = HOLD
        self.armed = False
        self.last_gcs_hb: float | None = None
        self.silent = False
        self.received: dict[str, int] = {}
        self.targets: list[tuple[float, float]] = []
        self.home = tuple(robot.true_xy(0.0))
        self.conn = connect(f"udpin:127.0.0.1:{port}", source_system=system_id, source_component=1,
                            signing_key=signing_key, link_id=1)
        self.link = MavlinkLink(self.conn, self._on_message, name="emu-vehicle")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._telemetry_loop, name="emu-vehicle-tx", daemon=True)
        self._thread.start()

    # -- faults ------------------------------------------------------------------------------
    def silence(self) -> None:
        self.silent = True

    def resume(self) -> None:
        self.silent = False

    # -- inbound ---------------------------------------------------------------------------------
    def _on_message(self, msg) -> None:
        kind = msg.get_type()
        self.received[kind] = self.received.get(kind, 0) + 1
        t = self.clock()
        with self.world.lock:
            if kind == "HEARTBEAT":
                self.last_gcs_hb = t
            elif kind == "SET_MODE":
                self._set_mode(t, msg.custom_mode)
            elif kind == "COMMAND_LONG":
                self._command(t, msg)
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                if self.mode == GUIDED and self.armed:
                    x, y = self._enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
                    self.targets.append((x, y))
                    self.robot.drive_to(t, x, y)

    def _enu(self, lat: float, lon: float) -> tuple[float, float]:
        from twin.scenario.geo import latlon_to_enu

        x, y = latlon_to_enu([[lat, lon]], self.origin)[0]
        return float(x), float(y)

    def _set_mode(self, t: float, mode: int) -> bool:
        if mode not in ROVER_MODES.values():
            return False
        self.mode = int(mode)
        if self.mode in (HOLD,):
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
                result = mavlink.MAV_RESULT_DENIED
        elif cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self.armed = msg.param1 >= 0.5
            if not self.armed:
                self.robot.hold(t)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(t, RTL)
        else:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send(self.conn.mav.command_ack_encode(cmd, result))

    # -- outbound --------------------------------------------------------------------------------
    def _send(self, msg) -> None:
        if not self.silent and (getattr(self.conn, "clients", None) or getattr(self.conn, "last_address", None)):
            self.link.send(msg)

    def _telemetry_loop(self) -> None:
        """Periodic messages, paced on the wall clock at simulated rates (they flow while
        the world's clock stands before the mission): ``position_hz`` position, 1 Hz slow set."""
        from .world import Pacer

        pace = Pacer(self.clock, 1.0 / self.position_hz)
        every = max(1, round(self.position_hz))
        k = 0
        while pace.wait(self._stop):
            t = self.clock()
            try:
                msgs = self._due(t, k % every == 0)
            except Exception as exc:  # noqa: BLE001 - an emulator bug must not look like a dead link
                import sys

                print(f"vehicle emulator: {type(exc).__name__}: {exc}", file=sys.stderr)
                continue
            finally:
                k += 1
            for m in msgs:
                self._send(m)

    def _due(self, t: float, slow: bool) -> list:
        with self.world.lock:
            self.robot.tick(t)
            if (self.mode == GUIDED and self.last_gcs_hb is not None
                    and t - self.last_gcs_hb > self.gcs_timeout_s):
                self._set_mode(t, HOLD)  # GCS failsafe
            msgs = [self._position(t)]
            if slow:
                msgs = [self._heartbeat(), *self._status(t), *msgs]
        return msgs

    def _heartbeat(self):
        kind = mavlink.MAV_TYPE_SURFACE_BOAT if self.robot.kind == "boat" else mavlink.MAV_TYPE_GROUND_ROVER
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return self.conn.mav.heartbeat_encode(kind, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.mode,
                                              mavlink.MAV_STATE_ACTIVE)

    def _position(self, t: float):
        x, y, heading, _fix, speed = self.robot.estimate(t)
        lat, lon = enu_to_latlon([[x, y]], self.origin)[0]
        hdg = int(round(math.degrees(math.pi / 2 - heading) * 100)) % 36000
        vx = speed * math.sin(heading) * 100  # north, cm/s
        vy = speed * math.cos(heading) * 100  # east
        return self.conn.mav.global_position_int_encode(int(t * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)),
                                                        int(round(lon * 1e7)), 0, 0, int(vx), int(vy), 0, hdg)

    def _status(self, t: float):
        b = self.robot.battery.state()
        x, y, fix = self.robot.gps_reading(t)
        lat, lon = enu_to_latlon([[x, y]], self.origin)[0]
        current_ca = int(round(b.power_w / max(b.voltage_v, 1e-3) * 100)) if b.voltage_v > 0 else -1
        remaining = int(round(100 * b.soc))
        cells = self.robot.cfg.battery.cells_series or 4
        per_cell_mv = int(round(1000 * b.voltage_v / cells))
        volts = [per_cell_mv] * cells + [65535] * (10 - cells)
        sensors = mavlink.MAV_SYS_STATUS_SENSOR_GPS
        return [
            self.conn.mav.sys_status_encode(sensors, sensors, sensors, 200, int(round(1000 * b.voltage_v)),
                                            current_ca, remaining, 0, 0, 0, 0, 0, 0),
            self.conn.mav.battery_status_encode(0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LION,
                                                32767, volts, current_ca, int(b.energy_used_wh * 36), -1, remaining),
            self.conn.mav.gps_raw_int_encode(int(t * 1e6), 3 if fix else 1, int(round(lat * 1e7)),
                                             int(round(lon * 1e7)), 0, 100, 100, 0, 0, 10 if fix else 0),
        ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.link.close()

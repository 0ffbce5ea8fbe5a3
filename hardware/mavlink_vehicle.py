"""The vehicle over MAVLink 2 (pymavlink): an ArduPilot Rover, boat frame or any rover.

GCS side of the link, as ArduPilot Rover 4.x behaves on the wire (checked against its
SITL by ``tests/test_vehicle_conformance.py``). We send HEARTBEAT (MAV_TYPE_GCS) every
``heartbeat_period_s`` from system ``gcs_system_id`` (255: ArduPilot's MAV_GCS_SYSID, the
only system whose heartbeats its GCS failsafe counts) and watch the vehicle's HEARTBEAT.

Bring-up (``wait_ready``): a HEARTBEAT; MAV_CMD_SET_MESSAGE_INTERVAL for the messages we
use (``MESSAGE_RATES_HZ``); the rig's ``autopilot_params`` (failsafes) read with
PARAM_REQUEST_READ and set with PARAM_SET when ``apply_params`` (else a warning per
difference), and MAV_GCS_SYSID compared with our id; then a real position: GPS_RAW_INT
fix type >= 3, EKF_STATUS_REPORT with an absolute horizontal position, HOME_POSITION, a
GLOBAL_POSITION_INT off (0, 0) and, where SYS_STATUS reports it, the pre-arm check bit.
A timeout says which of these is missing, with the autopilot's last STATUSTEXT (and,
signing on, whether its messages arrive unsigned).

Every command is a COMMAND_LONG resent until its COMMAND_ACK; the result is checked.
``goto`` puts the vehicle in GUIDED (MAV_CMD_DO_SET_MODE, custom mode 15), arms it (MAV_CMD_COMPONENT_ARM_DISARM), streams SET_POSITION_TARGET_GLOBAL_INT
(MAV_FRAME_GLOBAL_INT, position-only type mask) and, once GUIDED has that target, sends
the scenario's speed (MAV_CMD_DO_CHANGE_SPEED: Rover refuses it before, and resets it to
WP_SPEED on every mode change); it has arrived when GLOBAL_POSITION_INT is within
``arrive_radius_m`` of the target at under 0.2 m/s, or has stayed within it for
``STATION_KEEPING_S`` (a boat keeps station around its target rather than stopping). A refused mode change or arming
fails the goto with ``VehicleRefused`` carrying the ack result and STATUSTEXT reasons:
the mission ends with that reason. The autopilot leaving GUIDED by itself (its failsafe)
or disarming ends the goto with a reason saying so. ``stop`` commands HOLD (custom mode
4); ``finish`` HOLD then disarm (end of mission). No vehicle HEARTBEAT for
``link_timeout_s``: the link is lost, a running ``goto`` ends with reason "link lost"
and HOLD is commanded; ArduPilot's own GCS failsafe (FS_GCS_ENABLE 1, FS_ACTION 2: Hold,
after FS_GCS_TIMEOUT without our heartbeat) holds the vehicle meanwhile, which is why
bring-up sets or checks it. Packets with a wrong signature are ignored, logged and counted.

Every STATUSTEXT of severity WARNING or worse goes to the log; the last ones, the
parameters found and set, the refusals, the end state and the signing rejections are in
``autopilot_summary()`` (the run summary's ``robots.NAME.autopilot``).

Every goto is checked against the geofence before anything is sent: the scenario's
``twin.physics.navigation.WaterMap`` (the water less the shore clearance), which also
routes around islands; the autopilot is sent one straight leg at a time. Positions:
local ENU metres about the scenario's origin (``twin.scenario.geo``); heading:
GLOBAL_POSITION_INT.hdg (centidegrees clockwise from north) turned into radians
counter-clockwise from east.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import simpy

from twin.devices import GotoResult, Pose
from twin.scenario.geo import enu_to_latlon, latlon_to_enu

from .bridge import CALL_WALL_S, LIVENESS_WALL_S, Bridge
from .errors import VehicleRefused
from .mavlink_link import ROVER_MODES, MavlinkLink, connect, mavlink
from .rig import VehicleRig

POSITION_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
# what we read, and how often we ask for it (Hz, autopilot time)
MESSAGE_RATES_HZ = {
    "GLOBAL_POSITION_INT": 4.0, "GPS_RAW_INT": 1.0, "SYS_STATUS": 1.0, "BATTERY_STATUS": 1.0,
    "EKF_STATUS_REPORT": 1.0, "HOME_POSITION": 0.5,
}
GCS_SYSID_PARAMS = ("MAV_GCS_SYSID", "SYSID_MYGCS")  # ArduPilot 4.7+, before
EKF_BAD = mavlink.EKF_UNINITIALIZED | mavlink.EKF_GPS_GLITCHING
STATUSTEXT_KEPT = 20
STATION_KEEPING_S = 5.0  # inside the arrival radius this long counts as arrived, however it drifts


def hdg_cdeg_to_heading_rad(hdg_cdeg: int) -> float | None:
    """GLOBAL_POSITION_INT.hdg (cdeg clockwise from north, 65535 unknown) -> rad CCW from east."""
    if hdg_cdeg is None or hdg_cdeg == 65535:
        return None
    return math.remainder(math.pi / 2 - math.radians(hdg_cdeg / 100.0), 2 * math.pi)


def result_name(result: int | None) -> str:
    if result is None:
        return "no COMMAND_ACK"
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.replace("MAV_RESULT_", "") if entry else str(result)


def mode_name(mode: int | None) -> str:
    return {v: k for k, v in ROVER_MODES.items()}.get(mode, str(mode))


class MavlinkVehicle:
    """``twin.devices.Vehicle`` on a MAVLink autopilot. Also the message hub for
    ``hardware.battery.MavlinkBattery`` and ``hardware.gps.VehicleGps`` (listeners)."""

    def __init__(self, bridge: Bridge, cfg: VehicleRig, origin_deg: tuple[float, float], *, geofence=None,
                 speed_mps: float = 1.0, signing_key: bytes | None = None,
                 report: Callable[[str, str], None] | None = None, name: str = "vehicle") -> None:
        self.bridge, self.env, self.cfg = bridge, bridge.env, cfg
        self.origin = origin_deg
        self.geofence = geofence  # shapely geometry of allowed targets, or None
        self.speed_mps = speed_mps
        self.name = name
        self.report = report or (lambda level, text: None)
        self.listeners: list[Callable[[Any], None]] = []
        self._pose: Pose | None = None
        self.ground_speed_mps = 0.0
        self._pos_event = self.env.event()
        self._last_hb_s: float | None = None
        self.link_up = False
        self.armed = False
        self.mode: int | None = None
        self.system_status: int | None = None
        self.heartbeats_seen = 0
        self.gps_fix_type = 0
        self.ekf_flags: int | None = None
        self.home: tuple[float, float] | None = None  # lat, lon
        self.prearm_ok: bool | None = None  # SYS_STATUS pre-arm check bit (None: not reported)
        self.params: dict[str, float] = {}
        self._param_types: dict[str, int] = {}
        self.param_report: dict[str, dict] = {}
        self.statustexts: list[tuple[float, int, str]] = []
        self.refusals: list[str] = []
        self.end_state: dict | None = None
        self.not_ready_reason = ""
        self._acks: dict[int, int] = {}
        self._ack_count: dict[int, int] = {}
        self._speed_sent_for_mode = False  # DO_CHANGE_SPEED accepted since the last switch to GUIDED
        self._mode_sent: int | None = None  # what the last DO_SET_MODE / ARM_DISARM asked for
        self._arm_sent: bool | None = None
        self._goto_token = 0  # bumped by stop() and by link loss: the running goto ends
        self._goto_end_reason = ""
        if signing_key is not None and len(signing_key) != 32:
            raise ValueError(f"{name}: the signing key is {len(signing_key)} bytes; MAVLink 2 needs 32")
        self.signed = signing_key is not None
        self.conn = connect(cfg.connection, baud=cfg.baud, source_system=cfg.gcs_system_id,
                            source_component=cfg.gcs_component_id, signing_key=signing_key,
                            bind=cfg.bind_address or "127.0.0.1:0")
        self.link = MavlinkLink(self.conn, on_message=lambda m: bridge.post(self._on_message, m),
                                heartbeat=self._gcs_heartbeat,
                                heartbeat_wall_s=cfg.heartbeat_period_s * bridge.factor, name=f"{name}-mav")
        bridge.on_close(self.link.close)
        self.env.process(self._watchdog())

    # -- inbound (runs in the SimPy loop via the bridge) -------------------------------
    def _gcs_heartbeat(self):
        return self.conn.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                              mavlink.MAV_STATE_ACTIVE)

    def _on_message(self, msg) -> None:
        if msg.get_srcSystem() != self.cfg.system_id:
            return
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.get_srcComponent() != self.cfg.component_id:
                return
            self._last_hb_s = self.env.now
            self.heartbeats_seen += 1
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if msg.custom_mode != self.mode and msg.custom_mode != ROVER_MODES["GUIDED"]:
                self._speed_sent_for_mode = False
            self.mode = msg.custom_mode
            self.system_status = msg.system_status
            if not self.link_up:
                self.link_up = True
                if self.heartbeats_seen > 1:
                    self.report("info", f"{self.name}: vehicle link back")
        elif kind == "GLOBAL_POSITION_INT":
            if msg.lat == 0 and msg.lon == 0:  # ArduPilot before its EKF has a position
                return
            x, y = latlon_to_enu([[msg.lat * 1e-7, msg.lon * 1e-7]], self.origin)[0]
            heading = hdg_cdeg_to_heading_rad(msg.hdg)
            if heading is None:
                heading = self._pose.heading_rad if self._pose else 0.0
            self._pose = Pose(float(x), float(y), heading, float(self.env.now), True)
            self.ground_speed_mps = math.hypot(msg.vx, msg.vy) / 100.0
            ev, self._pos_event = self._pos_event, self.env.event()
            ev.succeed(self._pose)
        elif kind == "GPS_RAW_INT":
            self.gps_fix_type = msg.fix_type
        elif kind == "EKF_STATUS_REPORT":
            self.ekf_flags = msg.flags
        elif kind == "SYS_STATUS":
            prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
            self.prearm_ok = (None if not msg.onboard_control_sensors_present & prearm
                              else bool(msg.onboard_control_sensors_health & prearm))
        elif kind == "HOME_POSITION":
            self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7)
        elif kind == "PARAM_VALUE":
            pid = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
            self.params[pid] = float(msg.param_value)
            self._param_types[pid] = msg.param_type
        elif kind == "STATUSTEXT":
            text = msg.text.rstrip("\x00").strip()
            self.statustexts.append((float(self.env.now), int(msg.severity), text))
            del self.statustexts[:-200]
            if msg.severity <= mavlink.MAV_SEVERITY_WARNING:
                self.report("warn", f"{self.name}: autopilot says: {text}")
        elif kind == "COMMAND_ACK":
            self._acks[msg.command] = msg.result
            self._ack_count[msg.command] = self._ack_count.get(msg.command, 0) + 1
            if msg.result == mavlink.MAV_RESULT_ACCEPTED:  # done (the link keeps order: later HEARTBEATs agree)
                if msg.command == mavlink.MAV_CMD_DO_SET_MODE and self._mode_sent is not None:
                    self.mode = self._mode_sent
                elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and self._arm_sent is not None:
                    self.armed = self._arm_sent
        for fn in self.listeners:
            fn(msg)

    def _watchdog(self):
        """Declare the link lost after ``link_timeout_s`` without a vehicle HEARTBEAT."""
        period = min(0.5, self.cfg.link_timeout_s / 4)
        forged = 0
        while True:
            yield self.env.timeout(period)
            rej = self.link.rejected()["forged"]
            if rej > forged:
                self.report("warn", f"{self.name}: {rej - forged} MAVLink packet(s) with a wrong signature ignored "
                                    f"({rej} so far)")
                forged = rej
            if not self.link_up or self._last_hb_s is None:
                continue
            if self.env.now - self._last_hb_s > self.bridge.timeout_s(self.cfg.link_timeout_s, LIVENESS_WALL_S):
                self.link_up = False
                self.report("warn", f"{self.name}: no vehicle heartbeat for {self.cfg.link_timeout_s:g} s: "
                                    f"link lost, commanding {self.cfg.hold_mode}")
                self._end_goto("link lost")
                self._send_mode(self.cfg.hold_mode)

    # -- outbound ------------------------------------------------------------------------
    def _send_long(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.link.send(self.conn.mav.command_long_encode(self.cfg.system_id, self.cfg.component_id, command, 0, *p))

    def _send_mode(self, mode_name_: str) -> None:
        mode = ROVER_MODES[mode_name_]
        self._mode_sent = mode
        self._send_long(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def _send_target(self, lat: float, lon: float) -> None:
        t_ms = int(self.env.now * 1000) & 0xFFFFFFFF
        self.link.send(self.conn.mav.set_position_target_global_int_encode(
            t_ms, self.cfg.system_id, self.cfg.component_id, mavlink.MAV_FRAME_GLOBAL_INT, POSITION_ONLY,
            int(round(lat * 1e7)), int(round(lon * 1e7)), 0.0, 0, 0, 0, 0, 0, 0, 0, 0))

    def _timeouts(self) -> tuple[float, float]:
        """(answer wait, resend period) in env s; round trips do not shrink with the time factor."""
        return self.bridge.timeout_s(self.cfg.command_timeout_s, CALL_WALL_S), self.bridge.timeout_s(0.5, 0.05)

    def command(self, command: int, *params: float, send: Callable[[], None] | None = None) -> simpy.Event:
        """Event: a COMMAND_LONG resent until its COMMAND_ACK; value: the MAV_RESULT, or
        None without an answer within ``command_timeout_s``."""
        return self.env.process(self._command(command, params, send))

    def _command(self, command: int, params, send):
        seen = self._ack_count.get(command, 0)
        wait, every = self._timeouts()
        ok = yield self.env.process(self._wait_until(lambda: self._ack_count.get(command, 0) > seen, wait,
                                                     send or (lambda: self._send_long(command, *params)), every))
        return self._acks.get(command) if ok else None

    def _reasons_since(self, t_s: float) -> str:
        texts = [text for t, sev, text in self.statustexts if t >= t_s and sev <= mavlink.MAV_SEVERITY_WARNING]
        return "; ".join(dict.fromkeys(texts))

    def _refused(self, what: str, result: int | None, t0: float):
        """Process: wait a moment for the STATUSTEXTs that explain a refusal, then raise."""
        yield self.env.timeout(self.bridge.timeout_s(0.3, 0.2))
        reasons = self._reasons_since(t0)
        text = f"{what} refused by the autopilot ({result_name(result)})" + (f": {reasons}" if reasons else "")
        self.refusals.append(text)
        self.report("error", f"{self.name}: {text}")
        raise VehicleRefused(text)

    def _end_goto(self, reason: str) -> None:
        self._goto_token += 1
        self._goto_end_reason = reason
        ev, self._pos_event = self._pos_event, self.env.event()
        ev.succeed(None)  # wake the running goto

    def _wait_until(self, pred: Callable[[], bool], timeout_s: float, resend: Callable[[], None], every_s: float):
        """Process: resend every ``every_s`` until ``pred()`` (checked at every bridge drain);
        value: pred() at the end."""
        t_end = self.env.now + timeout_s
        next_send = self.env.now
        while not pred() and self.env.now < t_end:
            if self.env.now >= next_send:
                resend()
                next_send = self.env.now + every_s
            yield self.env.timeout(min(self.bridge.poll_s, every_s, max(t_end - self.env.now, 1e-6)))
        return pred()

    # -- bring-up ----------------------------------------------------------------------
    def missing(self) -> list[str]:
        """What a real position still lacks (empty: ready)."""
        out = []
        if not self.link_up:
            out.append("a vehicle HEARTBEAT")
        if self.gps_fix_type < 3:
            out.append(f"a 3D GPS fix (GPS_RAW_INT fix_type {self.gps_fix_type})")
        if self.ekf_flags is None:
            out.append("EKF_STATUS_REPORT")
        elif self.ekf_flags & EKF_BAD or not self.ekf_flags & mavlink.EKF_POS_HORIZ_ABS:
            out.append(f"an EKF position (EKF_STATUS_REPORT flags 0x{self.ekf_flags:x})")
        if self.home is None:
            out.append("HOME_POSITION")
        if self._pose is None:
            out.append("a GLOBAL_POSITION_INT off (0, 0)")
        if self.prearm_ok is False:
            reasons = [t for _, _, t in self.statustexts[-10:] if t.startswith("PreArm")]
            out.append("the autopilot's pre-arm checks (SYS_STATUS)" + (f": {reasons[-1]}" if reasons else ""))
        return out

    def wait_ready(self, timeout_s: float | None = None) -> simpy.Event:
        """Event: True once the vehicle has a real position (see the module docstring);
        False on timeout, with ``not_ready_reason`` saying what was missing."""
        return self.env.process(self._bring_up(self.cfg.ready_timeout_s if timeout_s is None else timeout_s))

    def _bring_up(self, timeout_s: float):
        t_end = self.env.now + self.bridge.timeout_s(timeout_s, LIVENESS_WALL_S)
        ok = yield self.env.process(self._wait_until(lambda: self.link_up, t_end - self.env.now, lambda: None, 0.05))
        if not ok:
            self.not_ready_reason = f"no vehicle HEARTBEAT within {timeout_s:g} s{self._signing_hint()}"
            return False
        for msg_name, hz in MESSAGE_RATES_HZ.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{msg_name}")
            res = yield self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)
            if res != mavlink.MAV_RESULT_ACCEPTED:
                self.report("warn", f"{self.name}: message interval for {msg_name} not set ({result_name(res)})")
        yield self.env.process(self._check_params())
        ok = yield self.env.process(self._wait_until(lambda: not self.missing(), max(t_end - self.env.now, 0.0),
                                                     lambda: None, 0.05))
        if not ok:
            last = [text for _, sev, text in self.statustexts[-3:]]
            self.not_ready_reason = (f"no real position within {timeout_s:g} s: waiting for "
                                     f"{', '.join(self.missing())}"
                                     + (f" (autopilot: {'; '.join(last)})" if last else "") + self._signing_hint())
        return ok

    def _signing_hint(self) -> str:
        if not self.signed:
            return ""
        rej = self.link.rejected()
        if rej["unsigned"]:
            return (f"; {rej['unsigned']} unsigned messages refused: the autopilot has no signing key "
                    f"(twin rig provision-signing RIG.yaml)")
        if rej["forged"]:
            return f"; {rej['forged']} messages with a wrong signature: the autopilot has another key"
        return ""

    def read_param(self, name: str) -> simpy.Event:
        """Event: PARAM_REQUEST_READ until PARAM_VALUE; value: the value or None."""
        return self.env.process(self._read_param(name))

    def _read_param(self, name: str):
        self.params.pop(name, None)
        wait, every = self._timeouts()
        ok = yield self.env.process(self._wait_until(
            lambda: name in self.params, wait,
            lambda: self.link.send(self.conn.mav.param_request_read_encode(
                self.cfg.system_id, self.cfg.component_id, name.encode(), -1)), every))
        return self.params[name] if ok else None

    def set_param(self, name: str, value: float) -> simpy.Event:
        """Event: PARAM_SET until PARAM_VALUE echoes ``value``; value: True if it did."""
        return self.env.process(self._set_param(name, value))

    def _set_param(self, name: str, value: float):
        ptype = self._param_types.get(name, mavlink.MAV_PARAM_TYPE_REAL32)
        self.params.pop(name, None)
        wait, every = self._timeouts()
        ok = yield self.env.process(self._wait_until(
            lambda: name in self.params and abs(self.params[name] - value) < 1e-4, wait,
            lambda: self.link.send(self.conn.mav.param_set_encode(
                self.cfg.system_id, self.cfg.component_id, name.encode(), float(value), ptype)), every))
        return ok

    def _check_params(self):
        """Read MAV_GCS_SYSID and the rig's ``autopilot_params``; set them (``apply_params``)
        or warn about each difference. The outcome is in ``param_report``."""
        cfg = self.cfg
        for pname in GCS_SYSID_PARAMS:
            have = yield self.read_param(pname)
            if have is not None:
                self.param_report[pname] = {"value": have, "wanted": cfg.gcs_system_id}
                if int(have) != cfg.gcs_system_id:
                    self.report("warn", f"{self.name}: the autopilot's GCS failsafe counts heartbeats from system "
                                        f"{int(have)} only ({pname}); we are {cfg.gcs_system_id}: its link-loss "
                                        f"failsafe will not see us (set gcs_system_id or {pname})")
                break
        for pname, want in cfg.autopilot_params.items():
            have = yield self.read_param(pname)
            entry = {"value": have, "wanted": want}
            self.param_report[pname] = entry
            if have is None:
                self.report("warn", f"{self.name}: autopilot parameter {pname} not found (no PARAM_VALUE)")
            elif abs(have - want) > 1e-4:
                if cfg.apply_params:
                    ok = yield self.set_param(pname, want)
                    entry["value"], entry["set_from"] = (want if ok else have), have
                    self.report("info" if ok else "warn",
                                f"{self.name}: autopilot {pname} {have:g} -> {want:g}" if ok else
                                f"{self.name}: autopilot {pname} could not be set to {want:g} (still {have:g})")
                else:
                    self.report("warn", f"{self.name}: autopilot {pname} is {have:g}, the rig wants {want:g} "
                                        f"(apply_params: false: left as it is)")

    # -- the device interface ----------------------------------------------------------
    def pose(self) -> Pose:
        if self._pose is None:
            return Pose(math.nan, math.nan, 0.0, float(self.env.now), False)
        return self._pose

    def goto(self, x_m: float, y_m: float) -> simpy.Event:
        return self.env.process(self._goto(float(x_m), float(y_m)))

    def _guided_armed(self):
        """Process: GUIDED and armed; value: "" or why not (link, timeout).
        Raises ``VehicleRefused`` when the autopilot says no."""
        guided = ROVER_MODES["GUIDED"]
        if self.mode != guided:
            t0 = self.env.now
            res = yield self.command(mavlink.MAV_CMD_DO_SET_MODE, send=lambda: self._send_mode("GUIDED"))
            if res is None:
                return "link lost" if not self.link_up else "timeout: no COMMAND_ACK for GUIDED"
            if res != mavlink.MAV_RESULT_ACCEPTED:
                yield self.env.process(self._refused("mode GUIDED", res, t0))
            self._speed_sent_for_mode = False
        if not self.armed:
            t0 = self.env.now
            res = yield self.env.process(self._arm(True))
            if res is None:
                return "link lost" if not self.link_up else "timeout: no COMMAND_ACK for arming"
            if res != mavlink.MAV_RESULT_ACCEPTED:
                yield self.env.process(self._refused("arming", res, t0))
        return ""

    def _arm(self, arm: bool):
        """Process: MAV_CMD_COMPONENT_ARM_DISARM; value: the MAV_RESULT (None: no ack)."""
        self._arm_sent = arm
        res = yield self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1 if arm else 0)
        return res

    def _send_speed(self):
        """Process: MAV_CMD_DO_CHANGE_SPEED (ground speed) with the scenario's speed; a
        refusal is a warning (the autopilot then drives at its WP_SPEED)."""
        res = yield self.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, self.speed_mps, -1)
        if res != mavlink.MAV_RESULT_ACCEPTED:  # asked once per mode change; said so
            self.report("warn", f"{self.name}: speed {self.speed_mps:g} m/s not set ({result_name(res)}): "
                                f"the autopilot drives at its WP_SPEED")

    def _goto(self, x: float, y: float):
        fence = self.geofence
        if fence is not None and not fence.contains((x, y)):
            self.report("warn", f"{self.name}: goto ({x:.1f}, {y:.1f}) refused: outside geofence")
            return GotoResult(False, "outside geofence")
        if not self.link_up:
            return GotoResult(False, "link lost")
        token = self._goto_token
        cfg = self.cfg
        why = yield self.env.process(self._guided_armed())
        if why:
            return GotoResult(False, why)
        if token != self._goto_token:
            return GotoResult(False, self._goto_end_reason)
        start = self.pose()
        legs = [(x, y)]
        if fence is not None and hasattr(fence, "route") and start.fix:
            from twin.physics.navigation import Unreachable

            try:  # the autopilot drives straight lines: route around islands here
                legs = [tuple(p) for p in fence.route((start.x_m, start.y_m), (x, y), snap_goal=True)[1:]] or legs
            except Unreachable as exc:
                return GotoResult(False, f"unreachable: {exc}")
        guided = ROVER_MODES["GUIDED"]
        driven, last = 0.0, start
        for lx, ly in legs:
            lat, lon = enu_to_latlon([[lx, ly]], self.origin)[0]
            p0 = self.pose()
            dist0 = math.hypot(lx - p0.x_m, ly - p0.y_m) if p0.fix else 0.0
            deadline = self.env.now + cfg.goto_timeout_factor * dist0 / max(self.speed_mps, 0.1) + 60.0
            next_send = self.env.now
            t_leg, t_inside = self.env.now, None
            while True:
                if token != self._goto_token:
                    return GotoResult(False, self._goto_end_reason, driven)
                if self.mode != guided or not self.armed:
                    why = (f"the autopilot switched to {mode_name(self.mode)}" if self.mode != guided
                           else "the autopilot disarmed")
                    reasons = self._reasons_since(t_leg)
                    why += f" ({reasons})" if reasons else ""
                    self.report("warn", f"{self.name}: goto ({x:.1f}, {y:.1f}) ended: {why}")
                    return GotoResult(False, why, driven)
                p = self.pose()
                if p.fix and last.fix:
                    driven += math.hypot(p.x_m - last.x_m, p.y_m - last.y_m)
                last = p
                off = math.hypot(lx - p.x_m, ly - p.y_m) if p.fix else math.inf
                if off > cfg.arrive_radius_m:
                    t_inside = None
                elif t_inside is None:
                    t_inside = self.env.now
                if t_inside is not None and (self.ground_speed_mps <= 0.2
                                             or self.env.now - t_inside >= STATION_KEEPING_S):
                    break
                if self.env.now >= deadline:
                    self.report("warn", f"{self.name}: goto ({x:.1f}, {y:.1f}) timed out")
                    self._send_mode(cfg.hold_mode)
                    return GotoResult(False, "timeout", driven)
                if self.env.now >= next_send:
                    self._send_target(lat, lon)
                    next_send = self.env.now + cfg.goto_resend_s
                    if not self._speed_sent_for_mode:  # Rover takes it once GUIDED has a target
                        self._speed_sent_for_mode = True  # (asked; the answer is checked beside the drive)
                        self.env.process(self._send_speed())
                yield self._pos_event | self.env.timeout(min(cfg.goto_resend_s, 1.0))
        return GotoResult(True, "", driven)

    def stop(self) -> simpy.Event:
        """HOLD; the event succeeds (None) when the vehicle reports HOLD or after
        ``command_timeout_s`` (a stop never fails: the watchdog reports a dead link)."""
        self._end_goto("stopped")
        return self.env.process(self._hold())

    def _hold(self):
        hold = ROVER_MODES[self.cfg.hold_mode]
        wait, every = self._timeouts()
        ok = yield self.env.process(self._wait_until(lambda: self.mode == hold, wait,
                                                     lambda: self._send_mode(self.cfg.hold_mode), every))
        return ok

    def finish(self) -> simpy.Event:
        """End of mission: HOLD, then disarm. Event value: ``end_state`` ({mode, armed, ...})."""
        self._end_goto("mission over")

        def proc():
            t0 = self.env.now
            held = yield self.env.process(self._hold())
            res = None
            if held and self.armed:
                res = yield self.env.process(self._arm(False))
            seen, (wait, every) = self.heartbeats_seen, self._timeouts()  # what the vehicle itself says next
            yield self.env.process(self._wait_until(lambda: self.heartbeats_seen > seen, wait, lambda: None, every))
            self.end_state = {"mode": mode_name(self.mode), "armed": self.armed, "link_up": self.link_up}
            if res is not None and res != mavlink.MAV_RESULT_ACCEPTED:
                self.end_state["disarm"] = f"refused ({result_name(res)}): {self._reasons_since(t0)}"
            ok = held and not self.armed
            self.report("info" if ok else "error",
                        f"{self.name}: end of mission: {self.end_state['mode']}, "
                        f"{'armed' if self.armed else 'disarmed'}" + ("" if self.link_up else " (link lost)"))
            return self.end_state

        return self.env.process(proc())

    def return_to_launch(self) -> None:
        """Hand the vehicle to its autopilot's RTL (MAV_CMD_NAV_RETURN_TO_LAUNCH)."""
        self._send_long(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)

    def autopilot_summary(self) -> dict:
        """What the autopilot said and how it was left (for the run summary)."""
        return {
            "statustext": [f"{text}" for _, sev, text in self.statustexts if sev <= mavlink.MAV_SEVERITY_WARNING
                           ][-STATUSTEXT_KEPT:],
            "refusals": list(self.refusals),
            "params": self.param_report,
            "end": self.end_state,
            "signing": ({"signed": True, **self.link.rejected()} if self.signed else {"signed": False}),
        }

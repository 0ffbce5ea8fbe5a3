"""The vehicle over MAVLink 2 (pymavlink): an ArduPilot Rover, boat frame or any rover.

GCS side of the link. We send HEARTBEAT (MAV_TYPE_GCS) every ``heartbeat_period_s`` and
watch the vehicle's HEARTBEAT; ``goto`` puts the vehicle in GUIDED (MAV_CMD_DO_SET_MODE,
custom mode 15), arms it (MAV_CMD_COMPONENT_ARM_DISARM; either counts as done on its
COMMAND_ACK ACCEPTED or on a HEARTBEAT showing it) and streams
SET_POSITION_TARGET_GLOBAL_INT (MAV_FRAME_GLOBAL_INT, position-only type mask) until
GLOBAL_POSITION_INT is within ``arrive_radius_m`` of the target. ``stop`` commands HOLD
(custom mode 4). No vehicle HEARTBEAT for ``link_timeout_s``: the link is lost, a
running ``goto`` ends with reason "link lost" and HOLD is commanded (it lands if the
link comes back; ArduPilot's own GCS failsafe, FS_GCS_ENABLE, holds the vehicle meanwhile).

Every goto is checked against the geofence before anything is sent: the scenario's
``twin.physics.navigation.WaterMap`` (the water less the shore clearance), which also
routes around islands; the autopilot is sent one straight leg at a time, each ending when
GLOBAL_POSITION_INT is within ``arrive_radius_m`` and the ground speed (vx, vy) below
0.2 m/s. Positions: local ENU metres about the
scenario's origin (``twin.scenario.geo``); heading: GLOBAL_POSITION_INT.hdg (centidegrees
clockwise from north) turned into radians counter-clockwise from east.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import simpy

from twin.devices import GotoResult, Pose
from twin.scenario.geo import enu_to_latlon, latlon_to_enu

from .bridge import LIVENESS_WALL_S, Bridge
from .mavlink_link import ROVER_MODES, MavlinkLink, connect, mavlink
from .rig import VehicleRig

POSITION_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def hdg_cdeg_to_heading_rad(hdg_cdeg: int) -> float | None:
    """GLOBAL_POSITION_INT.hdg (cdeg clockwise from north, 65535 unknown) -> rad CCW from east."""
    if hdg_cdeg is None or hdg_cdeg == 65535:
        return None
    return math.remainder(math.pi / 2 - math.radians(hdg_cdeg / 100.0), 2 * math.pi)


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
        self.heartbeats_seen = 0
        self._acks: dict[int, int] = {}
        self._mode_sent: int | None = None
        self._goto_token = 0  # bumped by stop() and by link loss: the running goto ends
        self._goto_end_reason = ""
        self.conn = connect(cfg.connection, baud=cfg.baud, source_system=cfg.gcs_system_id,
                            source_component=cfg.gcs_component_id, signing_key=signing_key)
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
            if msg.type == mavlink.MAV_TYPE_GCS:
                return
            self._last_hb_s = self.env.now
            self.heartbeats_seen += 1
            self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = msg.custom_mode
            if not self.link_up:
                self.link_up = True
                if self.heartbeats_seen > 1:
                    self.report("info", f"{self.name}: vehicle link back")
        elif kind == "GLOBAL_POSITION_INT":
            x, y = latlon_to_enu([[msg.lat * 1e-7, msg.lon * 1e-7]], self.origin)[0]
            heading = hdg_cdeg_to_heading_rad(msg.hdg)
            if heading is None:
                heading = self._pose.heading_rad if self._pose else 0.0
            self._pose = Pose(float(x), float(y), heading, float(self.env.now), True)
            self.ground_speed_mps = math.hypot(msg.vx, msg.vy) / 100.0
            ev, self._pos_event = self._pos_event, self.env.event()
            ev.succeed(self._pose)
        elif kind == "COMMAND_ACK":
            self._acks[msg.command] = msg.result
            if msg.result == mavlink.MAV_RESULT_ACCEPTED:  # done; the next HEARTBEAT confirms it
                if msg.command == mavlink.MAV_CMD_DO_SET_MODE and self._mode_sent is not None:
                    self.mode = self._mode_sent
                elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = True
        for fn in self.listeners:
            fn(msg)

    def _watchdog(self):
        """Declare the link lost after ``link_timeout_s`` without a vehicle HEARTBEAT."""
        period = min(0.5, self.cfg.link_timeout_s / 4)
        while True:
            yield self.env.timeout(period)
            if not self.link_up or self._last_hb_s is None:
                continue
            if self.env.now - self._last_hb_s > self.bridge.timeout_s(self.cfg.link_timeout_s, LIVENESS_WALL_S):
                self.link_up = False
                self.report("warn", f"{self.name}: no vehicle heartbeat for {self.cfg.link_timeout_s:g} s: "
                                    f"link lost, commanding {self.cfg.hold_mode}")
                self._end_goto("link lost")
                self._send_mode(self.cfg.hold_mode)

    # -- outbound ------------------------------------------------------------------------
    def _send_mode(self, mode_name: str) -> None:
        mode = ROVER_MODES[mode_name]
        self._mode_sent = mode
        self.link.send(self.conn.mav.command_long_encode(
            self.cfg.system_id, self.cfg.component_id, mavlink.MAV_CMD_DO_SET_MODE, 0,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, 0, 0, 0, 0, 0))

    def _send_arm(self) -> None:
        self.link.send(self.conn.mav.command_long_encode(
            self.cfg.system_id, self.cfg.component_id, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
            1, 0, 0, 0, 0, 0, 0))

    def _send_target(self, lat: float, lon: float) -> None:
        t_ms = int(self.env.now * 1000) & 0xFFFFFFFF
        self.link.send(self.conn.mav.set_position_target_global_int_encode(
            t_ms, self.cfg.system_id, self.cfg.component_id, mavlink.MAV_FRAME_GLOBAL_INT, POSITION_ONLY,
            int(round(lat * 1e7)), int(round(lon * 1e7)), 0.0, 0, 0, 0, 0, 0, 0, 0, 0))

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

    # -- the device interface ----------------------------------------------------------
    def pose(self) -> Pose:
        if self._pose is None:
            return Pose(math.nan, math.nan, 0.0, float(self.env.now), False)
        return self._pose

    def wait_ready(self, timeout_s: float = 10.0) -> simpy.Event:
        """Event: True once a HEARTBEAT and a position came in (False on timeout)."""
        return self.env.process(self._wait_until(lambda: self.link_up and self._pose is not None, timeout_s,
                                                 lambda: None, 0.05))

    def goto(self, x_m: float, y_m: float) -> simpy.Event:
        return self.env.process(self._goto(float(x_m), float(y_m)))

    def _goto(self, x: float, y: float):
        fence = self.geofence
        if fence is not None and not fence.contains((x, y)):
            self.report("warn", f"{self.name}: goto ({x:.1f}, {y:.1f}) refused: outside geofence")
            return GotoResult(False, "outside geofence")
        if not self.link_up:
            return GotoResult(False, "link lost")
        token = self._goto_token
        cfg = self.cfg
        guided = ROVER_MODES["GUIDED"]
        wait = self.bridge.timeout_s(cfg.command_timeout_s, 0.5)  # round trips do not shrink with the time factor
        every = self.bridge.timeout_s(0.5, 0.05)
        ok = yield self.env.process(self._wait_until(lambda: self.mode == guided, wait,
                                                     lambda: self._send_mode("GUIDED"), every))
        if not ok:
            return GotoResult(False, "link lost" if not self.link_up else "timeout")
        ok = yield self.env.process(self._wait_until(lambda: self.armed, wait, self._send_arm, every))
        if not ok:
            return GotoResult(False, "link lost" if not self.link_up else "timeout")
        start = self.pose()
        legs = [(x, y)]
        if fence is not None and hasattr(fence, "route") and start.fix:
            from twin.physics.navigation import Unreachable

            try:  # the autopilot drives straight lines: route around islands here
                legs = [tuple(p) for p in fence.route((start.x_m, start.y_m), (x, y), snap_goal=True)[1:]] or legs
            except Unreachable as exc:
                return GotoResult(False, f"unreachable: {exc}")
        driven, last = 0.0, start
        for lx, ly in legs:
            lat, lon = enu_to_latlon([[lx, ly]], self.origin)[0]
            p0 = self.pose()
            dist0 = math.hypot(lx - p0.x_m, ly - p0.y_m) if p0.fix else 0.0
            deadline = self.env.now + cfg.goto_timeout_factor * dist0 / max(self.speed_mps, 0.1) + 60.0
            next_send = self.env.now
            while True:
                if token != self._goto_token:
                    return GotoResult(False, self._goto_end_reason, driven)
                p = self.pose()
                if p.fix and last.fix:
                    driven += math.hypot(p.x_m - last.x_m, p.y_m - last.y_m)
                last = p
                if (p.fix and math.hypot(lx - p.x_m, ly - p.y_m) <= cfg.arrive_radius_m
                        and self.ground_speed_mps <= 0.2):
                    break
                if self.env.now >= deadline:
                    self.report("warn", f"{self.name}: goto ({x:.1f}, {y:.1f}) timed out")
                    self._send_mode(cfg.hold_mode)
                    return GotoResult(False, "timeout", driven)
                if self.env.now >= next_send:
                    self._send_target(lat, lon)
                    next_send = self.env.now + cfg.goto_resend_s
                yield self._pos_event | self.env.timeout(min(cfg.goto_resend_s, 1.0))
        return GotoResult(True, "", driven)

    def stop(self) -> simpy.Event:
        """HOLD; the event succeeds (None) when the vehicle reports HOLD or after
        ``command_timeout_s`` (a stop never fails: the watchdog reports a dead link)."""
        self._end_goto("stopped")
        hold = ROVER_MODES[self.cfg.hold_mode]

        def proc():
            yield self.env.process(self._wait_until(lambda: self.mode == hold,
                                                    self.bridge.timeout_s(self.cfg.command_timeout_s, 0.5),
                                                    lambda: self._send_mode(self.cfg.hold_mode),
                                                    self.bridge.timeout_s(0.5, 0.05)))
            return None

        return self.env.process(proc())

    def return_to_launch(self) -> None:
        """Hand the vehicle to its autopilot's RTL (MAV_CMD_NAV_RETURN_TO_LAUNCH)."""
        self.link.send(self.conn.mav.command_long_encode(
            self.cfg.system_id, self.cfg.component_id, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0, 0))

"""ArduPilot's Rover SITL as the vehicle of a HIL robot (``twin hil --vehicle sitl``).

``SitlVehicle`` starts ``ardurover`` (``hardware.sitl``) at the robot's start (home, and
heading), at ``1 / factor`` times real time, with ``hardware/rigs/lake.parm`` after
ArduPilot's defaults (the lake's speeds and failsafes, no tide, no wind, no waves). The
driver talks to it on serial0; a second client on serial1 (TCP) asks for SIMSTATE, the
simulator's true position and yaw, at ``simstate_hz`` and feeds it to a ``TrackBody``
that replaces the robot's body in the emulated world: the servo, GPS and receiver
emulators then follow the boat where ArduPilot says it is (the GPS emulator adds the
scenario's GPS error to it; the receiver hears the tags from there). SIMSTATE is stamped
with the world's clock as it arrives. The battery is ArduPilot's (BATTERY_STATUS, read by
the driver); journal checkpoints hold the track's position, not a motion plan, so a
resumed HIL run does not put SITL back where it was (it starts at home).
"""

from __future__ import annotations

import bisect
import math
import threading

import numpy as np

from hardware.mavlink_link import connect, mavlink
from hardware.sitl import LAKE_PARM, Sitl, wait_port
from twin.scenario.geo import enu_to_latlon, latlon_to_enu


class TrackBody:
    """A body that is wherever SIMSTATE said, interpolated in time (world seconds);
    battery and loads stay those of the world's own body (``inner``)."""

    def __init__(self, inner, xy, heading_rad: float, t_s: float) -> None:
        self.inner = inner
        self.ts, self.xs, self.ys, self.hs = [t_s], [float(xy[0])], [float(xy[1])], [float(heading_rad)]
        self.odometer_m = 0.0
        self.plan = None
        self.lock = threading.Lock()

    def add(self, t_s: float, x: float, y: float, heading_rad: float) -> None:
        with self.lock:
            if t_s < self.ts[-1]:
                return
            self.odometer_m += math.hypot(x - self.xs[-1], y - self.ys[-1])
            if t_s == self.ts[-1]:  # the world's clock stands before the mission: keep the latest
                self.xs[-1], self.ys[-1], self.hs[-1] = x, y, heading_rad
                return
            self.ts.append(t_s), self.xs.append(x), self.ys.append(y), self.hs.append(heading_rad)

    def position_at(self, t_s: float) -> np.ndarray:
        with self.lock:
            return np.array([np.interp(t_s, self.ts, self.xs), np.interp(t_s, self.ts, self.ys)])

    def heading_at(self, t_s: float) -> float:
        with self.lock:
            i = min(bisect.bisect_right(self.ts, t_s), len(self.ts)) - 1
            return self.hs[max(i, 0)]

    def distance_m(self) -> float:
        return self.odometer_m

    @property
    def _rest_xy(self):
        return np.array([self.xs[-1], self.ys[-1]])

    @property
    def _rest_heading(self) -> float:
        return self.hs[-1]

    def settle(self, t_s: float) -> None:
        pass

    def set_load(self, name: str, watts: float) -> None:
        pass

    def __getattr__(self, name):  # battery, loads, _t_power, empty_at_s of the world's body
        return getattr(self.inner, name)


class SitlVehicle:
    """One robot's ArduPilot SITL and its SIMSTATE follower."""

    def __init__(self, world, robot, origin_deg, factor: float, start, simstate_hz: float = 10.0) -> None:
        self.world, self.robot, self.origin = world, robot, origin_deg
        lat, lon = enu_to_latlon([[start.x_m, start.y_m]], origin_deg)[0]
        heading = math.radians(start.heading_deg)
        self.sitl = Sitl(lat, lon, speedup=1.0 / factor, defaults=[LAKE_PARM],
                         home_heading_deg=(90.0 - start.heading_deg) % 360.0)
        self.connection = self.sitl.connection
        self.pid = self.sitl.pid
        self.received: dict[str, int] = {}
        self.simstate_hz = simstate_hz
        robot.body = self.track = TrackBody(robot.body, (start.x_m, start.y_m), heading, world.clock())
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._follow, name="sitl-simstate", daemon=True)
        self._thread.start()

    def _follow(self) -> None:
        if not wait_port(self.sitl.simstate_port, 30.0):
            return
        conn = connect(f"tcp:127.0.0.1:{self.sitl.simstate_port}", source_system=254, source_component=191)
        asked = 0.0
        clock = self.world.clock
        try:
            while not self._stop.is_set():
                now = clock.device_s()
                if now - asked > 5.0:  # (again, in case the first was lost while it booted)
                    conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                               mavlink.MAVLINK_MSG_ID_SIMSTATE, 1e6 / self.simstate_hz, 0, 0, 0, 0, 0)
                    asked = now
                msg = conn.recv_match(type="SIMSTATE", blocking=True, timeout=0.2)
                if msg is None:
                    continue
                self.received["SIMSTATE"] = self.received.get("SIMSTATE", 0) + 1
                x, y = latlon_to_enu([[msg.lat * 1e-7, msg.lng * 1e-7]], self.origin)[0]
                # SIMSTATE.yaw: rad clockwise from north -> rad counter-clockwise from east
                self.track.add(clock(), float(x), float(y), math.remainder(math.pi / 2 - msg.yaw, 2 * math.pi))
        finally:
            conn.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.sitl.stop()

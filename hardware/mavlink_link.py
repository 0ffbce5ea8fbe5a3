"""A MAVLink 2 connection (pymavlink) with a reader thread, a heartbeat thread and optional
message signing. Used by the vehicle driver (GCS side) and by the twin's vehicle emulator.

MAVLink 2 is forced (``MAVLINK20``) before pymavlink picks its dialect (ardupilotmega).
Signing: ``MAVLINK_SIGNING`` with a 32-byte key; unsigned incoming messages are then
rejected by pymavlink (no ``allow_unsigned_callback``). Sends are serialized by a lock
(pymavlink's sequence numbers and signing timestamps are not thread-safe).
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Callable

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":  # imported before us as v1
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("ardupilotmega")

mavlink = mavutil.mavlink

ROVER_MODES = {name: num for num, name in mavutil.mode_mapping_rover.items()}  # 'GUIDED' -> 15


def connect(connection: str, *, baud: int = 57600, source_system: int, source_component: int,
            signing_key: bytes | None = None, link_id: int = 0):
    """Open a pymavlink connection (``udpout:``, ``udpin:``, ``tcp:``, serial path)."""
    conn = mavutil.mavlink_connection(connection, baud=baud, source_system=source_system,
                                      source_component=source_component, dialect="ardupilotmega",
                                      autoreconnect=True)
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=None, link_id=link_id)
    return conn


class MavlinkLink:
    """One MAVLink endpoint: ``on_message(msg)`` is called on the reader thread for every
    valid message; ``heartbeat()`` (returning a HEARTBEAT to send, or None) every
    ``heartbeat_wall_s`` on the heartbeat thread."""

    def __init__(self, conn, on_message: Callable[[Any], None], heartbeat: Callable[[], Any] | None = None,
                 heartbeat_wall_s: float = 1.0, name: str = "mavlink") -> None:
        self.conn = conn
        self.on_message = on_message
        self._heartbeat = heartbeat
        self.heartbeat_wall_s = heartbeat_wall_s
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.heartbeats_paused = False  # fault injection and tests: stop sending heartbeats
        self._reader = threading.Thread(target=self._read_loop, name=f"{name}-rx", daemon=True)
        self._reader.start()
        self._hb = None
        if heartbeat is not None:
            self._hb = threading.Thread(target=self._hb_loop, name=f"{name}-hb", daemon=True)
            self._hb.start()

    def send(self, msg) -> None:
        """Send one message (a pymavlink message object). Thread-safe; errors are dropped
        (a lost datagram is what a radio link does; the heartbeat watchdog notices)."""
        with self._lock:
            try:
                self.conn.mav.send(msg)
            except OSError:
                pass

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except (OSError, ValueError):
                time.sleep(0.05)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            try:
                self.on_message(msg)
            except Exception:  # noqa: BLE001 - a bad handler must not kill the link
                pass

    def _hb_loop(self) -> None:
        while not self._stop.wait(self.heartbeat_wall_s):
            if self.heartbeats_paused:
                continue
            msg = self._heartbeat()
            if msg is not None:
                self.send(msg)

    def close(self) -> None:
        self._stop.set()
        self._reader.join(timeout=1.0)
        try:
            self.conn.close()
        except Exception:  # noqa: BLE001
            pass

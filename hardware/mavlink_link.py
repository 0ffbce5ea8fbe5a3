"""A MAVLink 2 connection (pymavlink) with a reader thread, a heartbeat thread and optional
message signing. Used by the vehicle driver (GCS side) and by the twin's vehicle emulator.

MAVLink 2 is forced (``MAVLINK20``) before pymavlink picks its dialect (ardupilotmega).
Signing: MAVLink 2 signing with a 32-byte key; unsigned incoming messages are then
rejected by pymavlink (an ``allow_unsigned_callback`` that refuses), and the signature is verified
*before* the stream's timestamp is recorded (``verified_check_signature``: pymavlink
2.4.50 records it first, so one forged packet with a future timestamp would make every
genuine message after it look old). Forged and unsigned packets are counted
(``MavlinkLink.rejected()``). Sends are serialized by a lock (pymavlink's sequence
numbers and signing timestamps are not thread-safe).

Sockets: a UDP ``udpout:`` connection is bound to ``bind`` (default 127.0.0.1, any port)
before its first send; pymavlink would otherwise bind 0.0.0.0 on that send.
"""

from __future__ import annotations

import hashlib
import hmac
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


def verified_check_signature(mav):
    """Replace ``mav.check_signature`` (pymavlink ``MAVLink``) by one that checks the
    signature before it touches ``signing.stream_timestamps``, and counts forgeries in
    ``mav.forged_count``.

    pymavlink 2.4.50 (``check_signature`` in the generated dialects) stores the packet's
    timestamp for its (link, system, component) stream before comparing the signature, so
    a forged packet with a future timestamp locks the genuine sender out (to report
    upstream, ArduPilot/pymavlink, generator/python/mavgen_python.py). Same rules
    otherwise: a new stream may be at most 60 s behind our timestamp, an old one must
    move forward."""
    unpack = mav.mav_sign_unpacker.unpack
    mav.forged_count = 0

    def check_signature(msgbuf, src_system, src_component):
        signing = mav.signing
        h = hashlib.new("sha256")
        h.update(signing.secret_key)
        h.update(msgbuf[:-6])
        if not hmac.compare_digest(h.digest()[:6], bytes(msgbuf[-6:])):
            mav.forged_count += 1
            return False
        tlow, thigh = unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        stream = (msgbuf[-13], src_system, src_component)
        last = signing.stream_timestamps.get(stream)
        if (timestamp <= last) if last is not None else (timestamp + 6000 * 1000 < signing.timestamp):
            return False  # a replay (or a stale new stream): genuine signature, old time
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True

    mav.check_signature = check_signature


def connect(connection: str, *, baud: int = 57600, source_system: int, source_component: int,
            signing_key: bytes | None = None, link_id: int = 0, bind: str = "127.0.0.1:0"):
    """Open a pymavlink connection (``udpout:``, ``udpin:``, ``tcp:``, serial path);
    ``bind`` (HOST:PORT): the local address of a ``udpout:`` socket."""
    if signing_key is not None and len(signing_key) != 32:
        raise ValueError(f"a MAVLink signing key is 32 bytes, not {len(signing_key)}")
    conn = mavutil.mavlink_connection(connection, baud=baud, source_system=source_system,
                                      source_component=source_component, dialect="ardupilotmega",
                                      autoreconnect=True)
    if connection.startswith("udpout:"):
        host, _, port = bind.rpartition(":")
        conn.port.bind((host, int(port)))
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    verified_check_signature(conn.mav)
    if signing_key is not None:
        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=_refuse_unsigned, link_id=link_id)
    return conn


def _refuse_unsigned(mav, msg_id) -> bool:
    """Refuse (and so count, in ``signing.reject_count``) every unsigned packet."""
    return False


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

    def rejected(self) -> dict[str, int]:
        """Packets dropped by signing: ``forged`` (bad signature), ``unsigned``."""
        mav = self.conn.mav
        sg = mav.signing  # reject_count: refused unsigned packets and bad signatures (badsig_count)
        return {"forged": getattr(mav, "forged_count", 0), "unsigned": max(sg.reject_count - sg.badsig_count, 0)}

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except OSError:  # a closed or failing port: do not spin
                time.sleep(0.05)
                continue
            except Exception:  # noqa: BLE001 - a forged or malformed packet (MAVError): drop it, go on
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

"""GPS fixes: from gpsd (JSON over TCP), from NMEA 0183 on a serial port, or from the vehicle.

gpsd: a small JSON-lines client of gpsd's documented protocol (gpsd_json(5)): send
``?WATCH={"enable":true,"json":true}``, then read one JSON object per line; ``TPV``
carries ``mode`` (0/1 no fix, 2 = 2D, 3 = 3D), ``lat``/``lon`` (deg); ``SKY`` carries
``hdop``. Written here rather than using the ``gps`` PyPI client: that package is an old
unofficial snapshot of gpsd's Python module, and Debian's ``python3-gps`` is tied to the
system Python, not the project's venv; the protocol is plain JSON lines.

NMEA (no gpsd): pynmea2 parses GGA (``gps_qual`` 0 = no fix, ``horizontal_dil``) and RMC
(status ``A``/``V``) lines read with pyserial.

A fix older than ``stale_s`` (env seconds, at least LIVENESS_WALL_S of wall time), a TPV with mode < 2, GGA quality 0 or RMC
status V all mean "no fix": ``fix()`` returns None.
"""

from __future__ import annotations

import json
import socket
import threading
import time

from twin.devices import GpsFix
from twin.scenario.geo import latlon_to_enu

from .bridge import LIVENESS_WALL_S, Bridge
from .rig import GpsRig, split_address


class _FixState:
    """The SimPy-side latest fix, updated through the bridge."""

    def __init__(self, bridge: Bridge, origin_deg, stale_s: float) -> None:
        self.bridge, self.env, self.origin, self.stale_s = bridge, bridge.env, origin_deg, stale_s
        self._fix: GpsFix | None = None
        self.hdop = 1.0
        self.reports = 0
        self.has_fix = False

    def on_fix(self, lat: float, lon: float, hdop: float | None = None) -> None:
        x, y = latlon_to_enu([[lat, lon]], self.origin)[0]
        if hdop is not None:
            self.hdop = hdop
        self._fix = GpsFix(float(x), float(y), float(self.env.now), self.hdop)
        self.has_fix = True
        self.reports += 1

    def on_no_fix(self) -> None:
        self.has_fix = False
        self.reports += 1

    def fix(self) -> GpsFix | None:
        f = self._fix
        if not self.has_fix or f is None or self.env.now - f.t_s > self.bridge.timeout_s(self.stale_s, LIVENESS_WALL_S):
            return None
        return f


class GpsdGps(_FixState):
    """``twin.devices.Gps`` reading a gpsd daemon (``cfg.gpsd`` HOST:PORT, loopback)."""

    def __init__(self, bridge: Bridge, cfg: GpsRig, origin_deg) -> None:
        super().__init__(bridge, origin_deg, cfg.stale_s)
        self.cfg = cfg
        self.host, self.port = split_address(cfg.gpsd)
        self._stop = threading.Event()
        self._sock: socket.socket | None = None
        self._thread = threading.Thread(target=self._loop, name="gpsd-client", daemon=True)
        self._thread.start()
        bridge.on_close(self.close)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                with socket.create_connection((self.host, self.port), timeout=2.0) as sock:
                    self._sock = sock
                    sock.settimeout(0.5)
                    watch = {"enable": True, "json": True}
                    if self.cfg.device:
                        watch["device"] = self.cfg.device
                    sock.sendall(b"?WATCH=" + json.dumps(watch).encode() + b"\n")
                    self._read(sock)
            except OSError:
                pass
            if not self._stop.is_set():
                self.bridge.post(self.on_no_fix)
                self._stop.wait(0.5)

    def _read(self, sock: socket.socket) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                chunk = sock.recv(65536)
            except socket.timeout:
                continue
            if not chunk:
                return  # gpsd went away: reconnect
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for line in lines:
                self.handle_line(line)

    def handle_line(self, line: bytes | str) -> None:
        """One gpsd JSON report (thread side): hand fixes to the SimPy loop."""
        try:
            rep = json.loads(line)
        except (ValueError, UnicodeDecodeError):
            return
        if not isinstance(rep, dict):
            return
        if self.cfg.device and rep.get("device") not in (None, self.cfg.device):
            return
        cls = rep.get("class")
        if cls == "TPV":
            mode = rep.get("mode", 0)
            if mode >= 2 and "lat" in rep and "lon" in rep:
                self.bridge.post(self.on_fix, float(rep["lat"]), float(rep["lon"]), None)
            else:
                self.bridge.post(self.on_no_fix)
        elif cls == "SKY" and isinstance(rep.get("hdop"), (int, float)):
            self.bridge.post(self._set_hdop, float(rep["hdop"]))

    def _set_hdop(self, hdop: float) -> None:
        self.hdop = hdop

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.5)


class NmeaGps(_FixState):
    """``twin.devices.Gps`` parsing NMEA 0183 (GGA, RMC) from a serial port with pynmea2."""

    def __init__(self, bridge: Bridge, cfg: GpsRig, origin_deg) -> None:
        import serial

        super().__init__(bridge, origin_deg, cfg.stale_s)
        self.ser = serial.Serial(cfg.device, cfg.baud, timeout=0.2)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="nmea-gps", daemon=True)
        self._thread.start()
        bridge.on_close(self.close)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                raw = self.ser.readline()
            except (OSError, TypeError):  # port gone (TypeError: pyserial on a closed pty)
                time.sleep(0.1)
                continue
            if raw:
                self.handle_line(raw.decode("ascii", "replace"))

    def handle_line(self, line: str) -> None:
        import pynmea2

        try:
            msg = pynmea2.parse(line.strip(), check=True)
        except (pynmea2.ParseError, ValueError, AttributeError):
            return
        kind = msg.sentence_type
        if kind == "GGA":
            if int(msg.gps_qual or 0) == 0 or msg.latitude is None:
                self.bridge.post(self.on_no_fix)
            else:
                hdop = float(msg.horizontal_dil) if msg.horizontal_dil else None
                self.bridge.post(self.on_fix, float(msg.latitude), float(msg.longitude), hdop)
        elif kind == "RMC" and msg.status == "V":
            self.bridge.post(self.on_no_fix)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.ser.close()


class VehicleGps(_FixState):
    """``twin.devices.Gps`` from the autopilot's GPS_RAW_INT (fix_type >= 2 is a fix)."""

    def __init__(self, vehicle, cfg: GpsRig, origin_deg) -> None:
        super().__init__(vehicle.bridge, origin_deg, cfg.stale_s)
        vehicle.listeners.append(self.on_message)

    def on_message(self, msg) -> None:
        if msg.get_type() != "GPS_RAW_INT":
            return
        if msg.fix_type >= 2:
            hdop = msg.eph / 100.0 if msg.eph != 65535 else None
            self.on_fix(msg.lat * 1e-7, msg.lon * 1e-7, hdop)
        else:
            self.on_no_fix()

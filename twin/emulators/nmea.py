"""A GPS receiver on a pseudo-terminal speaking NMEA 0183, and a real gpsd reading it.

Sentences, once per simulated second: GGA (fix quality 1, or 0 without a fix; HDOP) and
RMC (status A, or V without a fix; speed in knots, course in degrees true), talker GP,
checksums per NMEA 0183. Position: truth + the twin's GPS error process (``EmuRobot.
gps_reading``). The sentence time is the device's own clock, running ``1/factor`` fast
from the emulator's creation, so a fast (time-factored) run makes gpsd see a GPS running
faster than real time, which it accepts (one cycle per GGA/RMC pair). Fault:
``drop_fix(True)``.

``start_gpsd(device)`` runs Debian's gpsd in the foreground on 127.0.0.1 (gpsd listens on
loopback only unless given -G): ``gpsd -N -n -b -S PORT -F SOCKET DEVICE``; ``-b`` keeps
it from writing configuration strings to our pty, ``-n`` polls the device without
waiting for a client.
"""

from __future__ import annotations

import math
import os
import pty
import shutil
import socket
import subprocess
import tempfile
import threading
import time
import tty

from twin.lifeline import tied_popen
from twin.scenario.geo import enu_to_latlon


def checksum(body: str) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"{c:02X}"


def sentence(body: str) -> bytes:
    return f"${body}*{checksum(body)}\r\n".encode("ascii")


def _lat(lat: float) -> tuple[str, str]:
    a = abs(lat)
    d = int(a)
    return f"{d:02d}{(a - d) * 60:07.4f}", "N" if lat >= 0 else "S"


def _lon(lon: float) -> tuple[str, str]:
    a = abs(lon)
    d = int(a)
    return f"{d:03d}{(a - d) * 60:07.4f}", "E" if lon >= 0 else "W"


def gga_rmc(t_unix: float, lat: float, lon: float, fix: bool, hdop: float = 0.9,
            speed_mps: float = 0.0, course_deg: float = 0.0) -> bytes:
    """The GGA + RMC pair of one fix (``fix`` False: quality 0 / status V)."""
    tm = time.gmtime(t_unix)
    hh = time.strftime("%H%M%S", tm) + f".{int((t_unix % 1) * 100):02d}"
    date = time.strftime("%d%m%y", tm)
    la, ns = _lat(lat)
    lo, ew = _lon(lon)
    if fix:
        gga = f"GPGGA,{hh},{la},{ns},{lo},{ew},1,08,{hdop:.1f},250.0,M,0.0,M,,"
        rmc = f"GPRMC,{hh},A,{la},{ns},{lo},{ew},{speed_mps / 0.514444:.2f},{course_deg:.1f},{date},,,A"
    else:
        gga = f"GPGGA,{hh},,,,,0,00,99.9,,M,,M,,"
        rmc = f"GPRMC,{hh},V,,,,,,,{date},,,N"
    return sentence(gga) + sentence(rmc)


class NmeaEmulator:
    """NMEA sentences of one robot's GPS on a pty (``device`` is the slave path)."""

    def __init__(self, world, robot, origin_deg, rate_hz: float = 1.0) -> None:
        self.world, self.robot, self.origin = world, robot, origin_deg
        self.clock = world.clock
        self.rate_hz = rate_hz
        self.fix_dropped = False
        self.sentences = 0
        self.master, self._slave = pty.openpty()
        tty.setraw(self._slave)
        self.device = os.ttyname(self._slave)
        os.chmod(self.device, 0o666)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="emu-nmea", daemon=True)
        self._thread.start()

    def drop_fix(self, dropped: bool = True) -> None:
        self.fix_dropped = dropped

    def _loop(self) -> None:
        from .world import Pacer

        pace = Pacer(self.clock, 1.0 / self.rate_hz)
        while pace.wait(self._stop):
            t = self.clock()
            with self.world.lock:
                x, y, fix = self.robot.gps_reading(t)
                _, _, heading, _, speed = self.robot.estimate(t)
            lat, lon = enu_to_latlon([[x, y]], self.origin)[0]
            course = math.degrees(math.pi / 2 - heading) % 360.0
            data = gga_rmc(self.clock.device_s(), lat, lon, fix and not self.fix_dropped, speed_mps=speed,
                           course_deg=course)
            try:
                os.write(self.master, data)
                self.sentences += 2
            except OSError:
                pass
            self._drain()

    def _drain(self) -> None:
        """Discard whatever gpsd writes to the GPS (it probes; -b mostly stops that)."""
        import select

        while True:
            r, _, _ = select.select([self.master], [], [], 0)
            if not r:
                return
            try:
                os.read(self.master, 4096)
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for fd in (self._slave, self.master):
            try:
                os.close(fd)
            except OSError:
                pass


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Gpsd:
    """A real gpsd (Debian's) on 127.0.0.1:``port`` reading ``devices``."""

    def __init__(self, devices: list[str], port: int = 0, binary: str | None = None) -> None:
        self.binary = binary or shutil.which("gpsd") or "/usr/sbin/gpsd"
        if not os.path.exists(self.binary):
            raise FileNotFoundError("gpsd is not installed (Debian: apt-get install -y gpsd)")
        self.port = port or free_tcp_port()
        self.endpoint = f"127.0.0.1:{self.port}"
        self._dir = tempfile.mkdtemp(prefix="twin-gpsd-")
        sock = os.path.join(self._dir, "gpsd.sock")
        cmd = [self.binary, "-N", "-n", "-b", "-S", str(self.port), "-F", sock, *devices]
        # under a supervisor: gpsd (root drops to its own user) must not outlive a kill -9 of the twin
        self.proc = tied_popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self._wait_listening()

    def _wait_listening(self, timeout_s: float = 5.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode(errors="replace")[-500:]
                raise RuntimeError(f"gpsd exited ({self.proc.returncode}): {err}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError(f"gpsd did not listen on 127.0.0.1:{self.port}")

    def wait_fix(self, devices: list[str], timeout_s: float = 10.0) -> None:
        """Return once gpsd reports a fix (TPV mode >= 2) from every device. gpsd accepts
        connections before it serves them (about 1 s after it starts); a mission started
        before then sees no fix for its first second of wall time."""
        import json

        want, end = set(devices), time.monotonic() + timeout_s
        with socket.create_connection(("127.0.0.1", self.port), timeout=timeout_s) as sock:
            sock.sendall(b'?WATCH={"enable":true,"json":true}\n')
            buf = b""
            while want:
                left = end - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise RuntimeError(f"gpsd on {self.endpoint}: no fix from {', '.join(sorted(want))} "
                                       f"within {timeout_s:g} s")
                sock.settimeout(left)
                try:
                    chunk = sock.recv(65536)
                except socket.timeout:
                    continue
                if not chunk:
                    raise RuntimeError(f"gpsd on {self.endpoint} closed the connection")
                buf += chunk
                *lines, buf = buf.split(b"\n")
                for line in lines:
                    try:
                        rep = json.loads(line)
                    except ValueError:
                        continue
                    if isinstance(rep, dict) and rep.get("class") == "TPV" and rep.get("mode", 0) >= 2:
                        want.discard(rep.get("device"))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        shutil.rmtree(self._dir, ignore_errors=True)

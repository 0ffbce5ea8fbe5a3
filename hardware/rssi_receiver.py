"""Receiver: per-pulse RSSI lines from a receiver's host software, over UDP or a serial port.

Until the SDR driver lands, the receiver is whatever streams one line per detected pulse,
the way a spectrum analyser's host software (e.g. a SignalHound BB60 script) can export
them. Line format (ASCII, one record per line, ``#`` starts a comment)::

    P,<t_unix_s>,<frequency_mhz>,<rssi_dbm>    a detected pulse (start time, UNIX epoch s)
    N,<t_unix_s>,<noise_floor_dbm>             status, at least once a second: alive
    <t_unix_s>,<frequency_mhz>,<rssi_dbm>      a pulse, bare CSV (same as P)

and back to the receiver, when ``tune`` is on (ignored by fixed exporters)::

    F,<frequency_mhz>                          tune to this frequency

A ``listen(f, dwell_s)`` tunes (``tune_s``), dwells, then waits until the stream has
caught up with the end of the window (a line stamped at or after it, at most
``silence_s``) and returns the pulses within ``frequency_tolerance_khz`` of ``f`` whose
times fall in the window. No line at all for ``silence_s``: the listen fails with
``ReceiverSilent``. UDP: we bind ``address`` (127.0.0.1 by default) and send tune lines
to wherever the last datagram came from.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections import deque

import simpy

from twin.devices import DwellScan, Listening, Pulse

from .bridge import LIVENESS_WALL_S, Bridge
from .errors import ReceiverSilent
from .rig import ReceiverRig, split_address

TUNE_S = 0.03  # retune and settle, as the simulated receiver (twin.physics.receiver.TUNE_S)
PULSE_WIDTH_S = 0.02  # a pulse starting this much before the window still overlaps it (twin.physics.tag)


def parse_line(line: str) -> tuple[str, float, float, float] | None:
    """``('P', t_unix, f_mhz, rssi)`` or ``('N', t_unix, nan, floor)``; None if not a record."""
    line = line.strip()
    if not line or line.startswith("#"):
        return None
    parts = [p.strip() for p in line.split(",")]
    try:
        if parts[0] in ("P", "p") and len(parts) == 4:
            return "P", float(parts[1]), float(parts[2]), float(parts[3])
        if parts[0] in ("N", "n") and len(parts) == 3:
            return "N", float(parts[1]), math.nan, float(parts[2])
        if len(parts) == 3:
            return "P", float(parts[0]), float(parts[1]), float(parts[2])
    except ValueError:
        return None
    return None


class LineReceiver:
    """``twin.devices.Receiver`` on an RSSI line stream."""

    def __init__(self, bridge: Bridge, cfg: ReceiverRig, frequencies_mhz, tune_s: float = TUNE_S) -> None:
        self.bridge, self.env, self.cfg = bridge, bridge.env, cfg
        self.frequencies_mhz = tuple(frequencies_mhz)
        self.tune_s = tune_s
        self.noise_floor_dbm = cfg.noise_floor_dbm
        self._pulses: deque[tuple[float, float, float]] = deque()  # (t_env, f_mhz, rssi)
        self._last_line_env: float | None = None  # env time a line arrived
        self._last_stamp_env = -math.inf  # latest device timestamp, env time
        self._tuned: float | None = None
        self._stop = threading.Event()
        self._peer = None
        self.lines = 0
        if cfg.transport == "udp":
            host, port = split_address(cfg.address or "127.0.0.1:5600")
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind((host, port))
            self.sock.settimeout(0.2)
            self.address = self.sock.getsockname()
            self.ser = None
        else:
            import serial

            self.ser = serial.Serial(cfg.port, cfg.baud, timeout=0.2)
            self.sock = None
        self._thread = threading.Thread(target=self._loop, name="rssi-rx", daemon=True)
        self._thread.start()
        bridge.on_close(self.close)

    # -- reader thread -------------------------------------------------------------------
    def _loop(self) -> None:
        buf = b""
        while not self._stop.is_set():
            try:
                if self.sock is not None:
                    data, self._peer = self.sock.recvfrom(65536)
                else:
                    data = self.ser.read(4096)
            except (socket.timeout, TimeoutError):
                continue
            except (OSError, TypeError):
                time.sleep(0.05)
                continue
            if not data:
                continue
            buf += data
            *lines, buf = buf.split(b"\n")
            recs = [r for r in (parse_line(x.decode("ascii", "replace")) for x in lines) if r is not None]
            if recs:
                self.bridge.post(self._on_records, recs)

    # -- SimPy side ----------------------------------------------------------------------
    def _on_records(self, recs) -> None:
        self._last_line_env = float(self.env.now)
        for kind, t_unix, f, v in recs:
            t = self.bridge.env_time_of_unix(t_unix)
            self._last_stamp_env = max(self._last_stamp_env, t)
            self.lines += 1
            if kind == "N":
                self.noise_floor_dbm = v
            else:
                self._pulses.append((t, f, v + self.cfg.rssi_offset_db))
        horizon = self.env.now - 600.0
        while self._pulses and self._pulses[0][0] < horizon:
            self._pulses.popleft()

    def _send_tune(self, f: float) -> None:
        line = f"F,{f:.6f}\n".encode()
        try:
            if self.sock is not None:
                if self._peer is not None:
                    self.sock.sendto(line, self._peer)
            else:
                self.ser.write(line)
        except OSError:
            pass

    def silent(self) -> bool:
        last = self._last_line_env
        return last is None or self.env.now - last > self.cfg.silence_s

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        return self.env.process(self._listen(float(frequency_mhz), float(dwell_s)))

    def scan(self, frequency_mhz: float, dwell_s: float) -> DwellScan:
        """``twin.devices.Receiver.scan`` dwell by dwell: a real analyser reports each window as it ends."""
        return DwellScan(self, frequency_mhz, dwell_s)

    def _listen(self, f: float, dwell_s: float):
        env = self.env
        if self._tuned != f:
            if self.cfg.tune:
                self._send_tune(f)
            yield env.timeout(self.tune_s)
            self._tuned = f
        t0 = float(env.now)
        yield env.timeout(dwell_s)
        t1 = float(env.now)
        silence = self.bridge.timeout_s(self.cfg.silence_s, LIVENESS_WALL_S)
        deadline = t1 + silence
        while self._last_stamp_env < t1:  # wait for the stream to pass the window's end
            if env.now >= deadline:
                raise ReceiverSilent(f"receiver silent: no line for {self.cfg.silence_s:g} s")
            yield env.timeout(self.bridge.poll_s)
        tol = self.cfg.frequency_tolerance_khz / 1000.0
        pulses = tuple(Pulse(t, r) for t, fp, r in self._pulses if t0 - PULSE_WIDTH_S < t < t1 and abs(fp - f) <= tol)
        return Listening(f, t0, dwell_s, pulses, self.noise_floor_dbm)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self.sock is not None:
            self.sock.close()
        if self.ser is not None:
            self.ser.close()

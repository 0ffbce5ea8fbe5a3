"""The receiver's per-pulse RSSI stream on UDP (the format of ``hardware.rssi_receiver``).

Every ``chunk_s`` simulated seconds the emulator evaluates the pulses of the tuned
frequency over the chunk just ended (``EmuRobot.pulses``: the twin's radio physics with
the true track and the servo emulator's antenna angle at each pulse) and sends one
``P,<t_unix>,<MHz>,<dBm>`` line per reported pulse, then ``N,<t_unix>,<noise floor>`` for
the chunk's end (the "alive, caught up to here" mark). Tune lines ``F,<MHz>`` from the
driver retune it (a pulse counts only after the retune). Sent from 127.0.0.1 to the
driver's address; ``sent`` keeps (world time, MHz, dBm) of every pulse line sent.
Fault: ``silence()`` stops every line; ``resume()``.
"""

from __future__ import annotations

import socket
import threading

from hardware.rig import split_address


class RssiEmulator:
    def __init__(self, world, robot, target: str, chunk_s: float = 0.25) -> None:
        self.world, self.robot = world, robot
        self.clock = world.clock
        self.target = split_address(target)
        self.chunk_s = chunk_s
        self.tuned: float | None = None
        self.silent = False
        self.lines = 0
        self.sent: list[tuple[float, float, float]] = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self._stop = threading.Event()
        self._rx = threading.Thread(target=self._rx_loop, name="emu-rssi-rx", daemon=True)
        self._tx = threading.Thread(target=self._tx_loop, name="emu-rssi-tx", daemon=True)
        self._t_tuned = 0.0
        self._rx.start()
        self._tx.start()

    def silence(self) -> None:
        self.silent = True

    def resume(self) -> None:
        self.silent = False

    def _rx_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(4096)
            except (socket.timeout, TimeoutError):
                continue
            except OSError:
                return
            for line in data.decode("ascii", "replace").splitlines():
                parts = line.strip().split(",")
                if len(parts) == 2 and parts[0] == "F":
                    try:
                        f = float(parts[1])
                    except ValueError:
                        continue
                    with self.world.lock:
                        self.tuned, self._t_tuned = f, self.clock()

    def _tx_loop(self) -> None:
        from .world import Pacer

        pace = Pacer(self.clock, self.chunk_s)
        t_prev = self.clock()
        while pace.wait(self._stop):
            t = self.clock()
            lines = []
            with self.world.lock:
                f = self.tuned
                if f is not None:
                    t0 = max(t_prev, self._t_tuned)
                    ts, rs = self.robot.pulses(f, t0, t)
                    keep = ts >= t0  # a pulse straddling the chunk start was sent with the last chunk
                    ts, rs = ts[keep], rs[keep]
                    lines = [f"P,{self.clock.unix(a):.6f},{f:.6f},{b:.1f}" for a, b in zip(ts.tolist(), rs.tolist())]
                    sent = [(a, f, float(f"{b:.1f}")) for a, b in zip(ts.tolist(), rs.tolist())]
                floor = self.robot.sim_receiver.model.noise_floor_dbm
            lines.append(f"N,{self.clock.unix(t):.6f},{floor:.1f}")
            t_prev = t
            if self.silent:
                continue
            try:
                self.sock.sendto(("\n".join(lines) + "\n").encode(), self.target)
                self.lines += len(lines)
                if f is not None:
                    self.sent.extend(sent)
            except OSError:
                pass

    def close(self) -> None:
        self._stop.set()
        for th in (self._rx, self._tx):
            th.join(timeout=1.0)
        self.sock.close()

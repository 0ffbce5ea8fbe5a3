"""The radio links between robots (and to the base) under ``twin hil``: real UDP datagrams
from the drivers' ``hardware.udp_radio.UdpRadio``, relayed with the scenario's comms model.

Each linked (sender, receiver) pair gets its own relay port on 127.0.0.1 (the sender's
``radio.peers`` entry for that receiver), so a broadcast's copies are told apart. For
every datagram the relay draws the message's fate from the emulated world's own network
(``twin.sim.radio.Network.fate``: the link's distance-dependent loss at the two robots'
true positions, its outages, its latency for the datagram's size; counted per sender as
the simulation counts them) and, delivered, forwards it to the receiver's radio address
after the latency (wall time: latency x the time factor). So out of range the robots'
messages are dropped here, as on the lake, and the summary can say what was delivered.
"""

from __future__ import annotations

import heapq
import selectors
import socket
import threading
import time

from hardware.rig import split_address


class RadioRelay:
    """Relays ``(src, dst)`` datagrams by ``world.world.network`` (see the module docstring)."""

    def __init__(self, world) -> None:
        self.world, self.clock = world, world.clock
        self.network = world.world.network
        self._sel = selectors.DefaultSelector()
        self._socks: list[socket.socket] = []
        self._due: list[tuple[float, int, bytes, tuple[str, int]]] = []  # (wall due, order, data, to)
        self._n = 0
        self._stop = threading.Event()
        self._t: threading.Thread | None = None

    def channel(self, src: str, dst: str, dst_address: str) -> str:
        """A relay port for ``src``'s messages to ``dst`` (at ``dst_address``); its address."""
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        self._socks.append(s)
        self._sel.register(s, selectors.EVENT_READ, (src, dst, split_address(dst_address)))
        return f"127.0.0.1:{s.getsockname()[1]}"

    def start(self) -> None:
        self._t = threading.Thread(target=self._loop, daemon=True, name="emu-radio")
        self._t.start()

    def knows(self, name: str) -> bool:
        """``name`` is a node of the scenario's network (a robot or ``base``)."""
        return name in self.network.positions

    def _loop(self) -> None:
        out = self._socks[0] if self._socks else None
        while not self._stop.is_set():
            now = time.monotonic()
            while self._due and self._due[0][0] <= now:
                _, _, data, to = heapq.heappop(self._due)
                try:
                    out.sendto(data, to)
                except OSError:
                    pass
            wait = 0.05 if not self._due else min(0.05, max(self._due[0][0] - now, 0.0))
            for key, _ in self._sel.select(wait):
                try:
                    data = key.fileobj.recv(65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    return
                src, dst, to = key.data
                with self.world.lock:
                    delivered, latency, _, _ = self.network.fate(src, dst, len(data))
                if delivered:
                    self._n += 1
                    heapq.heappush(self._due, (time.monotonic() + self.clock.wall_s(latency), self._n, data, to))

    def counts(self, name: str) -> dict:
        """Messages ``name`` sent, and of them delivered and dropped."""
        c = self.network.by_sender.get(name, {})
        return {k: int(c.get(k, 0)) for k in ("sent", "delivered", "dropped")}

    def totals(self) -> dict:
        return self.network.totals()

    def close(self) -> None:
        self._stop.set()
        if self._t is not None:
            self._t.join(timeout=1.0)
        self._sel.close()
        for s in self._socks:
            s.close()

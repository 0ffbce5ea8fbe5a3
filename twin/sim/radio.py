"""Simulated radio links: every message is delivered after its latency, or dropped; both
are counted per link and emitted as telemetry."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import simpy

from twin.devices import Message


class Network:
    """All links of a run. ``positions[name]()`` gives a node's true position."""

    def __init__(self, env, links, positions, telemetry) -> None:
        self.env = env
        self.links = links  # {(a, b) sorted: twin.physics.comms.Link, with its own random stream}
        self.positions = positions
        self.telemetry = telemetry
        self.inboxes: dict[str, simpy.Store] = {name: simpy.Store(env) for name in positions}
        self.counts: Counter = Counter()
        self.by_sender: dict[str, Counter] = {name: Counter() for name in positions}

    def link(self, a: str, b: str):
        return self.links.get(tuple(sorted((a, b))))

    def distance(self, a: str, b: str) -> float:
        pa, pb = self.positions[a](), self.positions[b]()
        return math.hypot(pa[0] - pb[0], pa[1] - pb[1])

    def fate(self, src: str, dst: str, size_bytes: int = 200) -> tuple[bool, float, str, float]:
        """Draw a message's fate now and count it: (delivered, latency_s, reason, distance_m)
        (the hardware-in-the-loop radio emulator relays real datagrams by it too)."""
        model = self.link(src, dst)
        d = self.distance(src, dst)
        if model is None:
            delivered, latency, reason = False, 0.0, "no link"
        else:
            delivered, latency, reason = model.transmit(self.env.now, d, size_bytes)
        self.counts["sent"] += 1
        self.counts["delivered" if delivered else "dropped"] += 1
        mine = self.by_sender[src]
        mine["sent"] += 1
        mine["delivered" if delivered else "dropped"] += 1
        if not delivered:
            self.counts[f"dropped: {reason}"] += 1
        return delivered, latency, reason, d

    def totals(self) -> dict:
        """The summary's ``messages``: sent, delivered, dropped, and dropped by reason."""
        c = self.counts
        return {"sent": c["sent"], "delivered": c["delivered"], "dropped": c["dropped"],
                "by_reason": {k[9:]: v for k, v in sorted(c.items()) if k.startswith("dropped: ")}}

    def send(self, src: str, dst: str, payload: Any, size_bytes: int = 200, topic: str = "") -> bool:
        now = self.env.now
        delivered, latency, reason, d = self.fate(src, dst, size_bytes)
        if self.telemetry.enabled:
            self.telemetry.emit("message", now, src=src, dst=dst, delivered=delivered, reason=reason,
                                latency_s=latency if delivered else None, distance_m=d, topic=topic)
        if delivered:
            msg = Message(src, dst, payload, now, now + latency)
            self.env.process(self._deliver(msg, latency))
        return delivered

    def _deliver(self, msg: Message, latency: float):
        yield self.env.timeout(latency)
        self.inboxes[msg.dst].put(msg)


class SimRadio:
    """A robot's radio; its power is the body's constant ``radio`` load (transmissions are
    short and rare next to the computer's draw)."""

    def __init__(self, env, name: str, network: Network) -> None:
        self.env, self.name, self.network = env, name, network

    def send(self, dst: str, payload: Any, topic: str = "") -> simpy.Event:
        self.network.send(self.name, dst, payload, topic=topic)
        return self.env.timeout(0, value=True)

    def receive(self) -> simpy.Event:
        return self.network.inboxes[self.name].get()

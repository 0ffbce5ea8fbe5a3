"""Robot-to-robot and robot-to-base messages over UDP (wifi), with the simulated link's
semantics: ``send`` succeeds (True) once the datagram is handed to the network, delivery
is not acknowledged, ``receive`` waits for the next message addressed to this robot.

Wire format: one JSON object per datagram ``{"src", "dst", "payload", "t_sent_unix"}``
(payloads must be JSON-able; numpy values are converted). We bind ``address``
(127.0.0.1 unless the rig says otherwise) and send to ``peers[dst]``; ``dst`` "*" goes
to every peer. An XBee backend would implement the same two calls over its API frames.
"""

from __future__ import annotations

import json
import socket
import threading
from collections import deque
from typing import Any

import simpy

from twin.devices import Message
from twin.record.journal import _jsonable

from .bridge import Bridge
from .rig import RadioRig, split_address


class UdpRadio:
    """``twin.devices.Radio`` over UDP datagrams."""

    def __init__(self, bridge: Bridge, name: str, cfg: RadioRig, telemetry=None) -> None:
        self.bridge, self.env, self.name, self.cfg = bridge, bridge.env, name, cfg
        self.telemetry = telemetry
        self.peers = {k: split_address(v) for k, v in cfg.peers.items()}
        host, port = split_address(cfg.address)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.2)
        self.address = self.sock.getsockname()
        self._inbox: deque[Message] = deque()
        self._waiting: deque[simpy.Event] = deque()
        self._stop = threading.Event()
        self.sent = 0
        self.received = 0
        self._thread = threading.Thread(target=self._loop, name=f"radio-{name}", daemon=True)
        self._thread.start()
        bridge.on_close(self.close)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.sock.recvfrom(65536)
            except (socket.timeout, TimeoutError):
                continue
            except OSError:
                return
            try:
                rec = json.loads(data)
                src, dst, payload, t_unix = rec["src"], rec["dst"], rec.get("payload"), float(rec["t_sent_unix"])
            except (ValueError, KeyError, TypeError):
                continue
            if dst in (self.name, "*"):
                self.bridge.post(self._deliver, src, dst, payload, t_unix)

    def _deliver(self, src: str, dst: str, payload: Any, t_unix: float) -> None:
        t_sent = self.bridge.env_time_of_unix(t_unix)
        msg = Message(src, dst, payload, t_sent, float(self.env.now), {"transport": "udp"})
        self.received += 1
        if self.telemetry is not None and self.telemetry.enabled:
            topic = payload.get("topic") if isinstance(payload, dict) else None
            self.telemetry.emit("message", self.env.now, src=src, dst=dst, delivered=True, reason="",
                                latency_s=max(self.env.now - t_sent, 0.0), distance_m=None, topic=topic)
        while self._waiting:
            ev = self._waiting.popleft()
            if not ev.triggered:
                ev.succeed(msg)
                return
        self._inbox.append(msg)

    def send(self, dst: str, payload: Any, topic: str = "") -> simpy.Event:
        if topic and isinstance(payload, dict):
            payload = {**payload, "topic": topic}
        elif topic:
            payload = {"topic": topic, "data": payload}
        rec = {"src": self.name, "dst": dst, "payload": _jsonable(payload),
               "t_sent_unix": self.bridge.unix_of_env_time(self.env.now)}
        data = json.dumps(rec, default=repr).encode()
        targets = list(self.peers.values()) if dst == "*" else [self.peers[dst]] if dst in self.peers else []
        ok = False
        for addr in targets:
            try:
                self.sock.sendto(data, addr)
                ok = True
            except OSError:
                pass
        self.sent += ok
        if not ok and self.telemetry is not None and self.telemetry.enabled:
            topic = payload.get("topic") if isinstance(payload, dict) else None
            reason = "no such peer" if not targets else "send failed"
            self.telemetry.emit("message", self.env.now, src=self.name, dst=dst, delivered=False, reason=reason,
                                latency_s=None, distance_m=None, topic=topic)
        ev = self.env.event()
        ev.succeed(ok)
        return ev

    def receive(self) -> simpy.Event:
        ev = self.env.event()
        if self._inbox:
            ev.succeed(self._inbox.popleft())
        else:
            self._waiting.append(ev)
        return ev

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        self.sock.close()

"""What a robot knows: its own bearings and those it has received, and the exchange that
merges them over lossy links (thesis 7.2.2: "after each measurement, the boats
transmitted measurement values over the wireless network").

The radio does not acknowledge delivery (``twin.devices.Radio``), so every message
carries the sender's whole digest (the ids it knows) next to the records the receiver
is not known to have. A robot counts a peer as synced when the peer's latest digest
equals its own; until then it sends again every ``retry_s`` (a dropped message is
retried) until the peer has also said it is synced, and it answers any message that asks
for it (a peer not yet synced, or one that has not heard it say so).
A record is only ever known by being taken or by arriving in a delivered message.
Payloads are plain JSON (lists, floats, strings), as a UDP radio carries them.
"""

from __future__ import annotations

KIND = "multistep-sync"


class Knowledge:
    """One robot's bearings: ``records`` (id -> record dict), who gave it what."""

    def __init__(self, name: str, peers: list[str]) -> None:
        self.name = name
        self.peers = list(peers)
        self.records: dict[str, dict] = {}
        self.received_ids: set[str] = set()  # ids that arrived over the radio
        self.peer_digest: dict[str, frozenset] = {p: frozenset() for p in peers}
        self.peer_says_synced: dict[str, bool] = {p: False for p in peers}
        self.ready_step = -1  # the last step this robot has finished measuring (it is at its rendezvous)
        self.peer_ready: dict[str, int] = {p: -1 for p in peers}
        self._n = 0

    def set_ready(self, step: int) -> None:
        """At the rendezvous of ``step``: tell the peers (every peer is asked to answer)."""
        self.ready_step = step
        for p in self.peers:
            self.peer_says_synced[p] = False

    def met(self, step: int) -> bool:
        """Every peer has finished ``step`` and holds exactly what this robot holds."""
        return all(self.peer_ready[p] >= step and self.synced_with(p) for p in self.peers)

    def add_own(self, record: dict) -> dict:
        self._n += 1
        rec = dict(record, id=f"{self.name}:{self._n}", robot=self.name)
        self.records[rec["id"]] = rec
        return rec

    def ids(self) -> frozenset:
        return frozenset(self.records)

    def synced_with(self, peer: str) -> bool:
        return self.peer_digest[peer] == self.ids()

    def all_synced(self) -> bool:
        return all(self.synced_with(p) for p in self.peers)

    def payload_for(self, peer: str) -> dict:
        have = self.peer_digest[peer]
        return {"kind": KIND, "from": self.name,
                "records": [self.records[i] for i in sorted(self.records) if i not in have],
                "known": sorted(self.records), "synced": self.synced_with(peer),
                "ack_wanted": not self.peer_says_synced[peer], "ready_step": self.ready_step}

    def merge(self, payload: dict) -> tuple[str, bool]:
        """Take a delivered message in: (sender, should answer)."""
        src = payload["from"]
        for rec in payload["records"]:
            if rec["id"] not in self.records:
                self.records[rec["id"]] = rec
                self.received_ids.add(rec["id"])
        self.peer_digest[src] = frozenset(payload["known"])
        self.peer_says_synced[src] = bool(payload["synced"])
        self.peer_ready[src] = max(self.peer_ready[src], int(payload.get("ready_step", -1)))
        return src, bool(payload.get("ack_wanted")) or not (payload["synced"] and self.synced_with(src))

    def needs_send(self, peer: str) -> bool:
        return not self.synced_with(peer) or not self.peer_says_synced[peer]


def exchange(env, robot, know: Knowledge, retry_s: float, stop):
    """SimPy process: keep ``know`` merged with the peers' until ``stop`` (an event)
    triggers: every ``retry_s`` send to each peer not known to be in step, answer at once
    what asks for it."""
    get = robot.radio.receive()
    next_send = env.now
    while not stop.triggered:
        wait = env.timeout(max(next_send - env.now, 0.0))
        yield get | wait | stop
        if get.triggered:
            msg = get.value
            get = robot.radio.receive()
            payload = msg.payload
            if isinstance(payload, dict) and payload.get("kind") == KIND and payload.get("from") in know.peer_digest:
                src, answer = know.merge(payload)
                if answer:
                    yield robot.radio.send(src, know.payload_for(src))
        if env.now >= next_send and not stop.triggered:
            for peer in know.peers:
                if know.needs_send(peer):
                    yield robot.radio.send(peer, know.payload_for(peer))
            next_send = env.now + retry_s

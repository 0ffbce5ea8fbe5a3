"""What one robot knows of the fleet's shared work, and how that knowledge travels.

A ``Ledger`` is one robot's knowledge: every coverage lane (owner, version, stage: open,
started with the point reached, done), every tag it has heard about (owner, version,
stage: claimed, released with its last estimate, localized, given up) and every robot's
record (sequence number, time, position, battery, mode, the lanes it still plans, the
end of the lane it drives along, the tags it has initialized and not started on (its
queue; absent while it has none; it goes with the next message, changing no
sequence number), a request for work, and the latest sequence number it has of each peer: the
acknowledgement). Each entry carries an order key and a merge keeps the larger, so
merging is commutative, associative and idempotent: messages may be lost, repeated,
delayed or relayed by a third robot and every robot that received the same entries knows
the same. Who may write what keeps the work unique:

- a lane changes owner only by its owner (a grant to an idle robot that asked, or a
  release when it goes home early, with the point reached) or, once released, by the
  first robot to claim it (a version up; concurrent claims: the larger name wins);
- a tag is claimed by the robot that confirmed it (unless it already knows an owner) or
  granted by the robot whose local search initialized it (a tag of its queue, to an idle
  robot that asked: the entry carries the prior), released by its owner going home
  early, and closed (localized, given up) for everyone.

``gossip`` is the SimPy process that sends the ledger over the robot's ``Radio`` (device
interface only) to each robot it has a link with: at once when something changed, then
retried (10 s, doubling to ``period_s``) until the peer's record acknowledges it, and every
``period_s`` (60 s) anyway, so robots that meet again catch up; a docked robot keeps
listening and sends only its own changes and answers. ``listen`` merges what arrives. A
robot acts only on its own ledger: what it has received.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import simpy

TOPIC = "fleet"

OPEN, STARTED, DONE = 0, 1, 2  # lane stages
CLAIMED, RELEASED, CLOSED = 1, 2, 3  # tag stages (CLOSED: localized or given up)


@dataclass
class FleetParams:
    """Timing of the fleet protocol, seconds."""

    period_s: float = 60.0  # full ledger to every peer at least this often
    retry_s: float = 10.0  # first retry of an unacknowledged change (doubling to period_s)
    fresh_s: float = 300.0  # a record younger than this is contact (five periods: lossy links at range)
    ask_wait_s: float = 180.0  # how long an idle robot waits for an answer to its request
    patience_s: float = 3600.0  # how long it waits at a rendezvous beyond the peer's predicted arrival
    min_split_m: float = 150.0  # the shortest piece of its current lane an owner hands an asker
    tag_s: float = 600.0  # a localization's duration, for a tag grant, until the owner has timed one


def _lane_key(e: dict) -> tuple:
    return (e["stage"] == DONE, e["ver"], e["stage"], e["n"], e["owner"] or "")


def _tag_key(e: dict) -> tuple:
    return (e["stage"] == CLOSED, e["ver"], e["n"], e["owner"] or "")


def _robot_key(e: dict) -> tuple:
    return (e["seq"], e["t"])


class Ledger:
    """One robot's knowledge of the fleet (JSON-able entries; see the module docstring).
    ``lanes``: lane id -> entry; ``tags``: name -> entry; ``robots``: name -> record."""

    def __init__(self, me: str, lane_owners: dict[int, str], robot_names: list[str]) -> None:
        self.me = me
        self.lanes: dict[str, dict] = {str(i): {"owner": o, "ver": 0, "stage": OPEN, "n": 0, "at": None}
                                       for i, o in lane_owners.items()}
        self.tags: dict[str, dict] = {}
        self.robots: dict[str, dict] = {n: {"seq": 0, "t": -1.0, "xy": None, "soc": None, "mode": "work",
                                            "lane": None, "to": None, "plan": [], "want": 0, "heard": {}, "speed": None}
                                        for n in robot_names}
        self.news: simpy.Event | None = None  # fired by ``merge`` when something new arrived
        self.changed: simpy.Event | None = None  # fired by an own change
        self.owed: set[str] = set()  # peers that brought news and are owed an answer (the ack)
        self.beacon_s: float | None = None  # send at least this often (waiting at a rendezvous)

    # -- reading ------------------------------------------------------------------
    @property
    def mine(self) -> dict:
        return self.robots[self.me]

    def lane_owner(self, lane: int) -> str | None:
        return self.lanes[str(lane)]["owner"]

    def lane_done(self, lane: int) -> bool:
        return self.lanes[str(lane)]["stage"] == DONE

    def my_open_lanes(self) -> list[int]:
        return [int(i) for i, e in self.lanes.items() if e["owner"] == self.me and e["stage"] != DONE]

    def released_lanes(self) -> list[int]:
        return [int(i) for i, e in self.lanes.items() if e["owner"] is None and e["stage"] != DONE]

    def tag_owner(self, name: str) -> str | None:
        e = self.tags.get(name)
        return None if e is None or e["stage"] == RELEASED else e["owner"]

    def tag_closed(self, name: str) -> bool:
        e = self.tags.get(name)
        return e is not None and e["stage"] == CLOSED

    def released_tags(self) -> list[tuple[str, list[float]]]:
        return [(n, e["xy"]) for n, e in self.tags.items() if e["stage"] == RELEASED]

    def acked_by(self, peer: str) -> bool:
        """True when ``peer``'s record says it has this robot's latest change."""
        return self.robots[peer]["heard"].get(self.me, 0) >= self.mine["seq"]

    # -- writing (own changes: each bumps this robot's sequence number) -------------
    def bump(self) -> None:
        self.mine["seq"] += 1
        if self.changed is not None and not self.changed.triggered:
            self.changed.succeed()

    def set_lane(self, lane: int, *, owner: Any = "keep", stage: int | None = None, at=None,
                 new_version: bool = False) -> None:
        e = dict(self.lanes[str(lane)])
        if new_version:
            e["ver"] += 1
            e["n"] = 0
        else:
            e["n"] += 1
        if owner != "keep":
            e["owner"] = owner
        if stage is not None:
            e["stage"] = stage
        e["at"] = None if at is None else [float(at[0]), float(at[1])]
        self.lanes[str(lane)] = e
        self.bump()

    def set_tag(self, name: str, *, owner: str | None, stage: int, xy=None, new_version: bool = False,
                prior: dict | None = None) -> None:
        """``prior``: the local search's initialization for the new owner (a JSON-able
        ``TagInit``, ``twin.missions.executive._init_state``), kept only in this version."""
        old = self.tags.get(name)
        ver = 0 if old is None else old["ver"] + (1 if new_version else 0)
        n = 0 if old is None or new_version else old["n"] + 1
        self.tags[name] = {"owner": owner, "ver": ver, "stage": stage, "n": n,
                           "xy": None if xy is None else [float(xy[0]), float(xy[1])]}
        if prior is not None:
            self.tags[name]["prior"] = prior
        self.bump()

    def set_status(self, **fields) -> None:
        """Own record: ``mode``, ``lane``, ``plan``, ``want`` bump the sequence number;
        ``t``, ``xy``, ``soc``, ``speed`` (refreshed before every send) do not."""
        rec = self.mine
        changed = any(k in ("mode", "lane", "plan", "want") and rec.get(k) != v for k, v in fields.items())
        rec.update(fields)
        if changed:
            self.bump()

    # -- merging ------------------------------------------------------------------
    def wire(self) -> dict:
        """The whole ledger as a message payload (JSON-able)."""
        return copy.deepcopy({"topic": TOPIC, "from": self.me, "lanes": self.lanes, "tags": self.tags,
                              "robots": {n: r for n, r in self.robots.items() if r["t"] >= 0 or n == self.me}})

    def merge(self, msg: dict) -> bool:
        """Merge a received ledger; True when anything new came in (and ``news`` fires)."""
        new = False
        for i, e in (msg.get("lanes") or {}).items():
            if i in self.lanes and _lane_key(e) > _lane_key(self.lanes[i]):
                self.lanes[i] = dict(e)
                new = True
        for n, e in (msg.get("tags") or {}).items():
            if n not in self.tags or _tag_key(e) > _tag_key(self.tags[n]):
                self.tags[n] = dict(e)
                new = True
        for n, r in (msg.get("robots") or {}).items():
            if n == self.me or n not in self.robots:
                continue
            old = self.robots[n]
            heard = {k: max(int(v), int(old["heard"].get(k, 0))) for k, v in (r.get("heard") or {}).items()}
            if _robot_key(r) > _robot_key(old):
                new = new or r["seq"] > old["seq"]
                self.robots[n] = {**r, "heard": {**old["heard"], **heard}, "plan": list(r.get("plan") or [])}
                self.mine["heard"][n] = max(self.mine["heard"].get(n, 0), int(r["seq"]))
            else:  # acknowledgements only grow: kept from any copy
                old["heard"] = {**old["heard"], **heard}
        if new and self.news is not None and not self.news.triggered:
            self.news.succeed()
        return new

    def wait_news(self, env) -> simpy.Event:
        """An event fired by the next merge that brings something new."""
        if self.news is None or self.news.triggered:
            self.news = env.event()
        return self.news

    def wait_change(self, env) -> simpy.Event:
        """An event fired by this robot's next own change."""
        if self.changed is None or self.changed.triggered:
            self.changed = env.event()
        return self.changed


def gossip(env, robot, ledger: Ledger, peers: list[str], p: FleetParams):
    """SimPy process: send ``ledger`` to each of ``peers`` (robots this one has a link
    with) over ``robot.radio``: at once after a change or when a peer is owed an answer,
    retried from ``p.retry_s`` (doubling to ``p.period_s``) until the peer acknowledges
    it, and every ``p.period_s`` anyway (docked: changes and answers only); runs until the
    mission ends."""
    last_sent = {q: -math.inf for q in peers}
    sent_seq = {q: -1 for q in peers}
    backoff = {q: p.retry_s for q in peers}
    while True:
        pose, b = robot.vehicle.pose(), robot.battery.state()
        ledger.set_status(t=float(env.now), xy=[float(pose.x_m), float(pose.y_m)], soc=float(b.soc))
        seq = ledger.mine["seq"]
        period = p.period_s if ledger.beacon_s is None else min(p.period_s, ledger.beacon_s)
        docked = ledger.mine["mode"] == "docked"  # listening at the dock: it sends changes and answers only
        next_at = math.inf
        for q in peers:
            acked = ledger.acked_by(q)
            if not acked and sent_seq[q] < seq:  # a change q has not been sent
                due, backoff[q] = env.now, p.retry_s
            elif docked:
                due = math.inf
            else:
                due = last_sent[q] + (period if acked else min(backoff[q], period))
            if q in ledger.owed or due <= env.now:
                retry = not acked and sent_seq[q] == seq
                yield robot.radio.send(q, ledger.wire(), topic=TOPIC)
                if retry:
                    backoff[q] = min(2.0 * backoff[q], p.period_s)
                last_sent[q], sent_seq[q] = env.now, seq
                ledger.owed.discard(q)
                due = math.inf if docked else env.now + (period if acked else min(backoff[q], period))
            next_at = min(next_at, due)
        wake = ledger.wait_news(env) | ledger.wait_change(env)
        yield wake if math.isinf(next_at) else env.timeout(max(next_at - env.now, 0.5)) | wake


def listen(env, robot, ledger: Ledger, on_news=None):
    """SimPy process: merge every fleet message ``robot.radio`` receives (others are
    ignored); a peer that brought something new is owed an answer (the acknowledgement),
    and ``on_news()`` is called (the executive answers requests for work there)."""
    while True:
        msg = yield robot.radio.receive()
        payload = msg.payload
        if isinstance(payload, dict) and payload.get("topic") == TOPIC and ledger.merge(payload):
            src = payload.get("from")
            if src in ledger.robots and src != ledger.me:
                ledger.owed.add(src)
            if on_news is not None:
                on_news()

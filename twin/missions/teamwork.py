"""The executive's shared work: which lane or tag an idle robot takes on next, from what
it has received (``twin.missions.fleet.Ledger``), and how it answers the others.

Lanes are numbered in the order ``twin.missions.coverage.region_lanes`` gives them for
the whole lake (every robot computes the same list from the scenario); at the start each
lane belongs to the robot whose strip holds it (``share_lanes``), as before. An idle
robot (its own lanes done) looks, in this order, for

1. a tag another robot granted it (below: it localizes it from the prior in the grant),
   a lane someone released (it went home early; the rest of the lane from the point it
   reached) or a tag someone released (its last estimate): it claims it and goes;
2. a robot in contact (its record younger than ``fresh_s``) that still plans lanes
   beyond its current one, or holds detected tags queued: it asks (its record's
   ``want``) and waits for the answer; the
   owner grants the tail of its plan, about half the remaining length, by writing those
   lanes to the asker, or, with no lane beyond the one it drives along, the far piece of
   that one's rest (``split_point``: cut where both finish together; the asker asks such
   a robot too, ``splittable``), and always answers (``answered``), so the asker knows
   when nothing is coming; a grant counts once the asker acknowledged it (else the owner
   drives the lane, or past the cut, itself when it gets there). With neither a lane
   to spare nor one to split but holding detected tags it has not started on (its
   record's ``queue``: the others a local search initialized, waiting while it
   localizes one; ``set_queue``), the owner grants the asker the tail of that queue (the
   tags it would reach last) while the asker would start each sooner than the owner:
   d / v + j T < k T for the owner's k-th queued tag and the asker's j-th (d its
   straight-line distance to the tag, T the owner's mean localization time so far,
   else ``tag_s``: ``tag_split``); each tag's entry carries the local search's prior
   (``prior``), from which the asker localizes it (beta-cautious, as the owner would).
   As with lanes, a tag granted and not acknowledged when the owner gets to it is
   taken back (``keeps_tag``), so a lost message never has a tag localized twice;
3. a robot in contact still working (no lane to spare): it stands by where it is (hotel
   load only) for what that robot releases when it runs low or finishes, as long as its
   own budget allows;
4. a robot out of contact still working when last heard of: it goes to meet it at
   the first point of the robot's predicted route (its current lane's end, then its
   planned lanes, straight lines at its speed) it can reach first, beacons every
   ``beacon_s`` there and waits until contact, or ``patience_s`` past the predicted
   arrival, or its battery budget says home (then, in contact, 2 or 3);

and otherwise goes home. It never takes a lane another robot owns unless that robot
granted it, so out of range nothing is done twice; only released work can be claimed
by two robots at once (the larger name keeps it when they hear of each other). A tag
heard nearest a lane a robot out of contact owns and has not searched is left to that
robot (``left_to``).
"""

from __future__ import annotations

import math

from twin.missions.fleet import CLAIMED, CLOSED, DONE, OPEN, RELEASED, STARTED, FleetParams, Ledger

BEACON_S = 5.0  # send period while waiting at a rendezvous


def lane_key(lane) -> tuple:
    """Identity of a lane piece whichever way it is driven."""
    ends = tuple(sorted((tuple(round(v, 6) for v in lane.start_xy), tuple(round(v, 6) for v in lane.end_xy))))
    return (lane.region, lane.lane, ends)


def nearest_on_lane(p, lane) -> tuple[float, float]:
    """The point of ``lane``'s segment nearest point ``p`` (m)."""
    (ax, ay), (bx, by) = lane.start_xy, lane.end_xy
    dx, dy = bx - ax, by - ay
    n = dx * dx + dy * dy
    u = 0.0 if n == 0 else min(1.0, max(0.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / n))
    return (ax + u * dx, ay + u * dy)


class Teammate:
    """One robot's side of the shared work (see the module docstring)."""

    def __init__(self, name: str, robot_names: list[str], lanes: list, owners: list[str], peers: list[str],
                 params: FleetParams | None = None) -> None:
        self.name = name
        self.lanes = lanes  # every robot's, the whole lake
        self.ids = {lane_key(s): i for i, s in enumerate(lanes)}
        self.peers = peers  # robots this one has a radio link with
        self.p = params or FleetParams()
        self.ledger = Ledger(name, dict(enumerate(owners)), robot_names)
        self.ledger.mine["answered"] = {}
        self.answered_seen: dict[str, int] = {}
        self.tried_tags: set[str] = set()  # released tags this robot took on (once each)
        self.met: set[str] = set()  # robots it went to meet (or asked) and did not hear from
        self.granted: dict[int, tuple[str, int]] = {}  # lane -> (asker, own seq of the grant)
        self.granted_tags: dict[str, tuple[str, int]] = {}  # tag -> (asker, own seq of the grant)
        self.ask_after: dict[str, float] = {}  # robot -> when to ask it again (it did not answer, or had none)
        self.cut: tuple[int, tuple[float, float]] | None = None  # (lane, point): the current lane split there

    # ------------------------------------------------------------- lanes of the tour
    def lane_id(self, lane) -> int:
        return self.ids[lane_key(lane)]

    def owns(self, lane) -> bool:
        """This robot's to drive: owned and not done. A lane it granted counts as given
        only once the asker acknowledged the grant; otherwise it takes it back here."""
        i = self.lane_id(lane)
        L = self.ledger
        if L.lane_done(i):
            return False
        owner = L.lane_owner(i)
        if owner != self.name and i in self.granted:
            peer, seq = self.granted.pop(i)
            if owner == peer and L.robots[peer]["heard"].get(self.name, 0) < seq:
                L.set_lane(i, owner=self.name, stage=OPEN, new_version=True)
                return True
        return owner == self.name

    def claim_lane(self, i: int) -> None:
        """Take a released lane."""
        self.ledger.set_lane(i, owner=self.name, stage=OPEN, new_version=True)

    def plan(self, lanes: list) -> None:
        """Own record: the lanes still planned, in tour order (the first is the current one)."""
        ids = [self.lane_id(s) for s in lanes if self.owns(s)]
        self.ledger.set_status(plan=ids, lane=ids[0] if ids else None)

    def started(self, lane, at) -> None:
        self.ledger.set_lane(self.lane_id(lane), stage=STARTED, at=at)

    def finished(self, i: int) -> bool:
        """Lane ``i`` driven to its end: done, if this robot's (True)."""
        if self.ledger.lane_owner(i) != self.name:
            return False
        self.ledger.set_lane(i, stage=DONE)
        return True

    def release(self, current=None, at=None, to=None, tags=()) -> int:
        """Going home early: give up every own lane not done (``current``: the lane being
        driven, from ``at`` toward ``to``) and the claimed tags ``tags`` ((name, xy)).
        Value: the number of lanes released."""
        L = self.ledger
        cur = None if current is None else self.lane_id(current)
        n = 0
        for i in L.my_open_lanes():
            if i == cur and at is not None:
                L.set_lane(i, owner=None, stage=STARTED, at=at, new_version=True)
                L.lanes[str(i)]["to"] = [float(to[0]), float(to[1])]
            else:
                L.set_lane(i, owner=None, stage=OPEN, new_version=True)
            n += 1
        for name, xy in tags:
            if L.tag_owner(name) == self.name and not L.tag_closed(name):
                L.set_tag(name, owner=None, stage=RELEASED, xy=xy, new_version=True)
        L.set_status(plan=[], lane=None, mode="home")
        return n

    # ------------------------------------------------------------- tags
    def tag_mine(self, name: str) -> bool:
        return self.ledger.tag_owner(name) in (None, self.name)

    def claim_tag(self, name: str, xy) -> None:
        L = self.ledger
        e = L.tags.get(name)
        if e is not None and e["owner"] == self.name and e["stage"] == CLAIMED:
            return
        L.set_tag(name, owner=self.name, stage=CLAIMED, xy=xy, new_version=e is not None)

    def close_tag(self, name: str, xy=None) -> None:
        if not self.ledger.tag_closed(name):
            self.ledger.set_tag(name, owner=self.name, stage=CLOSED, xy=xy)

    def left_to(self, name: str, here, now: float) -> str | None:
        """The robot a tag heard at ``here`` (this robot's position) is left to, or None
        when this robot may take it on. A tag nobody has claimed (as far as this robot has
        heard) belongs to the owner of the lane nearest ``here`` while that owner has not
        searched it and is out of contact: its record (the launch plan's at t = 0) older
        than ``fresh_s``. The launch plan's strips, and every grant and release since, are
        claims made before anyone heard the tag. Out of contact two robots would otherwise
        both localize a tag, the one on its own lane, the other passing by (on the way to
        its strip or to meet a robot); in contact, and for ``fresh_s`` after the launch
        (the first messages of a lossy link may take that long), this robot takes it on
        and its claim tells the owner (on the zigbee link, taking it on is worth more:
        the owner with the longer strip is the one that runs out)."""
        L = self.ledger
        if name in L.tags:  # claimed (``tag_mine`` decides), released (anyone's) or closed
            return None
        i = min(range(len(self.lanes)), key=lambda k: math.dist(here, nearest_on_lane(here, self.lanes[k])))
        owner = L.lane_owner(i)
        if owner in (None, self.name) or L.lane_done(i) or now - L.robots[owner]["t"] <= self.p.fresh_s:
            return None
        return owner

    def set_queue(self, names: list[str]) -> None:
        """Own record: the initialized tags waiting to be localized, in this robot's order
        (no entry while there are none). Like the position it goes with the next message
        (within ``period_s``) and changes no sequence number: the fleet's messages go out
        as before, and an asker learns of the queue within a period."""
        rec = self.ledger.mine
        if names:
            rec["queue"] = list(names)
        else:
            rec.pop("queue", None)

    def queued(self, peer: str) -> list[str]:
        """The tags ``peer`` holds initialized and not started on (not another's), as last heard."""
        L = self.ledger
        return [n for n in L.robots[peer].get("queue") or [] if L.tag_owner(n) in (peer, None)
                and not L.tag_closed(n)]

    def queued_anywhere(self) -> bool:
        """A peer holds tags it has initialized and not started on, as last heard (work
        this robot may be granted although it can search for none itself)."""
        return any(self.queued(q) for q in self.peers)

    def keeps_tag(self, name: str) -> bool:
        """Whether to localize queued tag ``name`` on getting to it: yes unless this robot
        granted it and the asker acknowledged the grant; not acknowledged, it takes the
        tag back here (a version up: the asker's copy loses)."""
        if name not in self.granted_tags:
            return True
        L = self.ledger
        peer, seq = self.granted_tags.pop(name)
        if L.tag_owner(name) == peer and not L.tag_closed(name) and L.robots[peer]["heard"].get(self.name, 0) < seq:
            L.set_tag(name, owner=self.name, stage=CLAIMED, xy=L.tags[name]["xy"], new_version=True)
            return True
        return False

    def granted_to_me(self) -> list[tuple[str, dict]]:
        """Tags granted to this robot with a prior, not closed and not taken on yet: (name, prior)."""
        return [(n, e["prior"]) for n, e in self.ledger.tags.items()
                if e["owner"] == self.name and e["stage"] == CLAIMED and e.get("prior") is not None
                and n not in self.tried_tags]

    def tag_split(self, queue: list, asker_xy, asker_speed_mps: float, tag_s: float) -> list[str]:
        """The tail of this robot's ``queue`` ((name, prior mean) in the order it would
        localize them) for an asker at ``asker_xy``: the last tag while the asker would
        start it sooner than this robot, d / v + j T < k T (k: its place in the queue,
        1-based, the one being localized is 0; j: tags granted so far; d the asker's
        straight-line distance to the tag, v its speed; T = ``tag_s``, seconds per
        localization), then the next to last, and so on. Value: the names granted."""
        keep = list(queue)
        out: list[str] = []
        while keep:
            name, xy = keep[-1]
            if math.dist(asker_xy, xy) / asker_speed_mps + len(out) * tag_s >= len(keep) * tag_s:
                break
            out.append(name)
            keep.pop()
        return out

    def my_claimed_tags(self) -> list[str]:
        return [n for n, e in self.ledger.tags.items() if e["owner"] == self.name and e["stage"] == CLAIMED]

    # ------------------------------------------------------------- answering requests
    def split_point(self, here, end, asker_xy, speed_mps: float = 1.0, asker_speed_mps: float = 1.0):
        """Where to cut the rest of a lane, driven from ``here`` to ``end`` at
        ``speed_mps``, for an asker at ``asker_xy`` that drives the far piece from ``end``
        back at ``asker_speed_mps``: both finish together, u R / v1 = (d + (1 - u) R) / v2
        (R = |here end|, d = |asker end|, straight lines), so the cut lies u R from
        ``here`` with u = (R + d) / (R (1 + v2 / v1)). None when the asker's piece,
        (1 - u) R, would be shorter than ``min_split_m``."""
        R, d = math.dist(here, end), math.dist(asker_xy, end)
        if R <= 0:
            return None
        u = (R + d) / (R * (1.0 + asker_speed_mps / speed_mps))
        if (1.0 - u) * R < self.p.min_split_m:
            return None
        return (here[0] + u * (end[0] - here[0]), here[1] + u * (end[1] - here[1]))

    def answer_requests(self, current=None, queue=None) -> list[tuple[str, list[int], list[str]]]:
        """Grant idle askers the tail of this robot's plan (about half of what is left
        beyond the current lane and the next); with nothing beyond the current lane
        ``current`` = (lane id, position, end being driven to), the far piece of its rest
        (``split_point``: the lane's entry says started, from the cut to the end; this
        robot drives to the cut, ``self.cut``); with neither, and ``queue`` = (position,
        [(tag, prior)] in the order this robot would localize them, seconds per
        localization), the tail of that queue (``tag_split``; ``prior`` a JSON-able
        ``TagInit`` whose ``prior_mean`` is the tag's place). Value: (asker, lane ids
        granted, tags granted) per answer."""
        L = self.ledger
        me = L.mine
        out = []
        for peer, rec in L.robots.items():
            if peer == self.name or rec.get("mode") != "idle":
                continue
            want = int(rec.get("want") or 0)
            if want <= me["answered"].get(peer, 0):
                continue
            plan = [i for i in me["plan"] if L.lane_owner(i) == self.name and not L.lane_done(i)]
            spare = plan[1:]
            total = sum(self.lanes[i].length_m for i in plan)
            granted, g_len = [], 0.0
            for i in reversed(spare):
                if g_len + self.lanes[i].length_m > 0.5 * total + 1e-6 and granted:
                    break
                granted.append(i)
                g_len += self.lanes[i].length_m
                if g_len >= 0.5 * total:
                    break
            for i in granted:
                L.set_lane(i, owner=peer, stage=OPEN, new_version=True)
            if not granted and current is not None and self.cut is None and rec.get("xy") is not None:
                i, here, end = current
                m = (self.split_point(here, end, rec["xy"], float(me.get("speed") or 1.0),
                                      float(rec.get("speed") or 1.0)) if plan[:1] == [i] else None)
                if m is not None:
                    L.set_lane(i, owner=peer, stage=STARTED, at=m, new_version=True)
                    L.lanes[str(i)]["to"] = [float(end[0]), float(end[1])]
                    self.cut = (i, m)
                    granted = [i]
            tags: list[str] = []
            if not granted and queue is not None and rec.get("xy") is not None:
                here, items, tag_s = queue
                items = [(n, st) for n, st in items if self.tag_mine(n) and not L.tag_closed(n)]
                tags = self.tag_split([(n, tuple(st["prior_mean"])) for n, st in items], tuple(rec["xy"]),
                                      float(rec.get("speed") or 1.0), tag_s)
                for n, st in items:
                    if n in tags:
                        L.set_tag(n, owner=peer, stage=CLAIMED, xy=here, new_version=n in L.tags,
                                  prior=dict(st, granted_by=self.name))
                self.set_queue([n for n in me.get("queue") or [] if n not in tags])
            me["answered"] = {**me["answered"], peer: want}
            L.set_status(plan=[i for i in plan if i not in granted])
            L.bump()
            for i in granted:
                self.granted[i] = (peer, L.mine["seq"])
            for n in tags:
                self.granted_tags[n] = (peer, L.mine["seq"])
            out.append((peer, granted, tags))
        return out

    def released_work(self) -> bool:
        """Released lanes or tags this robot could take on (a reason to stop waiting)."""
        L = self.ledger
        return bool(L.released_lanes()) or any(n not in self.tried_tags for n, _ in L.released_tags())

    def answered(self, peer: str) -> bool:
        """True once ``peer``'s record answers this robot's latest request."""
        want = int(self.ledger.mine.get("want") or 0)
        return int((self.ledger.robots[peer].get("answered") or {}).get(self.name, 0)) >= want > 0

    # ------------------------------------------------------------- what an idle robot does next
    def fresh(self, peer: str, now: float) -> bool:
        """Heard from ``peer`` (its own record, direct or relayed) within ``fresh_s``."""
        rec = self.ledger.robots[peer]
        return rec["t"] >= 0 and not rec.get("launch") and now - rec["t"] <= self.p.fresh_s

    def planned(self, peer: str) -> list[int]:
        """The lanes ``peer`` still planned (its current one first), as last heard."""
        L = self.ledger
        return [i for i in L.robots[peer].get("plan") or [] if L.lane_owner(i) == peer and not L.lane_done(i)]

    def spare_lanes(self, peer: str) -> list[int]:
        """The lanes ``peer`` planned beyond its current one, as last heard."""
        L = self.ledger
        plan = [i for i in L.robots[peer].get("plan") or [] if L.lane_owner(i) == peer and not L.lane_done(i)]
        return plan[1:]

    def splittable(self, peer: str, here) -> bool:
        """``peer``, as last heard, drives along its last lane (toward its record's
        ``to``) with enough of it left to split for this robot at ``here`` (``split_point``)."""
        plan, rec = self.planned(peer), self.ledger.robots[peer]
        if len(plan) != 1 or rec.get("xy") is None:
            return False
        if rec.get("to") is None or rec.get("lane") != plan[0]:  # not driving along it
            return False
        return self.split_point(tuple(rec["xy"]), tuple(rec["to"]), here, float(rec.get("speed") or 1.0),
                                float(self.ledger.mine.get("speed") or 1.0)) is not None

    def next_job(self, here, now: float, route_m, speed_mps: float):
        """What to do next: ("lane", id, from_xy, to_xy), ("prior", tag, prior: granted with
        the owner's initialization), ("tag", name, xy: released), ("ask", peer),
        ("meet", peer, xy, until_s) or None (go home). ``route_m(a, b)``: water distance."""
        L = self.ledger
        mine = [i for i in L.my_open_lanes()]
        cands = []
        for i in mine + L.released_lanes():
            e, s = L.lanes[str(i)], self.lanes[i]
            if e["stage"] == STARTED and e.get("at") is not None:  # released from, or split at, ``at``
                a, b = tuple(e["at"]), tuple(e.get("to") or s.end_xy)
                if e["owner"] is not None and route_m(here, b) < route_m(here, a):
                    a, b = b, a
            else:
                a, b = ((s.start_xy, s.end_xy) if math.dist(here, s.start_xy) <= math.dist(here, s.end_xy)
                        else (s.end_xy, s.start_xy))
            d = route_m(here, a)
            if math.isfinite(d):
                cands.append((i not in mine, d, i, a, b))
        if cands and not min(cands)[0]:  # own lanes first
            _, _, i, a, b = min(cands)
            return ("lane", i, a, b)
        granted = [(math.dist(here, st["prior_mean"]), n, st) for n, st in self.granted_to_me()]
        if granted:  # then tags granted to it, nearest first (the prior's mean may lie off the water)
            _, n, st = min(granted, key=lambda t: t[:2])
            return ("prior", n, st)
        if cands:
            _, _, i, a, b = min(cands)
            return ("lane", i, a, b)
        tags = [(route_m(here, tuple(xy)), n, xy) for n, xy in L.released_tags()
                if n not in self.tried_tags and xy is not None]
        self.tried_tags.update(n for d, n, _ in tags if not math.isfinite(d))  # never to be reached from here
        tags = [t for t in tags if math.isfinite(t[0])]
        if tags:
            _, n, xy = min(tags)
            return ("tag", n, tuple(xy))
        working = [q for q in self.peers if L.robots[q].get("mode") == "work" and (self.planned(q) or self.queued(q))]
        live = [q for q in working if self.fresh(q, now) and now >= self.ask_after.get(q, 0.0)
                and (self.spare_lanes(q) or self.splittable(q, here) or self.queued(q))]
        if live:
            q = max(live, key=lambda q: sum(self.lanes[i].length_m for i in self.spare_lanes(q)))
            return ("ask", q)
        busy = [q for q in working if self.fresh(q, now)]
        if busy:  # nothing to take yet: stand by in contact for what it releases
            return ("wait", busy[0])
        for q in sorted(working, key=lambda q: -L.robots[q]["t"]):
            if q in self.met:
                continue
            meet = self.rendezvous(q, here, now, route_m, speed_mps)
            if meet is not None:
                return ("meet", q) + meet
        return None

    def predicted_route(self, peer: str) -> list[tuple[tuple[float, float], float]]:
        """``peer``'s route as last heard: (point, predicted time) at its current lane's
        end and each planned lane's ends, straight lines at its speed."""
        rec = self.ledger.robots[peer]
        speed = float(rec.get("speed") or 1.0)
        t, here = float(rec["t"]), tuple(rec["xy"])
        out = []
        for k, i in enumerate(rec.get("plan") or []):
            s = self.lanes[i]
            if k == 0:  # the current lane: heading to whichever end is farther along
                pts = [s.end_xy if math.dist(here, s.start_xy) <= math.dist(here, s.end_xy) else s.start_xy]
            else:
                near = s.start_xy if math.dist(here, s.start_xy) <= math.dist(here, s.end_xy) else s.end_xy
                pts = [near, s.end_xy if near == s.start_xy else s.start_xy]
            for p in pts:
                t += math.dist(here, p) / speed
                here = p
                out.append((p, t))
        return out

    def rendezvous(self, peer, here, now, route_m, speed_mps):
        """(point, wait-until time) of the first point of ``peer``'s predicted route this
        robot reaches before it, else its last; None without a known route."""
        route = self.predicted_route(peer)
        if not route:
            return None
        for p, t in route:
            d = route_m(here, p)
            if math.isfinite(d) and now + d / speed_mps <= t:
                return p, t + self.p.patience_s
        # the prediction (no stops for detections) says it is done: a robot is never ahead of it, so it is
        # somewhere on the route still; the middle of it is the guess
        p, _ = route[len(route) // 2]
        d = route_m(here, p)
        if not math.isfinite(d):
            return None
        return p, now + d / speed_mps + self.p.patience_s

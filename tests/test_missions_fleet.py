"""Shared work in the multi-robot executive: what travels over the links, who takes what."""

from __future__ import annotations

import functools
import math

import pytest

from twin import world
from twin.missions.coverage import Lane, share_lanes
from twin.missions.fleet import CLAIMED
from twin.missions.teamwork import Teammate
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.scenario.loader import parse_override

SMALL = "tests/data/two_boats_small.yaml"
NO_BOAT_LINK = "comms.links=[{a: boat1, b: base, kind: wifi}, {a: boat2, b: base, kind: wifi}]"  # reports only


@functools.lru_cache(maxsize=None)
def _run(*overrides):
    s = load_scenario(SMALL, overrides=[parse_override(o) for o in overrides])
    sink = ListSink()
    summary = world.run(s, telemetry=Telemetry([sink]))
    return s, summary, sink.records


def _lanes_done(records):
    return [(r["robot"], r["lane"]) for r in records if r["kind"] == "lane"]


def _strips(s):
    """Lane index -> the robot whose strip it is at the start (as the executive numbers them)."""
    from twin.missions import coverage as C
    from twin.physics.navigation import CLEARANCE_M, WaterMap
    from twin.scenario import lake_polygon

    p = s.mission.settings
    water = WaterMap(lake_polygon(s), clearance_m=CLEARANCE_M + p.shore_margin_m).water
    lanes = C.region_lanes(water, p.regions, C.lane_spacing_m(p.detection_range_m, p.lane_overlap))
    names = [r.name for r in s.robots]
    return {i: names[k] for k in range(len(names)) for i, ln in enumerate(lanes)
            if ln in share_lanes(lanes, k, len(names))}


def _soc_after(records, robot, t):
    """The state of charge of ``robot``'s first battery record after time ``t``."""
    return next(r["soc"] for r in records if r["kind"] == "battery" and r["robot"] == robot and r["t_s"] > t)


def test_the_early_finisher_takes_over_the_others_unsearched_lane():
    s, summary, records = _run()
    strip = _strips(s)
    done = _lanes_done(records)
    assert sorted(i for _, i in done) == sorted(strip)  # every lane searched, none twice
    taken = [i for robot, i in done if robot == "boat2" and strip[i] == "boat1"]
    assert taken, done  # boat2 searched a lane of boat1's strip ...
    log = [r["text"] for r in records if r["kind"] == "log"]
    assert any(t.startswith("boat1: grants boat2") for t in log)  # ... that boat1 granted it
    # the tag on that lane was found and localized by boat2
    assert summary["tags"]["c"]["localized"]
    assert [r["robot"] for r in summary["localization"] if r["tag"] == "c" and r["status"] == "localized"] == ["boat2"]
    for name, r in summary["robots"].items():
        m = r["messages"]
        assert m["sent"] == m["delivered"] + m["dropped"] and m["delivered"] > 10, (name, m)
        assert r["distance_m"] > 1000 and r["returned_home"] is True
    # nobody docked while a lane was left for it: a lane finished after a robot docked was
    # another robot's, from its strip or granted to it before then
    granted = {}  # lane -> (time, robot it was granted to)
    for x in records:
        if x["kind"] == "log" and ": grants " in x["text"]:
            who, rest = x["text"].split(": grants ", 1)
            to = rest.split(" ", 1)[0]
            for i in rest[rest.rindex("(") + 1: rest.rindex(")")].split(","):
                granted[int(i)] = (x["t_s"], to)
    for name, r in summary["robots"].items():
        for x in records:
            if x["kind"] == "lane" and x["t_s"] > r["docked_s"]:
                owner = granted.get(x["lane"], (0.0, strip[x["lane"]]))
                assert x["robot"] != name and owner[1] == x["robot"] and owner[0] < r["docked_s"], (name, x)


def test_without_a_link_no_robot_acts_on_what_it_never_received():
    s, summary, records = _run(NO_BOAT_LINK)
    strip = _strips(s)
    for robot, i in _lanes_done(records):  # each stays on its own strip: no grant could arrive
        assert strip[i] == robot
    log = [r["text"] for r in records if r["kind"] == "log"]
    assert not any("grants" in t or "shared work" in t for t in log)
    msgs = [r for r in records if r["kind"] == "message"]
    assert msgs and all(r["dst"] == "base" and r["topic"] == "status" for r in msgs)  # nothing between the boats
    # boat1 claimed and localized every tag, yet boat2, which never heard of it, took on
    # at least one of them itself (it scans for every tag it does not know to be taken)
    by = {(r["robot"], r["tag"]) for r in summary["localization"]}
    detections = {(r["robot"], r["tag"]) for r in records if r["kind"] == "detection"}
    assert any(robot == "boat2" for robot, _ in detections | by)


def test_a_docked_robot_draws_nothing_unless_the_scenario_says_so():
    s, summary, records = _run(NO_BOAT_LINK)
    b2 = summary["robots"]["boat2"]
    assert b2["docked_s"] is not None and summary["sim_time_s"] - b2["docked_s"] > 600  # docked early
    soc_docked = _soc_after(records, "boat2", b2["docked_s"])
    assert b2["battery_soc_end"] == pytest.approx(soc_docked, abs=1e-9)
    reports = [r for r in records if r["kind"] == "message" and r["src"] == "boat2"]
    assert reports and not [r for r in reports if r["t_s"] > b2["docked_s"]]  # switched off: no reports either
    s20, summary20, records20 = _run(NO_BOAT_LINK, "robots[1].power.docked_w=20")
    r20 = summary20["robots"]["boat2"]
    assert r20["docked_s"] == pytest.approx(b2["docked_s"])  # the same mission up to the dock
    dt = summary20["sim_time_s"] - r20["docked_s"]
    drop_wh = (_soc_after(records20, "boat2", r20["docked_s"]) - r20["battery_soc_end"]) * 380.0
    assert drop_wh == pytest.approx(20.0 * dt / 3600.0, rel=0.05)


def test_a_docked_robot_comes_back_out_for_work_released_later():
    """boat2 docks next to boat1, which went home at its reserve with lanes left while boat2
    was out of contact: at the dock boat2 hears the release, leaves and searches them."""
    s = load_scenario("tests/data/two_boats_undock.yaml")
    sink = ListSink()
    summary = world.run(s, telemetry=Telemetry([sink]))
    records = sink.records
    log = [(r["t_s"], r["text"]) for r in records if r["kind"] == "log"]
    t_release = next(t for t, x in log if x.startswith("boat1: releases"))
    homes = [(r["t_s"], r["text"]) for r in records if r["kind"] == "log" and r["text"].startswith("boat2: home with")]
    t_out = next(t for t, x in log if x.startswith("boat2: shared work (leaves the dock"))
    assert t_release < homes[0][0] <= t_out  # released before boat2 docked; it heard of it at the dock
    assert len(homes) == 2  # docked, out again, docked again
    later = [r for r in records if r["kind"] == "lane" and r["robot"] == "boat2" and r["t_s"] > t_out]
    strip = _strips(s)
    assert later and all(strip[r["lane"]] == "boat1" for r in later)  # boat1's released lanes
    assert summary["tags_localized"] == 3
    assert summary["robots"]["boat2"]["docked_s"] == pytest.approx(homes[1][0])


def test_out_of_contact_a_tag_beside_the_others_unsearched_lane_is_left_to_it():
    """On the 20 m link the boats never hear each other: boat2, on its way to meet boat1
    after its own lanes, hears tag a beside a lane of boat1's strip (boat1 has searched it
    by then, but boat2 cannot know) and leaves it to boat1: every tag is localized once
    (without the rule boat2 localized a a second time). Whether tag c (4.5 m deep, heard
    only close) is localized at all depends on its local search's prior, not on this rule."""
    s, summary, records = _run("comms.links[0].kind=low_power")
    assert not [r for r in records if r["kind"] == "message" and r["delivered"]]  # never in contact
    log = [r["text"] for r in records if r["kind"] == "log"]
    left = [t for t in log if t.startswith("boat2: a heard at") and t.endswith("left to boat1")]
    assert left, log
    localized = [(r["robot"], r["tag"]) for r in summary["localization"] if r["status"] == "localized"]
    tags = sorted(t for _, t in localized)
    assert tags == sorted(set(tags)) and {"a", "b"} <= set(tags), localized  # none twice
    assert ("boat1", "a") in localized


def test_an_owner_on_its_last_lane_splits_the_rest_of_it_for_an_idle_asker():
    """boat1 (0.35 m/s) is a third of the way along its only lane when boat2 is done with
    its own at the far end: boat1 cuts the rest where both finish together and stops
    there; boat2 searches the far piece (with tag a on it) and marks the lane done."""
    s = load_scenario("tests/data/two_boats_split.yaml")
    sink = ListSink()
    summary = world.run(s, telemetry=Telemetry([sink]))
    records = sink.records
    grant = next(r for r in records if r["kind"] == "log" and r["text"].startswith("boat1: grants boat2 1 lane(s) (0)"))
    assert "the rest of the one it is on beyond" in grant["text"]
    cut_x = float(grant["text"].rsplit("(", 1)[1].split(",")[0])
    b1 = [r for r in records if r["kind"] == "pose" and r["robot"] == "boat1" and r["t_s"] <= grant["t_s"]][-1]
    assert b1["true_xy_m"][0] + 100.0 < cut_x < 1100.0  # ahead of boat1, short of the far end
    # boat1 turned for home near the cut, boat2 kept east of it (the far piece only)
    home = next(r for r in records if r["kind"] == "phase" and r["robot"] == "boat1" and r["phase"] == "return home")
    at_home_turn = [r for r in records if r["kind"] == "pose" and r["robot"] == "boat1" and r["t_s"] <= home["t_s"]][-1]
    assert abs(at_home_turn["true_xy_m"][0] - cut_x) < 15.0
    b2_home = next(r for r in records if r["kind"] == "phase" and r["robot"] == "boat2" and r["phase"] == "return home")
    assert b2_home["detail"] == "every listed tag localized, given up or another robot's"  # why it went home
    b2 = [r["true_xy_m"][0] for r in records if r["kind"] == "pose" and r["robot"] == "boat2"
          and grant["t_s"] < r["t_s"] < b2_home["t_s"]]
    assert b2 and min(b2) > cut_x - 25.0, (min(b2), cut_x)
    assert _lanes_done(records) == [("boat2", 1), ("boat2", 0)]  # each lane once: the piece's finisher says so
    assert [r["robot"] for r in summary["localization"] if r["tag"] == "a" and r["status"] == "localized"] == ["boat2"]
    assert summary["tags_localized"] == 2


def _queue_run(grants: bool):
    s = load_scenario("tests/data/two_boats_queue.yaml")
    sink = ListSink()
    if grants:
        summary = world.run(s, telemetry=Telemetry([sink]))
    else:  # the executive before tag grants: the owner answers with none
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(Teammate, "tag_split", lambda self, *a, **k: [])
            summary = world.run(s, telemetry=Telemetry([sink]))
    return summary, sink.records


def test_an_idle_robot_localizes_detected_tags_the_owner_hands_it_with_their_priors():
    """boat1's local search initializes four tags at once; boat2, done with its lane and
    nothing to get, stood by while boat1 localized all four. Now boat1 hands it the two it
    would reach last and boat2 localizes them from boat1's priors (no search of its own):
    each tag localized once, and both boats home sooner."""
    before, rec0 = _queue_run(False)
    after, rec1 = _queue_run(True)
    log0 = [r["text"] for r in rec0 if r["kind"] == "log"]
    init = next(t for t in log0 if t.startswith("boat1: four-path from"))
    assert init.endswith("4 tag(s) heard, 4 initialized")  # boat1 holds three queued while it localizes one
    assert any(t.startswith("boat2: shared work (standing by for boat1") for t in log0)
    assert {r["robot"] for r in before["localization"]} == {"boat1"}  # boat2 localized nothing before
    log = [r["text"] for r in rec1 if r["kind"] == "log"]
    hand = next(t for t in log if t.startswith("boat1: hands boat2"))
    handed = sorted(hand.split(": ")[2].split(" (")[0].split(", "))
    assert len(handed) == 2, hand
    localized = {r["tag"]: r["robot"] for r in after["localization"] if r["status"] == "localized"}
    assert sorted(r["tag"] for r in after["localization"] if r["status"] == "localized") == ["a", "b", "c", "d"]
    assert len(after["localization"]) == 4  # each tag tried once, by one robot
    assert sorted(t for t, robot in localized.items() if robot == "boat2") == handed
    assert not [t for t in log if t.startswith("boat2: four-path")]  # from boat1's priors, no search of its own
    for t in handed:
        assert any(x.startswith(f"boat1: {t}: left to boat2") for x in log)  # it had the acknowledgement
    assert after["sim_time_s"] < before["sim_time_s"] - 600.0  # both docked more than 10 min sooner
    assert max(r["docked_s"] for r in after["robots"].values()) == pytest.approx(after["sim_time_s"])


# ------------------------------------------------------------------ the ledger and its protocol
def _team(name, lanes, owners):
    return Teammate(name, ["a", "b"], lanes, owners, [q for q in ("a", "b") if q != name])


LANES = [Lane((0.0, 20.0 * k), (500.0, 20.0 * k), k) for k in range(6)]


def test_a_claim_is_known_only_once_it_is_received():
    a, b = _team("a", LANES, ["a"] * 3 + ["b"] * 3), _team("b", LANES, ["a"] * 3 + ["b"] * 3)
    a.claim_tag("carp", (10.0, 10.0))
    assert a.ledger.tags["carp"]["stage"] == CLAIMED and not b.ledger.tags
    assert b.tag_mine("carp")  # b never received it (the message was dropped): it may take the tag on
    msg = a.ledger.wire()
    assert b.ledger.merge(msg) and not b.tag_mine("carp")
    assert not b.ledger.merge(msg)  # a repeat brings nothing new
    assert b.ledger.mine["heard"]["a"] == a.ledger.mine["seq"]  # and b's next message acknowledges it


def test_merges_commute_and_a_tag_once_closed_stays_closed():
    owners = ["a"] * 3 + ["b"] * 3
    a, b, c1, c2 = (_team(n, LANES, owners) for n in ("a", "b", "a", "a"))
    a.claim_tag("t", (0.0, 0.0))
    b.claim_tag("t", (1.0, 1.0))  # concurrent claims out of range
    b.close_tag("t", (1.0, 1.0))
    a.ledger.set_lane(0, stage=2)
    ma, mb = a.ledger.wire(), b.ledger.wire()
    c1.ledger.merge(ma), c1.ledger.merge(mb)
    c2.ledger.merge(mb), c2.ledger.merge(ma)
    assert c1.ledger.tags == c2.ledger.tags and c1.ledger.lanes == c2.ledger.lanes
    assert c1.ledger.tag_closed("t") and c1.ledger.lane_done(0)


def test_lanes_change_hands_only_by_a_grant_that_was_acknowledged():
    owners = ["a"] * 6 + []
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    a.plan(LANES)  # a plans all six, the first is its current lane
    b.ledger.set_status(mode="idle", want=1)
    a.ledger.merge(b.ledger.wire())
    (asker, granted, tags), = a.answer_requests()
    assert tags == []
    assert asker == "b" and granted and 0 not in granted  # never the lane it is on
    assert sum(LANES[i].length_m for i in granted) <= 0.5 * 6 * 500.0 + 1e-6
    assert b.ledger.my_open_lanes() == []  # b has not received the grant: nothing to do yet
    b.ledger.merge(a.ledger.wire())
    assert sorted(b.ledger.my_open_lanes()) == sorted(granted) and b.answered("a")
    # a's copy of b's record does not acknowledge the grant yet: reaching that lane, a takes it back
    lane = LANES[granted[0]]
    assert a.owns(lane)
    # had b acknowledged it, a would have left it to b
    a2, b2 = _team("a", LANES, owners), _team("b", LANES, owners)
    a2.plan(LANES)
    b2.ledger.set_status(mode="idle", want=1)
    a2.ledger.merge(b2.ledger.wire())
    (_, g2, _), = a2.answer_requests()
    b2.ledger.merge(a2.ledger.wire())
    a2.ledger.merge(b2.ledger.wire())  # b's record now says it has a's grant
    assert not a2.owns(LANES[g2[0]])


def test_the_rest_of_the_current_lane_is_split_where_both_finish_together():
    owners = ["a"] * 6
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    a.plan(LANES[:1])  # a is on its last lane, 0, driving from x = 0 to x = 500
    a.ledger.set_status(t=100.0, xy=[100.0, 0.0], speed=1.0, to=[500.0, 0.0])
    b.ledger.set_status(t=100.0, xy=[500.0, 30.0], speed=1.0, mode="idle", want=1)
    b.ledger.merge(a.ledger.wire())
    assert b.splittable("a", (500.0, 30.0)) and not b.splittable("a", (100.0, 0.0))  # from behind a: no
    a.ledger.merge(b.ledger.wire())
    assert a.answer_requests((0, (100.0, 0.0), (500.0, 0.0))) == [("b", [0], [])]
    i, m = a.cut
    assert i == 0 and m == pytest.approx((100.0 + 0.5 * (400.0 + 30.0), 0.0))  # 315 m along: 215 s each
    b.ledger.merge(a.ledger.wire())
    assert b.next_job((500.0, 30.0), 200.0, lambda p, q: math.dist(p, q), 1.0) == ("lane", 0, (500.0, 0.0), m)
    assert a.owns(LANES[0])  # b's acknowledgement has not come back: a drives on past the cut itself
    assert a.split_point((100.0, 0.0), (500.0, 0.0), (500.0, 30.0), 1.0, 3.0)[0] == pytest.approx(207.5)  # fast
    assert a.split_point((100.0, 0.0), (500.0, 0.0), (500.0, 30.0), 1.0, 0.3) is None  # slow: a 69 m piece


def _prior(name, xy, r=30.0):
    """A local search's initialization of tag ``name`` at ``xy`` (as ``executive._init_state`` writes it)."""
    return {"tag": name, "frequency_mhz": 48.0, "points_xy_m": [], "reason": "",
            "circle": {"center_xy_m": list(xy), "radius_m": r, "rms_m": 1.0, "n_points": 8, "method": "detections"},
            "prior_mean": list(xy), "prior_cov": [[(r / 3) ** 2, 0.0], [0.0, (r / 3) ** 2]]}


def test_the_tail_of_the_queue_goes_to_the_asker_while_it_would_start_each_tag_sooner():
    a = _team("a", LANES, ["a"] * 6)
    q = [(f"t{k}", (100.0 + k, 0.0)) for k in range(1, 6)]  # five queued behind the one being localized
    # beside the tags: the last three (k = 5, 4, 3 start at 5T, 4T, 3T; the asker at ~0, T, 2T); it keeps two
    assert a.tag_split(q, (100.0, 10.0), 1.0, 600.0) == ["t5", "t4", "t3"]
    # 700 s away: d/v + jT < kT for j = 0, 1 only
    assert a.tag_split(q, (800.0, 0.0), 1.0, 600.0) == ["t5", "t4"]
    assert a.tag_split(q[:1], (100.0, 10.0), 1.0, 600.0) == ["t1"]  # all but the one it is on
    assert a.tag_split(q[:1], (800.0, 0.0), 1.0, 600.0) == []  # it gets there first itself
    assert a.tag_split([], (100.0, 10.0), 1.0, 600.0) == []


def test_detected_tags_change_hands_with_their_prior_only_by_a_grant_that_was_acknowledged():
    owners = ["a"] * 6
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    a.plan(LANES[:1])  # a is on its last lane: none to spare
    for name in ("t1", "t2", "t3"):
        a.claim_tag(name, (300.0, 5.0))  # where its local search heard them
    a.set_queue(["t2", "t3"])  # t1 being localized, t2 and t3 waiting
    b.ledger.set_status(t=10.0, xy=[400.0, 40.0], speed=1.0)
    a.ledger.set_status(t=10.0, xy=[300.0, 5.0], speed=1.0)
    b.ledger.merge(a.ledger.wire())
    assert b.queued("a") == ["t2", "t3"] and not b.tag_mine("t2")
    assert b.next_job((400.0, 40.0), 20.0, lambda p, q: math.dist(p, q), 1.0) == ("ask", "a")  # nothing else to do
    b.ledger.set_status(mode="idle", want=1)
    a.ledger.merge(b.ledger.wire())
    queue = ((300.0, 5.0), [("t2", _prior("t2", (305.0, 0.0))), ("t3", _prior("t3", (320.0, -4.0)))], 600.0)
    assert a.answer_requests(None, queue) == [("b", [], ["t3"])]  # the one it would reach last
    assert a.ledger.mine["queue"] == ["t2"] and a.ledger.tags["t3"]["owner"] == "b"
    assert a.ledger.tags["t3"]["xy"] == [300.0, 5.0]  # where it was heard, on the water
    assert b.granted_to_me() == []  # not received yet
    b.ledger.merge(a.ledger.wire())
    assert b.answered("a") and b.tag_mine("t3") and not b.tag_mine("t2")
    (name, prior), = b.granted_to_me()
    assert name == "t3" and prior["prior_mean"] == [320.0, -4.0] and prior["granted_by"] == "a"
    assert b.next_job((400.0, 40.0), 30.0, lambda p, q: math.dist(p, q), 1.0) == ("prior", "t3", prior)
    assert a.keeps_tag("t2") and a.keeps_tag("t1")  # its own, never granted
    # a reaches t3 before b's acknowledgement came back: a takes it back, and b's copy loses
    assert a.keeps_tag("t3") and a.ledger.tags["t3"]["owner"] == "a"
    b.ledger.merge(a.ledger.wire())
    assert not b.tag_mine("t3") and b.granted_to_me() == []
    # acknowledged, it stays b's
    a2, b2 = _team("a", LANES, owners), _team("b", LANES, owners)
    a2.plan(LANES[:1])
    a2.claim_tag("t3", (300.0, 5.0))
    a2.set_queue(["t3"])
    b2.ledger.set_status(t=10.0, xy=[310.0, 10.0], speed=1.0, mode="idle", want=1)
    a2.ledger.merge(b2.ledger.wire())
    assert a2.answer_requests(None, ((300.0, 5.0), [("t3", _prior("t3", (320.0, -4.0)))], 600.0)) == [
        ("b", [], ["t3"])]
    b2.ledger.merge(a2.ledger.wire())
    a2.ledger.merge(b2.ledger.wire())  # b's record now says it has a's grant
    assert not a2.keeps_tag("t3") and a2.ledger.tags["t3"]["owner"] == "b"


def test_an_owner_with_lanes_to_spare_grants_lanes_not_tags():
    owners = ["a"] * 6
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    a.plan(LANES)
    a.claim_tag("t2", (0.0, 0.0))
    a.set_queue(["t2"])
    b.ledger.set_status(t=10.0, xy=[0.0, 10.0], speed=1.0, mode="idle", want=1)
    a.ledger.merge(b.ledger.wire())
    (_, lanes, tags), = a.answer_requests(None, ((0.0, 0.0), [("t2", _prior("t2", (5.0, 0.0)))], 600.0))
    assert lanes and tags == [] and a.ledger.tags["t2"]["owner"] == "a"


def test_a_robot_going_home_early_releases_the_rest_of_its_lane():
    owners = ["a"] * 6
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    assert b.next_job((500.0, 100.0), 100.0, lambda p, q: 0.0, 1.0) is None  # nothing of b's, a not heard
    a.claim_tag("t", (9.0, 9.0))
    n = a.release(LANES[1], (200.0, 20.0), LANES[1].end_xy, tags=[("t", (5.0, 5.0))])
    assert n == 6
    b.ledger.merge(a.ledger.wire())
    assert b.next_job((500.0, 100.0), 100.0, lambda p, q: abs(p[0] - q[0]) + abs(p[1] - q[1]), 1.0) == (
        "lane", 5, (500.0, 100.0), (0.0, 100.0))  # the nearest released lane, from its nearer end
    job = b.next_job((200.0, 20.0), 100.0, lambda p, q: 0.0 if p == q else 1e3, 1.0)
    assert job == ("lane", 1, (200.0, 20.0), LANES[1].end_xy)  # the rest of lane 1, from the point a reached
    for i in range(6):
        b.ledger.set_lane(i, stage=2)
    assert b.next_job((0.0, 0.0), 100.0, lambda p, q: 1.0, 1.0) == ("tag", "t", (5.0, 5.0))  # then its tag


def test_a_tag_is_left_to_the_owner_of_the_nearest_unsearched_lane_only_out_of_contact():
    owners = ["a"] * 3 + ["b"] * 3  # lanes at y = 0, 20, ..., 100
    a, b = _team("a", LANES, owners), _team("b", LANES, owners)
    assert b.left_to("t", (250.0, 22.0), 1000.0) == "a"  # beside a's lane 1; a never heard: its strip
    assert b.left_to("t", (250.0, 78.0), 1000.0) is None  # beside b's own lane 4
    assert b.left_to("t", (900.0, 30.0), 1000.0) == "a"  # past the lane's end: nearest is still lane 1
    a.ledger.set_status(t=990.0, xy=[0.0, 0.0])
    b.ledger.merge(a.ledger.wire())
    assert b.left_to("t", (250.0, 22.0), 1000.0) is None  # in contact: b takes it on, its claim tells a
    assert b.left_to("t", (250.0, 22.0), 990.0 + b.p.fresh_s + 1.0) == "a"  # out of contact again
    a.ledger.set_lane(1, stage=2)  # a searched lane 1 (and b receives that)
    b.ledger.merge(a.ledger.wire())
    assert b.left_to("t", (250.0, 22.0), 2000.0) is None
    a.release()  # a goes home: its lanes and tags are anyone's
    b.ledger.merge(a.ledger.wire())
    assert b.left_to("t", (250.0, 42.0), 2000.0) is None
    b0 = _team("b", LANES, owners)
    b0.ledger.robots["a"].update(t=0.0, launch=True)  # the launch plan, as the executive gives it
    assert b0.left_to("t", (250.0, 22.0), 200.0) is None  # within fresh_s of the launch: presumed in contact
    assert b0.left_to("t", (250.0, 22.0), 400.0) == "a"
    c = _team("b", LANES, owners)
    a2 = _team("a", LANES, owners)
    a2.claim_tag("t", (250.0, 22.0))
    c.ledger.merge(a2.ledger.wire())
    assert c.left_to("t", (250.0, 22.0), 1e4) is None and not c.tag_mine("t")  # a claim decides, not the lanes


def test_the_protocol_runs_over_the_hardware_udp_radio():
    """Two ledgers gossip over real UDP sockets (``hardware.udp_radio``) in a wall-clock
    env: a claim reaches the peer, and the peer's answer acknowledges it."""
    from types import SimpleNamespace

    from hardware.bridge import Bridge, realtime_env
    from hardware.rig import RadioRig
    from hardware.udp_radio import UdpRadio
    from twin.devices import BatteryState, Pose
    from twin.missions.fleet import FleetParams, gossip, listen

    env = realtime_env(factor=0.01)
    bridge = Bridge(env)
    try:
        ra = UdpRadio(bridge, "a", RadioRig(address="127.0.0.1:0"))
        rb = UdpRadio(bridge, "b", RadioRig(address="127.0.0.1:0", peers={"a": "%s:%d" % ra.address}))
        ra.peers["b"] = rb.address
        owners = ["a"] * 3 + ["b"] * 3
        teams = {"a": _team("a", LANES, owners), "b": _team("b", LANES, owners)}
        for name, radio in (("a", ra), ("b", rb)):
            robot = SimpleNamespace(radio=radio, vehicle=SimpleNamespace(pose=lambda: Pose(1.0, 2.0, 0.0, 0.0)),
                                    battery=SimpleNamespace(state=lambda: BatteryState(0.8, 15.0, 40.0, 10.0)))
            L = teams[name].ledger
            env.process(gossip(env, robot, L, [q for q in teams if q != name], FleetParams()))
            env.process(listen(env, robot, L))
        teams["a"].claim_tag("carp", (3.0, 4.0))
        env.run(until=30.0)  # 0.3 s of wall time
    finally:
        bridge.close()
    assert not teams["b"].tag_mine("carp") and teams["b"].ledger.tags["carp"]["xy"] == [3.0, 4.0]
    assert teams["a"].ledger.acked_by("b") and teams["b"].ledger.acked_by("a")
    assert ra.sent >= 1 and rb.received >= 1

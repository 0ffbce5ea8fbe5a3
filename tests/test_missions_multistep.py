"""MULTI-STEP in the world (twin.missions.multistep): the summary's per-robot report, the
rendezvous, and that what a robot's estimate uses is what it took or was delivered."""

import math
from pathlib import Path

import pytest

from twin.scenario import load_scenario
from twin.world import World

SCEN = Path(__file__).resolve().parents[1] / "scenarios" / "whatif" / "lake_staring_multistep.yaml"


def _run(overrides=()):
    from twin.scenario import parse_override

    sc = load_scenario(str(SCEN), overrides=[parse_override(o) for o in overrides])
    world = World(sc)
    delivered = []  # (t_s, dst, record ids), seen at the network, not by the controller
    net = world.network
    original = net._deliver

    def deliver(msg, latency):
        yield from original(msg, latency)
        p = msg.payload
        if isinstance(p, dict) and "records" in p:
            delivered.append((world.env.now, msg.dst, [r["id"] for r in p["records"]]))

    net._deliver = deliver
    return world.run(), delivered


def _check_knowledge(summary, delivered):
    for name, r in summary["multistep"]["robots"].items():
        own = set(r["own_ids"])
        assert all(i.startswith(name + ":") for i in own)
        assert r["estimates"], name
        for est in r["estimates"]:
            got = {i for t, dst, ids in delivered if dst == name and t <= est["t_s"] for i in ids}
            used = set(est["used_ids"]) | set(est["rejected_ids"])
            assert used <= own | got, (name, est["step"], used - own - got)
        assert set(r["received_ids"]) <= {i for _, dst, ids in delivered if dst == name for i in ids}


@pytest.fixture(scope="module")
def normal():
    return _run()


def test_lake_staring_two_boats_localize_together(normal):
    s, delivered = normal
    assert s["controller"] == "multistep"
    tag = s["tags"]["tag1"]
    assert tag["estimate_xy_m"] is not None and tag["error_m"] < 30
    f = s["final_estimate"]
    assert f["bearings_by_robot"]["boat1"] > 0 and f["bearings_by_robot"]["boat2"] > 0  # merged
    assert f["mean_xy_m"] == tag["estimate_xy_m"]
    total = {k: 0 for k in ("sent", "delivered", "dropped")}
    for name, r in s["robots"].items():
        m = r["messages"]
        assert m["sent"] == m["delivered"] + m["dropped"] and m["sent"] > 0
        assert r["distance_m"] > 100 and r["bearings"] >= 2
        for k in total:
            total[k] += m[k]
    assert total == {k: s["messages"][k] for k in total}
    assert s["messages"]["dropped"] > 0  # out of range while apart: the retries are what delivers
    steps = {rv["step"] for rv in s["rendezvous"]}
    assert len(s["rendezvous"]) == 2 * len(steps) and all(rv["synced"] for rv in s["rendezvous"])
    for rv in s["rendezvous"]:  # where the solver planned the meeting (to the vehicle's arrival tolerance)
        assert math.dist(rv["xy_m"], rv["planned_xy_m"]) < 5.0
    _check_knowledge(s, delivered)


def test_comms_down_each_robot_knows_only_its_own():
    s, delivered = _run(["comms.links[0].range_m=0.5", "mission.params.rendezvous_wait_s=20",
                         "mission.params.max_steps=2"])
    assert not any(ids for _, _, ids in delivered)
    assert not any(rv["synced"] for rv in s["rendezvous"])
    for name, r in s["multistep"]["robots"].items():
        assert r["received_ids"] == []
        for est in r["estimates"]:
            assert est["used_ids"] and all(i.startswith(name + ":") for i in est["used_ids"] + est["rejected_ids"])
    _check_knowledge(s, delivered)


def test_final_fixes_are_consistent_with_their_covariance_over_seeds():
    """The reported ellipse holds the truth as often as it says: the sum of NEES over six
    seeds against chi-square with 12 degrees of freedom (99.9 % quantile 32.9; the batch
    MAP's linearized covariance gave 67 on these seeds)."""
    from twin.world import run

    nees = []
    for seed in range(1000, 1006):
        t = run(load_scenario(str(SCEN), seed=seed))["tags"]["tag1"]
        assert t["nees"] is not None, seed
        nees.append(t["nees"])
    assert sum(nees) < 32.9, nees


def test_same_seed_same_summary(normal):
    again, _ = _run()
    a, b = dict(normal[0]), dict(again)
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b


def test_bad_params_one_line():
    from twin.scenario import ScenarioError, parse_override

    with pytest.raises(ScenarioError, match=r"mission\.params\.tag"):
        load_scenario(str(SCEN), overrides=[parse_override("mission.params.tag=nope")])
    with pytest.raises(ScenarioError, match=r"mission\.params\.prior_xy_m"):
        load_scenario(str(SCEN), overrides=[parse_override("mission.params.prior_xy_m=null")])

"""MULTI-STEP (thesis Algorithm 7.1) under ``twin hil``: two boats on the real drivers
against the emulators, their bearings exchanged as UDP datagrams across the emulated
low-power link (``twin.emulators.radio``), which drops by the scenario's comms model.
Asserted: what happened (the steps, rendezvous, who knew what, the message counts), not
how long it took."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import numpy as np
import pytest

from twin.emulators.hil import run_hil
from twin.emulators.radio import RadioRelay
from twin.emulators.world import EmuWorld
from twin.record.summary import format_summary
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario

SCENARIO = Path(__file__).parent / "data" / "hil_multistep.yaml"
FACTOR = 0.05  # 20 times faster than wall clock: two robots' drivers and emulators share 2 busy cores


@pytest.fixture(scope="module")
def hil_run():
    import shutil

    sink = ListSink()
    summary = run_hil(load_scenario(SCENARIO), factor=FACTOR, telemetry=Telemetry([sink]),
                      use_gpsd=shutil.which("gpsd") is not None)
    return summary, sink


def test_multistep_runs_under_hil_and_reports_its_sections(hil_run):
    s, sink = hil_run
    assert s["aborted"] is None and s["controller"] == "multistep"
    steps = s["multistep"]["steps"]
    assert 1 <= len(steps) <= 2
    robots = s["multistep"]["robots"]
    assert robots["boat1"]["plans"] == steps  # the steps are as the first robot planned them
    # every robot went to its own planned rendezvous of every step it planned, once
    for i, name in enumerate(["boat1", "boat2"]):
        plans = robots[name]["plans"]
        mine = [rv for rv in s["rendezvous"] if rv["robot"] == name]
        assert [rv["step"] for rv in mine] == [p["step"] for p in plans]
        for rv, p in zip(mine, plans):
            assert rv["planned_xy_m"] == p["plan"]["rendezvous_xy_m"][i]
    # from the same prior both plan the first step alike; a robot synced at a rendezvous
    # knows exactly what its peer knows, so both plan the next step alike (a robot that
    # timed out there plans from its own set: under load on the wire that can happen)
    p1, p2 = robots["boat1"]["plans"], robots["boat2"]["plans"]
    assert p1[0]["plan"] == p2[0]["plan"]
    for st in steps:
        mine = {rv["robot"]: rv for rv in s["rendezvous"] if rv["step"] == st["step"]}
        if set(mine) == {"boat1", "boat2"} and mine["boat1"]["synced"] and mine["boat2"]["synced"]:
            assert mine["boat1"]["bearings_known"] == mine["boat2"]["bearings_known"]
            nxt = [(a, b) for a, b in zip(p1, p2) if a["step"] == b["step"] == st["step"] + 1]
            for a, b in nxt:
                got, want = (np.array(q["plan"]["rendezvous_xy_m"] + sum(q["plan"]["locations_xy_m"], []))
                             for q in (a, b))
                assert got.shape == want.shape and np.abs(got - want).max() < 0.5, (a["plan"], b["plan"])
    f = s["final_estimate"]
    assert f is not None and set(f["bearings_by_robot"]) == {"boat1", "boat2"}
    assert sum(f["bearings_by_robot"].values()) == f["bearings"]
    assert f["bearings_by_robot"][f["robot"]] <= s["robots"][f["robot"]]["bearings"]
    t = s["tags"]["a"]
    assert t["estimate_xy_m"] == pytest.approx(f["mean_xy_m"])
    assert t["error_m"] < 3.0 * t["uncertainty_m"]
    text = format_summary(s)
    assert "rendezvous 1 boat1" in text and "final estimate" in text


def test_what_a_robot_used_it_took_or_received(hil_run):
    s, _ = hil_run
    for name, k in s["multistep"]["robots"].items():
        own, got = set(k["own_ids"]), set(k["received_ids"])
        assert all(i.startswith(f"{name}:") for i in own)
        assert all(not i.startswith(f"{name}:") for i in got)
        for est in k["estimates"]:
            assert set(est["used_ids"]) <= own | got


def test_the_emulated_air_counts_what_it_delivered(hil_run):
    s, sink = hil_run
    total = {"sent": 0, "delivered": 0, "dropped": 0}
    for r in s["robots"].values():
        m = r["messages"]
        assert m["sent"] == m["delivered"] + m["dropped"] > 0
        for k in total:
            total[k] += m[k]
    assert {k: s["messages"][k] for k in total} == total
    assert sum(s["messages"]["by_reason"].values()) == total["dropped"]
    # what the receivers' radios took in (a "message" record each) is what the air delivered,
    # but for the last few still in flight as the mission ended
    received = [m for m in sink.of("message") if m["delivered"]]
    assert total["delivered"] - 4 <= len(received) <= total["delivered"]
    assert s["hil"]["base_messages"] == 0  # no link to the base in this scenario: nothing reaches it
    # the drivers' own count (what a hardware run reports): every datagram they sent, what
    # their radios took in, and no fates, which only the air knows
    drv = s["hil"]["driver_messages"]
    assert drv["sent"] == total["sent"] and drv["delivered"] is None and drv["dropped"] is None
    assert total["delivered"] - 4 <= drv["received"] <= total["delivered"]


def _relay_between(scenario, n: int = 40) -> tuple[int, dict, dict]:
    """Send ``n`` datagrams boat1 -> boat2 through a relay on ``scenario``'s world (at rest,
    its clock not started); (received, boat1's counts, totals)."""
    world = EmuWorld(scenario, 0.05)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.5)
    relay = RadioRelay(world)
    try:
        addr = relay.channel("boat1", "boat2", f"127.0.0.1:{rx.getsockname()[1]}")
        relay.start()
        host, port = addr.split(":")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for i in range(n):
                tx.sendto(b'{"n": %d}' % i, (host, int(port)))
        t_end = time.monotonic() + 30.0  # until the relay has drawn every datagram's fate
        while relay.counts("boat1")["sent"] < n and time.monotonic() < t_end:
            time.sleep(0.05)
        got = 0
        try:
            while got < relay.counts("boat1")["delivered"]:
                rx.recvfrom(1024)
                got += 1
        except (socket.timeout, TimeoutError):
            pass
        return got, relay.counts("boat1"), relay.totals()
    finally:
        relay.close()
        rx.close()


def test_relay_delivers_near_and_drops_out_of_range(tmp_path):
    got, mine, tot = _relay_between(load_scenario(SCENARIO))  # 5.7 m apart: ~2 % loss
    assert mine["sent"] == 40 and got == mine["delivered"] >= 34
    far = tmp_path / "far.yaml"
    far.write_text(SCENARIO.read_text().replace("{x_m: 114, y_m: 94", "{x_m: 214, y_m: 94"))
    got, mine, tot = _relay_between(load_scenario(far))  # 104 m apart on a 20 m link
    assert got == 0 and mine == {"sent": 40, "delivered": 0, "dropped": 40}
    assert tot["by_reason"] == {"out of range": 40}

"""The executive end to end in the twin: search, local search, beta-cautious, home."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import shapely

from twin import world
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import lake_polygon, load_scenario
from twin.scenario.loader import parse_override

AGGREGATION = ("carp01", "carp02", "carp03", "carp04", "carp05")


def _run(path, *overrides, telemetry=None):
    s = load_scenario(path, overrides=[parse_override(o) for o in overrides])
    return s, world.run(s, telemetry=telemetry)


@functools.lru_cache(maxsize=None)
def _default():
    sink = ListSink()
    s, summary = _run("scenarios/default.yaml", telemetry=Telemetry([sink]))
    return s, summary, sink.records


def _consistent(t) -> bool:
    return t["localized"] and t["error_m"] < 3.0 * t["uncertainty_m"]


def test_default_deployment_localizes_the_aggregation_and_lone_tags():
    s, summary, _ = _default()
    tags = summary["tags"]
    assert summary["controller"] == "executive"
    assert summary["tags_localized"] >= len(tags) // 2 + 1  # most of them
    for name in AGGREGATION:  # the aggregation of Definition 1
        assert _consistent(tags[name]), (name, tags[name])
    fixed = {t.name for t in s.tags if t.motion.model == "fixed"}
    lone = [n for n in fixed - set(AGGREGATION) if _consistent(tags[n])]
    assert lone, "no lone tag localized within its 3-sigma bound"
    for t in tags.values():  # every tag says why
        assert t["reason"] and (t["localized"] == t["reason"].startswith("localized"))
        if t["localized"]:
            assert "Theorem 5.1 bound" in t["reason"]  # time next to its bound
    r = summary["robots"]["boat1"]
    assert r["returned_home"] is True and not r["battery_empty"]
    assert r["battery_soc_end"] >= s.robots[0].battery.reserve_soc
    assert summary["sim_time_s"] <= s.mission.duration_s
    assert 5.25 <= _endurance_h(s, summary, "boat1") <= 6.5  # default.yaml: about the thesis' 6 h


def test_the_robot_never_leaves_the_water():
    s, _, records = _default()
    lake = lake_polygon(s).buffer(0.5)
    xy = np.array([r["true_xy_m"] for r in records if r["kind"] == "pose"])
    assert len(xy) > 1000
    assert shapely.contains_xy(lake, xy[:, 0], xy[:, 1]).all()
    kinds = {r["kind"] for r in records}
    assert {"path", "circle", "plan", "phase", "detection", "bearing", "estimate"} <= kinds
    names = {r["name"] for r in records if r["kind"] == "path"}
    assert {"lanes", "local_search"} <= names


def test_winter_rover_on_ice():
    s, summary = _run("scenarios/winter.yaml")
    assert s.lake.season == "winter" and s.robots[0].kind == "rover"
    assert summary["tags_localized"] >= 5
    assert sum(_consistent(t) for t in summary["tags"].values()) >= summary["tags_localized"] - 1
    r = summary["robots"]["rover1"]
    assert r["returned_home"] is True and r["battery_soc_end"] >= s.robots[0].battery.reserve_soc
    assert 5.25 <= _endurance_h(s, summary, "rover1") <= 6.5  # winter.yaml: about the thesis' 6 h


def _endurance_h(s, summary, name) -> float:
    """Hours the robot's pack lasts (to its cut-off) at the run's mean draw."""
    r = summary["robots"][name]
    b = s.robot(name).battery
    return b.capacity_wh * (1.0 - b.cutoff_soc) / (r["energy_wh"] / (summary["sim_time_s"] / 3600.0))


def test_below_the_reserve_at_the_start_says_so_and_stays_home():
    s, summary = _run("scenarios/default.yaml", "robots[0].battery.initial_soc=0.12")
    r = summary["robots"]["boat1"]
    assert r["battery_soc_end"] < s.robots[0].battery.reserve_soc
    assert r["distance_m"] < 10.0  # a step onto its GPS fix of home
    assert any("at or below the 15% reserve" in e for e in summary["log"])
    assert all("search stopped early" in t["reason"] for t in summary["tags"].values())


def test_small_battery_turns_back_in_time():
    s, summary = _run("scenarios/default.yaml", "robots[0].battery.capacity_wh=120")
    r = summary["robots"]["boat1"]
    assert r["returned_home"] is True and not r["battery_empty"]
    assert r["battery_soc_end"] >= s.robots[0].battery.reserve_soc
    assert any("battery reserve" in e for e in summary["log"])


def test_duration_limit_brings_it_home_in_time():
    s, summary = _run("scenarios/default.yaml", "mission.duration_s=2400")
    assert summary["robots"]["boat1"]["returned_home"] is True
    assert summary["sim_time_s"] <= 2400.0
    assert any("duration limit" in e for e in summary["log"])


@pytest.mark.parametrize("strategy", ["four-path", "twelve-path"])
def test_small_lake_both_strategies_initialize_only(strategy):
    s, summary = _run("tests/data/small.yaml", "mission.controller=executive", "mission.params={}",
                      f"mission.params.local_search.strategy={strategy}", "mission.params.localize=false",
                      "mission.params.detection_range_m=60")
    tags = summary["tags"]
    assert any(t["reason"].startswith("initialized: circle") for t in tags.values())
    assert summary["robots"]["boat1"]["returned_home"] is True


def test_two_boats_split_the_lake_and_localize_more():
    _, one = _default()[:2]
    s, two = _run("scenarios/whatif/two_boats.yaml")
    assert set(two["robots"]) == {"boat1", "boat2"}
    for r in two["robots"].values():  # both worked, both came home above the reserve
        assert r["distance_m"] > 1000 and r["returned_home"] is True
        assert r["battery_soc_end"] >= s.robots[0].battery.reserve_soc
    assert two["tags_localized"] > one["tags_localized"]


def test_share_lanes_splits_the_sweep_lines_into_strips():
    from twin.missions.coverage import Lane, share_lanes

    lanes = [Lane((0.0, 10.0 * k), (100.0 + 10 * k, 10.0 * k), k) for k in range(10)]
    shares = [share_lanes(lanes, i, 3) for i in range(3)]
    assert sorted(l.lane for sh in shares for l in sh) == list(range(10))  # every lane once
    for sh in shares:  # contiguous strips
        idx = sorted(l.lane for l in sh)
        assert idx == list(range(idx[0], idx[-1] + 1))
    lengths = [sum(l.length_m for l in sh) for sh in shares]
    assert max(lengths) - min(lengths) <= 160.0  # balanced to about one lane
    assert share_lanes(lanes, 0, 1) == lanes


def test_the_summary_bound_is_twin_bounds_at_the_recorded_inputs(tmp_path):
    """Every beta-cautious run's ``bound_s`` is `twin bounds beta-cautious` at its
    ``bound_inputs`` plus t_m per failed bearing and per bearing outside the theorem's
    algorithm; a run over its bound says why."""
    import json

    from twin.cli import main

    _, summary, _ = _default()
    runs = summary["localization"]
    assert runs and all(r["tag"] in summary["tags"] for r in runs)
    checked = 0
    for i, r in enumerate(runs):
        if r["bound_s"] is None:
            assert r["within_bound"] is None and r["why_over"]
            continue
        b = r["bound_inputs"]
        out = tmp_path / f"b{i}.json"
        args = ["bounds", "beta-cautious", "--json", str(out)]
        for k in ("beta", "gamma", "sigma_rad", "sigma0_m", "r0_m", "t_m_s", "speed_mps"):
            args += [f"--{k.replace('_m_s', '-m-s').replace('_', '-')}", repr(b[k])]
        with pytest.raises(SystemExit) as ex:
            main(args)
        assert ex.value.code == 0
        T = json.loads(out.read_text())["T_upper_s"]
        assert r["bound_s"] == pytest.approx(T + (r["bearings_failed"] + r["bearings_outside"]) * b["t_m_s"], rel=1e-12)
        assert r["within_bound"] == (r["time_s"] <= r["bound_s"])
        assert r["within_bound"] or r["why_over"]
        checked += 1
    assert checked >= 5


def test_the_summary_gives_each_fix_its_nees_against_the_truth():
    _, summary, _ = _default()
    fixes = [t for t in summary["tags"].values() if t["localized"]]
    for t in fixes:
        e = np.subtract(t["estimate_xy_m"], t["true_xy_at_estimate_m"])
        assert t["nees"] == pytest.approx(float(e @ np.linalg.solve(np.asarray(t["cov_m2"]), e)))
    # an honest 2-D covariance: chi-square(2) puts 0.1 % above 13.8
    assert sum(t["nees"] > 13.8 for t in fixes) <= 1
    for t in summary["tags"].values():
        if t["estimate_xy_m"] is None:
            assert t["nees"] is None and t["true_xy_at_estimate_m"] is None

"""Scenario loading: defaults, lat/lon conversion, overrides."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from twin.scenario import ScenarioError, apply_override, load_scenario, load_scenario_text
from twin.scenario.geo import enu_to_latlon, latlon_to_enu

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).parents[1]


def test_default_scenario_loads_with_thesis_defaults():
    s = load_scenario(ROOT / "scenarios" / "default.yaml")
    assert 10 <= len(s.tags) <= 20
    assert all(48.0 <= t.frequency_mhz <= 50.0 for t in s.tags)
    assert abs(s.tags[0].pulse_period_s - 1 / 1.1) < 1e-12  # ~1.1 Hz
    boat = s.robots[0]
    assert boat.kind == "boat" and boat.speed_mps == 1.0
    assert boat.servo.step_deg == 15.0
    assert s.mission.duration_s == 6 * 3600


def test_overrides_apply_to_paths_and_all_robots():
    s = load_scenario(DATA / "small.yaml", overrides={"robots[0].speed_mps": 1.5, "battery.capacity_wh": 300}, seed=11)
    assert s.robots[0].speed_mps == 1.5
    assert s.robots[0].battery.capacity_wh == 300
    assert s.seed == 11


def test_override_of_missing_list_item_is_an_error():
    with pytest.raises(ScenarioError, match=r"robots\[3\]"):
        load_scenario(DATA / "small.yaml", overrides={"robots[3].speed_mps": 1.5})


def test_latlon_roundtrip_and_scale():
    origin = (44.9931, -93.0577)
    xy = latlon_to_enu([[44.9931 + 0.001, -93.0577 + 0.001]], origin)[0]
    # one millidegree of latitude is ~111.1 m; of longitude ~78.7 m at 45 N
    assert xy[1] == pytest.approx(111.1, abs=0.3)
    assert xy[0] == pytest.approx(78.8, abs=0.3)
    back = enu_to_latlon([xy], origin)[0]
    assert np.allclose(back, [44.9941, -93.0567], atol=1e-9)


def test_latlon_scenario_is_stored_in_metres():
    text = """
lake:
  outline_latlon: [[45.0, -93.0], [45.0, -92.995], [45.004, -92.995], [45.004, -93.0]]
tags:
  - {frequency_mhz: 48.2, position_latlon: [45.002, -92.9975]}
robots:
  - {name: r1, kind: rover, start: {latlon: [45.0005, -92.9995]}}
"""
    s = load_scenario_text(text)
    assert s.lake.origin.lat_deg == 45.0
    x, y = s.tags[0].position
    assert x == pytest.approx(0.0025 * 78847, rel=2e-3) and y == pytest.approx(0.002 * 111132, rel=2e-3)
    assert s.robots[0].start.x_m > 0 and s.robots[0].start.y_m > 0
    assert s.lake.outline[0] == pytest.approx((0.0, 0.0), abs=1e-6)


def test_winter_defaults():
    text = """
lake: {outline: [[0, 0], [100, 0], [100, 100], [0, 100]], season: winter}
tags: []
robots: [{name: r1, kind: rover, start: {x_m: 10, y_m: 10}}]
"""
    s = load_scenario_text(text)
    assert s.lake.ice_m == 0.4 and s.lake.snow_m == 0.1


def test_apply_override_creates_sections():
    tree = {"robots": [{"name": "a"}, {"name": "b"}]}
    apply_override(tree, "gps.sigma_m", 4.0)
    assert tree["robots"][1]["gps"]["sigma_m"] == 4.0

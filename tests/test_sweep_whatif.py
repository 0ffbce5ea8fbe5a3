"""The what-if scenarios: each loads, states its question, and differs from
``scenarios/default.yaml`` only by its one change (so they follow the default when it moves)."""

import re
from pathlib import Path

import pytest
import yaml

from twin.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
WHATIF = ROOT / "scenarios" / "whatif"


def _battery(t):
    t["robots"][0]["battery"] = {"capacity_wh": 300}


def _speed(t):
    t["robots"][0]["speed_mps"] = 1.5


def _two_boats(t):
    t["robots"].append({"name": "boat2", "kind": "boat", "start": {"x_m": 1150, "y_m": 330, "heading_deg": 180},
                        "speed_mps": 1.0, "battery": {"capacity_wh": 500}})
    t["comms"]["links"].append({"a": "boat2", "b": "base", "kind": "wifi"})
    t["comms"]["links"].append({"a": "boat1", "b": "boat2", "kind": "zigbee"})  # the boats share the work


def _quick(t):
    t["robots"][0]["servo"] = {"step_deg": 30}
    t["robots"][0]["receiver"] = {"dwell_s": 2.0}


def _winter(t):
    t["lake"].update(season="winter", ice_thickness_m=0.4, snow_thickness_m=0.1)
    t["robots"][0].update(name="rover1", kind="rover")
    t["comms"]["links"][0]["a"] = "rover1"


EDITS = {"battery_300wh.yaml": _battery, "speed_1_5.yaml": _speed, "two_boats.yaml": _two_boats,
         "quick_bearings.yaml": _quick, "winter_ice.yaml": _winter}
# what-ifs on a lake of their own, not derived from the default (tested where their controller is)
STANDALONE = {"lake_staring_multistep.yaml", "lake_staring_multistep_four.yaml", "swimming_carp.yaml"}


def _tree(path):
    t = yaml.safe_load(path.read_text())
    t.pop("name"), t.pop("description")
    return t


def test_the_whatif_set_is_complete_and_derived_from_the_current_default():
    import importlib.util

    assert sorted(p.name for p in WHATIF.glob("*.yaml")) == sorted(set(EDITS) | STANDALONE)
    spec = importlib.util.spec_from_file_location("derive", WHATIF / "derive.py")
    derive = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(derive)
    for name, text in derive.derive((ROOT / "scenarios" / "default.yaml").read_text()).items():
        assert (WHATIF / name).read_text() == text, f"{name} is stale: python scenarios/whatif/derive.py"


@pytest.mark.parametrize("name", sorted(EDITS))
def test_whatif_is_the_default_with_one_change(name):
    path = WHATIF / name
    first = path.read_text().splitlines()[0]
    assert re.match(r"# What-if: .+\?$", first), "the first line states the question"
    assert "twin sweep " in path.read_text(), "the header says how to ask it"
    load_scenario(path)
    expect = _tree(ROOT / "scenarios" / "default.yaml")
    EDITS[name](expect)
    got = _tree(path)
    for section in sorted(set(expect) | set(got)):
        assert got.get(section) == expect.get(section), (
            f"{name}: section {section!r} drifted from scenarios/default.yaml: python scenarios/whatif/derive.py")

"""Sweep specs, points and seeds."""

import numpy as np
import pytest

from twin.scenario import load_scenario, parse_override
from twin.sweep.grid import SpecError, grid_points, parse_set, sample_points
from twin.sweep.runner import repro_command, yaml_value
from twin.sweep.seeds import run_seed


def test_step_ranges_are_inclusive_and_keep_their_type():
    assert parse_set("battery.capacity_wh=200:600:50").values == (200, 250, 300, 350, 400, 450, 500, 550, 600)
    assert parse_set("x=0.8:1.2:0.1").values == (0.8, 0.9, 1.0, 1.1, 1.2)  # no 0.9000000000000001
    assert parse_set("x=1:2:0.25").values == (1.0, 1.25, 1.5, 1.75, 2.0)
    assert parse_set("x=10:0:-5").values == (10, 5, 0)
    assert all(isinstance(v, int) for v in parse_set("x=1:5:2").values)


def test_lists_and_single_values_are_yaml():
    assert parse_set("robots[0].speed_mps=0.8,1.0,1.5").values == (0.8, 1.0, 1.5)
    assert parse_set("lake.season=summer,winter").values == ("summer", "winter")
    assert parse_set("comms.base=[0,0],[10,5]").values == ([0, 0], [10, 5])
    ax = parse_set("mission.duration_s=3600")
    assert ax.values == (3600,) and not ax.swept


def test_bad_specs():
    for bad in ("nopath", "=1,2", "x=1:5:0", "x=5:1:1", "x=[1,"):
        with pytest.raises(SpecError):
            parse_set(bad)
    with pytest.raises(SpecError, match="continuous"):
        grid_points([parse_set("x=1:2")])
    with pytest.raises(SpecError, match="twice"):
        grid_points([parse_set("x=1,2"), parse_set("x=3")])


def test_grid_is_the_product_first_axis_slowest():
    pts = grid_points([parse_set("a=1,2"), parse_set("b=x,y,z"), parse_set("c=7")])
    assert len(pts) == 6
    assert pts[0] == [("a", 1), ("b", "x"), ("c", 7)]
    assert pts[3] == [("a", 2), ("b", "x"), ("c", 7)]


def test_sample_is_a_seeded_latin_hypercube():
    axes = [parse_set("a=0:10"), parse_set("b=1,2,3")]
    pts = sample_points(axes, 20, seed=5)
    assert pts == sample_points(axes, 20, seed=5) and pts != sample_points(axes, 20, seed=6)
    a = np.array([p[0][1] for p in pts])
    # one value in each tenth of the range: a Latin hypercube, not plain uniform draws
    assert sorted(np.floor(a / 10 * 20).astype(int)) == list(range(20))
    assert {p[1][1] for p in pts} <= {1, 2, 3}


def test_seeds_are_seedsequence_derived_and_stable():
    s = run_seed(20261213, 3)
    expect = int(np.random.SeedSequence(20261213, spawn_key=(3,)).generate_state(1, np.uint64)[0] >> np.uint64(1))
    assert s == expect and 0 <= s < 2**63
    assert len({run_seed(1, r) for r in range(1000)}) == 1000
    # common seeding: the same seed at every point; independent: a seed per point
    assert run_seed(1, 0, [("a", 1)]) == run_seed(1, 0, [("a", 2)])
    a, b = run_seed(1, 0, [("a", 1)], "independent"), run_seed(1, 0, [("a", 2)], "independent")
    assert a != b and a == run_seed(1, 0, [("a", 1)], "independent")


def test_repro_command_values_read_back_the_same():
    for v in (0.8, 1.0, 250, 1e-7, 0.1 + 0.2, "winter", True, [1.5, 2], None):
        path, value = parse_override(f"x={yaml_value(v)}")
        assert value == v and type(value) is type(v)
    cmd = repro_command("scenarios/default.yaml", 42, [("robots[0].speed_mps", 1.5), ("lake.season", "winter")])
    assert cmd == "twin run scenarios/default.yaml --seed 42 --set 'robots[0].speed_mps=1.5' --set lake.season=winter"


def test_repro_override_loads_a_real_scenario():
    s = load_scenario("scenarios/default.yaml", [parse_override(f"battery.capacity_wh={yaml_value(300)}")], seed=run_seed(1, 0))
    assert s.robots[0].battery.capacity_wh == 300 and s.seed == run_seed(1, 0)

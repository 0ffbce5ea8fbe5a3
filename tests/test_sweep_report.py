"""Per-point table intervals and the plots."""

import math

import pytest

from sweep_fake import fake_run
from test_sweep_backends import TINY
from twin.sweep import LocalPool, ResultStore, make_plan, run_sweep
from twin.sweep.metrics import outcome
from twin.sweep.plots import make_plots
from twin.sweep.report import format_table, point_table, t_interval, wilson, write_csv


def test_wilson_interval_known_values():
    p, lo, hi = wilson(8, 10)
    assert p == 0.8 and lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson(0, 20)[1] == 0.0 and wilson(0, 20)[2] == pytest.approx(0.1611, abs=1e-4)
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_t_interval_known_values():
    m, lo, hi, n = t_interval([1, 2, 3, 4, 5, float("nan"), None])
    assert (m, n) == (3.0, 5)
    assert lo == pytest.approx(3 - 1.9632, abs=1e-4) and hi == pytest.approx(3 + 1.9632, abs=1e-4)
    assert math.isnan(t_interval([4.0])[1]) and t_interval([4.0])[0] == 4.0


def test_outcome_metrics():
    s = {"tags": {"a": {"localized": True, "time_to_localize_s": 100.0},
                  "b": {"localized": True, "time_to_localize_s": 300.0},
                  "c": {"localized": False, "time_to_localize_s": None}},
         "robots": {"r1": {"energy_wh": 10.0, "battery_soc_end": 0.4, "returned_home": True},
                    "r2": {"energy_wh": 5.0, "battery_soc_end": 0.2, "returned_home": False}}}
    m = outcome(s)
    assert (m["tags_localized"], m["tags_total"], m["all_localized"], m["success"]) == (2, 3, False, False)
    assert math.isnan(m["time_to_localize_s"]) and m["mean_time_to_localize_s"] == 200.0
    assert (m["energy_wh"], m["battery_left_soc"], m["robots_not_home"], m["return_home_failure"]) == (15.0, 0.2, 1, True)
    s["tags"]["c"] = {"localized": True, "time_to_localize_s": 900.0}
    s["robots"]["r2"]["returned_home"] = None  # a mission that does not go home
    m = outcome(s)
    assert m["success"] and m["time_to_localize_s"] == 900.0


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    plan = make_plan([TINY], ["battery.capacity_wh=13,300,600", "robots[0].speed_mps=1.0,1.5"], 12)
    run_sweep(plan, out, LocalPool(2), run_fn=fake_run, progress=False)
    return plan, ResultStore(out).read()


def test_point_table_counts_and_intervals(table, tmp_path):
    plan, t = table
    pts = point_table(t)
    assert len(pts) == 6 and [p["runs"] for p in pts] == [12] * 6
    assert pts[0]["errors"] == 12 and math.isnan(pts[0]["success"])
    rows = t.to_pylist()
    for p in pts[2:]:
        mine = [r for r in rows if r["point"] == p["point"]]
        k = sum(r["metric.success"] for r in mine)
        assert p["success"] == k / 12 and p["success_lo"] <= p["success"] <= p["success_hi"]
        assert p["tags_localized"] == pytest.approx(sum(r["metric.tags_localized"] for r in mine) / 12)
        assert p["battery.capacity_wh"] == mine[0]["param.battery.capacity_wh"]
    text = format_table(pts, plan.swept)
    assert len(text.splitlines()) == 8 and "success [95%]" in text
    write_csv(pts, tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().count("\n") == 7


def test_plots_are_written(table, tmp_path):
    plan, t = table
    paths = make_plots(t, plan.swept, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["distributions.png", "effect_battery.capacity_wh.png", "effect_robots_0_.speed_mps.png",
                     "heatmap_battery.capacity_wh__robots_0_.speed_mps.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_flatten_and_parts_take_any_summary(tmp_path):
    from twin.sweep.results import ResultStore, flatten

    s = {"a": {"b": 1, "empty": {}}, "xy": (1.0, 2.0), "cov": [[1, 0], [0, 1]], "log": [{"t": 1}], "none": None}
    assert flatten(s, "s.") == {"s.a.b": 1, "s.xy": [1.0, 2.0], "s.cov": [[1, 0], [0, 1]],
                                "s.log": '[{"t": 1}]', "s.none": None}
    store = ResultStore(tmp_path)
    base = {"point": 0, "status": "ok"}
    store.write_part([{**base, "run": 0, "v": 1, "w": [1.5]}, {**base, "run": 1, "v": None, "w": None}])
    store.write_part([{**base, "run": 2, "v": 2.5, "w": "text", "x": True}])  # types change between parts
    store.write_part([{**base, "run": 1, "v": 7, "w": [2.0]}])  # a later record of run 1 wins
    rows = store.read().to_pylist()
    assert [r["run"] for r in rows] == [0, 1, 2]
    assert [r["v"] for r in rows] == [1.0, 7.0, 2.5] and rows[2]["x"] is True and rows[0]["x"] is None

"""Four-Path and Twelve-Path local search (thesis 8.2-8.3): geometry, costs, the study."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from twin import bounds as B
from twin.missions import local_search_abstract as L
from twin.rng import stream


def _brute_path(world, start, direction, tracked, step, max_m):
    """search_path by stepping sample by sample (the definition)."""
    u = np.array([math.cos(direction), math.sin(direction)])
    p0 = np.asarray(start, float)
    prev = world.heard(p0, tracked)
    pts = {i: [] for i in tracked}
    k = 0
    while True:
        k += 1
        s = min(k * step, max_m)
        now = world.heard(p0 + s * u, tracked)
        for j in np.nonzero(now != prev)[0]:
            pts[tracked[j]].append(tuple(p0 + (s - 0.5 * step) * u))
        prev = now
        if not now.any() or s >= max_m:
            return s, k, {i: v for i, v in pts.items() if v}


def test_search_path_closed_form_matches_stepping():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(1, 5))
        w = L.DiscWorld(rng.uniform(-80, 80, (n, 2)), rng.uniform(30, 100, n))
        start = rng.uniform(-60, 60, 2)
        a = rng.uniform(0, 2 * math.pi)
        tracked = list(range(n))
        got = L.search_path(w, start, a, tracked, 2.0, 400.0)
        s, k, pts = _brute_path(w, start, a, tracked, 2.0, 400.0)
        assert got.length_m == pytest.approx(s) and got.samples == k
        assert set(got.points) == set(pts)
        for i in pts:
            assert np.allclose(got.points[i], pts[i])


def test_single_target_four_path_matches_eq_8_1_and_finds_the_circle():
    r, step = 80.0, 0.5
    for theta_deg in (5.0, 30.0, 45.0, 70.0):
        # O on C_X such that the first (north) path makes angle theta with O-X (Figure 8.4)
        th = math.radians(theta_deg)
        x = np.zeros(2)
        o = x - r * np.array([math.cos(math.pi / 2 - th), math.sin(math.pi / 2 - th)]) * (1 - 1e-9)
        w = L.DiscWorld(x[None, :], np.array([r]))
        res = L.four_path(w, o, 0, 1, t_sample_s=0.0, step_m=step)
        phase1 = sum(2 * p.length_m for p in res.paths[:4])
        eq81 = B.search_paths_cost_s(th, 4, r)  # 4 r/v (cos + sin), v = 1
        assert eq81 <= phase1 + 1e-6 <= eq81 + 4 * 2 * step + 1e-6
        c = res.circles[0]
        assert math.dist(c.center_xy_m, x) < step and abs(c.radius_m - r) < step


def test_definition_1_and_eq_8_3_bound_four_path():
    rng = np.random.default_rng(11)
    for _ in range(100):
        agg = L.make_aggregation(rng, 5, (50.0, 100.0), step_m=2.0)
        assert L.is_aggregation(agg.world.targets, agg.world.radii)
        res = L.four_path(agg.world, agg.origin_xy_m, agg.first, 10, t_sample_s=0.0, step_m=2.0)
        r = float(agg.world.radii.max())
        assert res.travel_m <= B.local_search_cost_worst("four-path", r, 1.0, 0.0) + 20 * 2.0
        assert set(res.circles) == set(range(5))  # every fish of the aggregation initialized


def test_four_path_beats_twelve_path_on_simulated_aggregations():
    faster, total = 0, 0
    for m in (1, 3, 10):
        t4, t12 = [], []
        for trial in range(25):
            rng = stream(7, "test", m, trial)
            aggs = [L.make_aggregation(rng, k) for k in L.split_fish(rng, 10, m)]
            a = L.evaluate(aggs, "four-path", 10)
            b = L.evaluate(aggs, "twelve-path", 10)
            t4.append(a.time_s)
            t12.append(b.time_s)
            faster += a.time_s < b.time_s
            total += 1
            assert a.initialized == a.n_fish and a.consistent == a.initialized
        assert np.mean(t4) < 0.9 * np.mean(t12)
    assert faster / total > 0.9


def test_split_fish():
    rng = np.random.default_rng(0)
    for m in range(1, 11):
        s = L.split_fish(rng, 10, m)
        assert len(s) == m and sum(s) == 10 and min(s) >= 1
    with pytest.raises(ValueError):
        L.split_fish(rng, 3, 4)


def test_four_path_beats_twelve_path_in_the_twin():
    from twin.studies.local_search import physics_trial

    targets = [(0.0, 0.0), (18.0, 10.0), (-12.0, 15.0)]
    depths = [1.0, 1.2, 0.9]
    four = physics_trial("four-path", targets, depths, 10, 11, (250.0, 0.0))
    twelve = physics_trial("twelve-path", targets, depths, 10, 11, (250.0, 0.0))
    assert four["detected"] and twelve["detected"]
    assert four["time_s"] < twelve["time_s"]
    assert four["initialized"] == 3 and four["consistent"] == 3


def test_local_search_study_cli(tmp_path, capsys):
    from twin.cli import study

    p = argparse.ArgumentParser(prog="twin")
    study.register(p.add_subparsers(dest="command"))
    args = p.parse_args(["study", "local-search", "--trials", "3", "--out", str(tmp_path), "--workers", "1"])
    assert args.func(args) == 0
    assert "Four-Path" in capsys.readouterr().out
    d = json.loads((tmp_path / "local-search.json").read_text())
    rows = d["by_n_aggregations"]
    assert [r["n_aggregations"] for r in rows] == list(range(1, 11))
    for r in rows:
        assert r["four_path_mean_s"] < r["twelve_path_mean_s"]
        assert r["four_path_min_s"] <= r["four_path_mean_s"] <= r["four_path_max_s"]
    assert {r["t_sample_s"] for r in d["by_aggregation_size"]} == {0.03, 1.0}
    assert (tmp_path / "local-search.png").stat().st_size > 10_000
    lines = (tmp_path / "local-search.csv").read_text().splitlines()
    assert len(lines) == 1 + 3 * (10 + 2 * 10) and "four_path_s" in lines[0]

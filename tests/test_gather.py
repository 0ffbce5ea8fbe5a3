"""GatherData (thesis ch 9): Eq 9.4, PlaceSensors' covering (Lemma 9.1's premise and
bound), the LKH tour, the placesensors study and the controller in the twin."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from twin.gather.placement import LEMMA_9_1_FACTOR, place_sensors
from twin.gather.tour import plan_tour, tsp_lower_bound_m
from twin.gather.uncertainty import covering_radius_m, pair_uncertainty, set_uncertainty

ROOT = Path(__file__).resolve().parents[1]
TWO_REGIONS = ROOT / "scenarios" / "gather" / "two_regions.yaml"


def random_polygon(rng, centre, size):
    """A random star-shaped polygon (up to 12 vertices) about ``centre``."""
    n = int(rng.integers(3, 13))
    a = np.sort(rng.uniform(0, 2 * math.pi, n))
    r = size * rng.uniform(0.2, 1.0, n)
    return shapely.make_valid(Polygon(np.column_stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a)])))


def test_eq_9_4_matches_the_fisher_information_of_two_bearings():
    rng = np.random.default_rng(1)
    s1, s2, w = rng.uniform(-50, 50, (3, 2))
    sigma = math.radians(10.0)
    info = np.zeros((2, 2))
    for s in (s1, s2):
        d = w - s
        r2 = d @ d
        h = np.array([-d[1], d[0]]) / r2  # gradient of the bearing at w
        info += np.outer(h, h) / sigma**2
    area = math.pi / math.sqrt(np.linalg.det(info))  # pi sqrt(det I^-1)
    assert pair_uncertainty(s1, s2, w, sigma) == pytest.approx(area, rel=1e-9)
    assert pair_uncertainty(s1, s1 + (w - s1) * 2.0, w, sigma) == math.inf  # collinear: no fix


def test_set_uncertainty_is_the_best_pair_of_all():
    rng = np.random.default_rng(2)
    sensors = rng.uniform(0, 100, (12, 2))
    pts = rng.uniform(0, 100, (50, 2))
    i, j = np.triu_indices(12, 1)
    brute = pair_uncertainty(sensors[i][None], sensors[j][None], pts[:, None], 0.2).min(axis=1)
    near = set_uncertainty(sensors, pts, 0.2, nearest=12)
    assert np.allclose(near, brute)


@pytest.mark.parametrize("seed", range(8))
def test_every_point_of_random_regions_is_within_2R_of_a_covering_point(seed):
    rng = np.random.default_rng(seed)
    u_star, sigma = float(rng.choice([8.0, 20.0, 64.0])), math.radians(float(rng.choice([5.0, 15.0])))
    R = covering_radius_m(u_star, sigma)
    parts = [random_polygon(rng, rng.uniform(0, 20 * R, 2), rng.uniform(2, 8) * R) for _ in range(int(rng.integers(1, 4)))]
    regions = shapely.union_all(parts)
    pl = place_sensors(regions, u_star, sigma)
    x = pl.covering_xy_m
    # exact: the union of the discs D(x, 2R) (inscribed polygons, so conservative) holds the regions
    discs = shapely.union_all(shapely.buffer(shapely.points(x), 2 * R, quad_segs=64))
    assert shapely.difference(shapely.make_valid(regions), discs).area <= 1e-6 * regions.area
    # and at sample points of the regions, the distance to the nearest covering point
    x0, y0, x1, y1 = regions.bounds
    xs = rng.uniform((x0, y0), (x1, y1), size=(4000, 2))
    inside = xs[shapely.contains_xy(regions, xs[:, 0], xs[:, 1])]
    d = np.min(np.hypot(inside[:, None, 0] - x[None, :, 0], inside[:, None, 1] - x[None, :, 1]), axis=1)
    assert d.max() <= 2 * R
    # three locations per covering point on the circle of radius R', 120 degrees apart
    assert pl.locations_xy_m.shape == (3 * len(x), 2)
    ring = pl.locations_xy_m.reshape(-1, 3, 2) - x[:, None, :]
    assert np.allclose(np.hypot(*ring.transpose(2, 0, 1)), pl.R_prime_m)
    # Lemma 9.1 over the regions: no point above 5.5 U* (no location was moved: no lake given)
    assert pl.u_max_m2 < LEMMA_9_1_FACTOR * u_star and pl.fraction_above_bound == 0.0


def test_lemma_9_1_for_random_targets_in_the_disc():
    rng = np.random.default_rng(3)
    for u_star, sigma in ((4.0, math.pi / 36), (32.0, math.pi / 12), (128.0, math.pi / 9)):
        R = covering_radius_m(u_star, sigma)
        pl = place_sensors(shapely.Point(0, 0).buffer(1e-3), u_star, sigma)  # one covering point at ~0
        r = 2 * R * np.sqrt(rng.uniform(size=2000))
        th = rng.uniform(0, 2 * math.pi, 2000)
        w = pl.covering_xy_m[0] + np.column_stack([r * np.cos(th), r * np.sin(th)])
        assert set_uncertainty(pl.locations_xy_m, w, sigma).max() < LEMMA_9_1_FACTOR * u_star


def test_locations_ashore_are_moved_into_reachable_water_and_the_result_reported():
    from twin.physics.navigation import WaterMap

    lake = shapely.box(0, 0, 200, 100).difference(shapely.box(80, 30, 120, 70))  # an island
    water = WaterMap(lake)
    pl = place_sensors(shapely.box(70, 20, 130, 80), 20.0, math.radians(15.0), water=water, start_xy=(10, 10))
    assert (pl.moved_m > 0).any()
    assert water.contains(pl.locations_xy_m).all()
    assert pl.summary()["locations_moved"] == int((pl.moved_m > 0).sum())
    assert pl.checked_points > 0 and pl.u_max_m2 > 0  # evaluated with the moved locations


@pytest.mark.parametrize("n, block", [(150, 2000), (700, 120)])
def test_tour_visits_every_location_once_and_is_deterministic(n, block):
    rng = np.random.default_rng(n)
    loc = rng.uniform(0, 500, (n, 2))
    a = plan_tour((0.0, 0.0), loc, block=block)
    b = plan_tour((0.0, 0.0), loc, block=block)
    assert sorted(a.order.tolist()) == list(range(n))
    assert np.array_equal(a.order, b.order) and a.length_m == b.length_m
    pts = a.xy((0.0, 0.0), loc)
    assert a.length_m == pytest.approx(np.hypot(*np.diff(pts, axis=0).T).sum())
    # a good tour: within 25 % of the Beardwood-Halton-Hammersley length of random points
    assert a.length_m < 1.25 * 0.7124 * math.sqrt(n * 500 * 500)


def test_tour_is_above_the_lemma_9_2_bound_and_the_study_ratio():
    u, sigma = 16.0, math.pi / 12
    R = covering_radius_m(u, sigma)
    pl = place_sensors(shapely.box(0, 0, 12 * R, 12 * R), u, sigma)
    tour = plan_tour((0.0, 0.0), pl.locations_xy_m)
    lb = tsp_lower_bound_m(len(pl.covering_xy_m), pl.disjoint_radius_m)
    x = pl.covering_xy_m  # the discs of the bound are disjoint
    d = np.hypot(x[:, None, 0] - x[None, :, 0], x[:, None, 1] - x[None, :, 1]) + np.eye(len(x)) * 1e9
    assert d.min() > 2 * pl.disjoint_radius_m
    assert lb < tour.length_m < 28.9 * lb  # Theorem 9.1 needs no more on this instance


def test_random_targets_stay_under_5_5U_star_in_the_large_majority():
    from twin.studies.placesensors import _run_config

    rows, c = _run_config(((math.pi / 12, 32.0), 300, 0))
    assert len(rows) == 300
    assert c["eq_9_4_max_m2"] < 5.5 * 32.0  # the geometry's guarantee at the true target (Lemma 9.1)
    assert c["at_target"]["crlb_max_m2"] < 5.5 * 32.0  # all three bearings at the target: smaller still
    # the exact posterior of the three bearings under the targets' own (uniform disc) prior
    # stays under 5.5 U* (the thesis saw 0.4 %) and its ellipses hold the truth as they say
    post = c["posterior"]
    assert post["fraction_above_5_5U"] <= 0.01
    assert 0.01 <= post["nees_over_5_99"] <= 0.10
    assert post["mean_area"] < 2 * 32.0 and post["mean_error_m"] < c["mean_error_m"]
    # the thesis' measure, the batch ML's Eq 3.14 area at the estimate, exceeds it when the
    # noise throws the fix out of the disc or onto a sensor: about 10 % here (README), and
    # its ellipses miss the truth far more often than 5 %
    assert 0.03 < c["fraction_above_5_5U"] < 0.2
    assert c["nees_over_5_99"] > 0.12
    assert c["above_5_5U"] == sum(r["above_5_5U"] for r in rows)
    assert c["posterior"]["above_5_5U"] == sum(r["posterior_area_m2"] > 5.5 * 32.0 for r in rows)


def test_study_cli_writes_csv_png_json(tmp_path, capsys, monkeypatch):
    import twin.studies.placesensors as study
    from twin.cli import main

    monkeypatch.setattr(study, "TOUR_SQUARE_R", 4.0)  # smaller tour instances: seconds, not tens
    with pytest.raises(SystemExit) as done:
        main(["study", "placesensors", "--trials", "2", "--workers", "1", "--out", str(tmp_path)])
    assert done.value.code == 0
    assert "placesensors study: 48 trials" in capsys.readouterr().out
    out = json.loads((tmp_path / "placesensors.json").read_text())
    assert len(out["configs"]) == 24
    for c in out["configs"]:
        assert {"mean_area", "mean_error_m", "fraction_above_5_5U", "tour_over_lower_bound"} <= set(c)
        assert {"mean_area", "mean_error_m", "fraction_above_5_5U", "nees_over_5_99"} <= set(c["posterior"])
        assert c["tour_over_lower_bound"] > 1.0
    assert out["tour_over_lower_bound"]["max"] == max(c["tour_over_lower_bound"] for c in out["configs"])
    assert (tmp_path / "placesensors.png").stat().st_size > 10_000
    assert len((tmp_path / "placesensors.csv").read_text().splitlines()) == 1 + 24 * 2


@pytest.fixture(scope="module")
def twin_runs(tmp_path_factory):
    """The two-region scenario for two seeds, the first recorded to Rerun and journaled."""
    from twin.cli import main

    out = tmp_path_factory.mktemp("gather")
    runs = []
    for seed in (1, 2):
        args = ["run", str(TWO_REGIONS), "--seed", str(seed), "--quiet", "--summary", str(out / f"s{seed}.json")]
        if seed == 1:
            args += ["--rerun", str(out / "s1.rrd"), "--journal", str(out / "s1.jsonl")]
        with pytest.raises(SystemExit) as done:
            main(args)
        assert done.value.code == 0
        runs.append(json.loads((out / f"s{seed}.json").read_text()))
    return out, runs


def test_twin_localizes_the_tags_in_the_regions_consistently(twin_runs):
    _, runs = twin_runs
    nees = []
    for s in runs:
        g = s["gather"]
        regions = shapely.union_all([Polygon(r) for r in
                                     [[[50, 115], [90, 115], [90, 150], [50, 150]], [[200, 35], [240, 35], [240, 75], [200, 75]]]])
        inside = [n for n, t in s["tags"].items() if shapely.contains_xy(regions, *t["true_xy_m"])]
        assert len(inside) == 4
        for name in inside:
            t = s["tags"][name]
            assert t["localized"], (name, t["reason"])
            assert g["tags"][name]["within_5_5U"] and g["tags"][name]["in_regions"]
            assert g["tags"][name]["area_m2"] <= 5.5 * g["u_star_m2"]
            nees.append(t["nees"])
        assert g["locations"] == 3 * g["covering_points"] and g["fraction_above_bound"] == 0.0
        assert g["tour_routed_m"] >= g["tour_length_m"] > g["lemma_9_2_lower_bound_m"]
    nees = np.array(nees)
    # errors consistent with the covariances: 8 NEES values, chi-square(2) each; their sum is
    # chi-square(16): above 39.3 with probability 0.1 %
    assert nees.sum() < 39.3, nees
    assert nees.max() < 13.8, nees


def test_twin_run_records_the_plan(twin_runs):
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from rrd_content import rows

    out, runs = twin_runs
    plan = [json.loads(line) for line in (out / "s1.jsonl").read_text().splitlines() if '"gather_plan"' in line]
    assert len(plan) == 1
    rec = plan[0]
    g = runs[0]["gather"]
    assert len(rec["locations_xy_m"]) == g["locations"] and len(rec["tour_xy_m"]) == g["locations"] + 2
    got = rows(out / "s1.rrd")
    tour = got["local/gather/tour"][0]["LineStrips2D:strips"][0]
    assert np.allclose(np.asarray(tour, dtype=float), rec["tour_xy_m"])
    assert len(got["local/gather/locations"][0]["Points2D:positions"]) == g["locations"]
    assert len(got["local/gather/covering"][0]["LineStrips2D:strips"]) == g["covering_points"]
    assert got["local/gather/regions"]


def test_same_scenario_and_seed_same_plan():
    from twin.missions.gather import GatherParams, plan_gather
    from twin.scenario import lake_polygon, load_scenario

    sc = load_scenario(str(TWO_REGIONS))
    p: GatherParams = sc.mission.settings
    a = plan_gather(p, lake_polygon(sc), (20.0, 20.0), 1.0, 100.0)
    b = plan_gather(p, lake_polygon(sc), (20.0, 20.0), 1.0, 100.0)
    assert np.array_equal(a.tour_xy_m, b.tour_xy_m) and a.cost_s == b.cost_s
    assert a.cost_s == pytest.approx(a.routed_m / 1.0 + 100.0 * (len(a.tour_xy_m) - 2))


def test_a_resumed_gather_ends_as_the_uninterrupted_one(twin_runs, tmp_path):
    import sys

    sys.path.insert(0, str(Path(__file__).parent))
    from journal_tools import cli, write_journal

    from twin.record.journal import read_journal

    out, runs = twin_runs
    full = read_journal(out / "s1.jsonl")
    bear = [i for i, r in enumerate(full) if r["kind"] == "bearing"]
    cut = bear[len(bear) // 2]  # mid-tour, after a bearing (a checkpoint)
    write_journal(tmp_path / "cut.jsonl", full[: cut + 1], torn=True)
    assert cli("run", TWO_REGIONS, "--seed", "1", "--resume", tmp_path / "cut.jsonl", "--quiet",
               "--summary", tmp_path / "cut.json") == 0
    got, want = json.loads((tmp_path / "cut.json").read_text()), runs[0]
    # as the executive's resume: all but wall time, events, the log and the status messages
    # (status messages are counted from the resume on, here and per robot)
    skip = {"wall_time_s", "events", "log", "messages"}
    for s in (got, want):
        for r in s["robots"].values():
            r.pop("messages")
    assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in want.items() if k not in skip}
    after = [r for r in read_journal(tmp_path / "cut.jsonl")[cut + 1:] if r["kind"] == "bearing"]
    assert len(after) == len(bear) - len(bear[: len(bear) // 2 + 1])  # no completed bearing repeated

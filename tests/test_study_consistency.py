"""``twin study consistency``: NEES of localized fixes against chi-square(2), wrong-half
bearings and bound labels over seeds, on the default and winter scenarios (short
missions, few seeds: the numbers are checked against each other and against the world,
not against the thesis)."""

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from twin.studies import consistency

ROOT = Path(__file__).resolve().parents[1]
SHORT = [("mission.duration_s", 5400)]  # 1.5 h: the first few localizations


def read(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def default_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("consistency")
    summary = consistency.run(seeds=2, out_dir=out, scenario=str(ROOT / "scenarios/default.yaml"),
                              estimators=("ekf", "batch"), overrides=SHORT, workers=2)
    return out, summary


def test_one_row_per_localized_fix_and_nees_from_the_row(default_study):
    out, summary = default_study
    rows = read(out / "consistency.csv")
    for name in ("ekf", "batch"):
        mine = [r for r in rows if r["estimator"] == name]
        s = summary["estimators"][name]
        assert s["runs"] == 2 and not s["runs_failed"]
        assert len(mine) == s["localized"] == s["localized_in_summaries"] > 0
        assert len({(r["seed"], r["tag"]) for r in mine}) == len(mine)
    for r in rows:
        e = np.array([float(r["estimate_x_m"]) - float(r["true_x_m"]), float(r["estimate_y_m"]) - float(r["true_y_m"])])
        a, b, c = float(r["cov_xx_m2"]), float(r["cov_xy_m2"]), float(r["cov_yy_m2"])
        det = a * c - b * b
        assert float(r["nees"]) == pytest.approx((c * e[0] ** 2 - 2 * b * e[0] * e[1] + a * e[1] ** 2) / det, rel=1e-9)
        assert float(r["error_m"]) == pytest.approx(math.hypot(*e), rel=1e-12)
        major = math.sqrt(0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b))
        assert float(r["sigma_major_m"]) == pytest.approx(major, rel=1e-9)


def test_json_fractions_match_the_csv(default_study):
    out, summary = default_study
    rows = read(out / "consistency.csv")
    data = json.loads((out / "consistency.json").read_text())
    assert data == json.loads(json.dumps(summary))
    for name, s in data["estimators"].items():
        v = np.array([float(r["nees"]) for r in rows if r["estimator"] == name])
        assert s["nees"]["over_5_99"] == pytest.approx(np.mean(v > 5.991), abs=1e-12)
        assert s["nees"]["over_13_8"] == pytest.approx(np.mean(v > 13.816), abs=1e-12)
        assert s["nees"]["median"] == pytest.approx(np.median(v))
        assert s["nees"]["ks_p"] == pytest.approx(stats.kstest(v, "chi2", args=(2,)).pvalue)


def test_qq_uses_chi_square_2_quantiles(default_study):
    _, summary = default_study
    for s in summary["estimators"].values():
        q = s["qq"]
        assert len(q["p"]) == len(q["chi2"]) == len(q["nees"]) > 0
        assert np.allclose(q["chi2"], stats.chi2.ppf(q["p"], 2), rtol=1e-12)
        assert np.all(np.diff(q["nees"]) >= 0)
    assert consistency.CHI2_2_95 == pytest.approx(stats.chi2.ppf(0.95, 2))
    assert consistency.CHI2_2_999 == pytest.approx(stats.chi2.ppf(0.999, 2))


def test_wrong_half_from_the_true_direction(default_study):
    out, summary = default_study
    bearings = read(out / "consistency-bearings.csv")
    fixes = read(out / "consistency.csv")
    used = [b for b in bearings if b["used_rad"] != ""]
    assert used
    for b in used:
        off = abs((float(b["used_rad"]) - float(b["true_direction_rad"]) + math.pi) % (2 * math.pi) - math.pi)
        assert float(b["used_off_deg"]) == pytest.approx(math.degrees(off), abs=1e-9)
        assert int(b["wrong_half"]) == int(off > math.pi / 2)
    for name, s in summary["estimators"].items():
        mine = [b for b in used if b["estimator"] == name and b["ok"] == "1"]
        assert s["bearings"]["used"] == len(mine)
        assert s["bearings"]["wrong_half"] == sum(int(b["wrong_half"]) for b in mine)
    for f in fixes:
        n = sum(1 for b in used if (b["estimator"], b["seed"], b["tag"]) == (f["estimator"], f["seed"], f["tag"])
                and b["wrong_half"] == "1")
        assert int(f["wrong_half_bearings"]) == n


def test_a_row_repeats_with_its_seed(default_study):
    """The row's seed and overrides reproduce the fix with ``twin run`` (here in-process)."""
    from twin.scenario import load_scenario
    from twin.world import run

    out, _ = default_study
    row = read(out / "consistency.csv")[0]
    sc = load_scenario(ROOT / "scenarios/default.yaml", overrides=SHORT + [("mission.estimator", row["estimator"])],
                       seed=int(row["seed"]))
    assert f"--seed {row['seed']}" in row["repro"] and f"mission.estimator={row['estimator']}" in row["repro"]
    tag = run(sc)["tags"][row["tag"]]
    assert tag["localized"]
    assert tag["estimate_xy_m"] == [float(row["estimate_x_m"]), float(row["estimate_y_m"])]


def test_bound_labels_and_plot(default_study):
    out, summary = default_study
    runs = read(out / "consistency-runs.csv")
    for name, s in summary["estimators"].items():
        mine = [r for r in runs if r["estimator"] == name and r["within_bound"] != ""]
        assert s["bounds"]["labelled"] == len(mine) > 0
        assert s["bounds"]["within"] == sum(int(r["within_bound"]) for r in mine)
        for r in mine:  # the label is the comparison it names (the reason text rounds to 1 s)
            t, b = float(r["time_s"]), float(r["bound_s"])
            if abs(t - b) > 1.0:
                assert int(r["within_bound"]) == int(t <= b)
    import matplotlib.image as mpimg

    img = mpimg.imread(out / "consistency.png")
    assert img.shape[0] > 400 and img.shape[1] > 800  # two estimators x three panels


def test_cli_winter(tmp_path, capsys):
    from twin.cli import main

    out = tmp_path / "w"
    with pytest.raises(SystemExit) as exc:
        main(["study", "consistency", "--seeds", "1", "--scenario", str(ROOT / "scenarios/winter.yaml"),
              "--estimators", "gsf", "--set", "mission.duration_s=5400", "--out", str(out)])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "gsf" in text and "wrote" in text
    data = json.loads((out / "consistency.json").read_text())
    s = data["estimators"]["gsf"]
    rows = read(out / "consistency.csv")
    assert list(data["estimators"]) == ["gsf"] and len(rows) == s["localized"] == s["localized_in_summaries"]
    bearings = read(out / "consistency-bearings.csv")
    assert s["bearings"]["taken"] == len(bearings) > 0
    assert s["bearings"]["failed"] == sum(b["ok"] == "0" for b in bearings)
    for b in bearings:  # the rover stands still while it measures: GPS error only, metres not tens
        assert float(b["sensor_error_m"]) < 15.0


def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    from twin.cli import main

    for argv in (["--seeds", "0"], ["--estimators", "kalman"], ["--set", "mission.estimator=nope"],
                 ["--scenario", str(tmp_path / "missing.yaml")], ["--trials", "3"]):
        with pytest.raises(SystemExit) as exc:
            main(["study", "consistency", "--out", str(tmp_path / "x"), *argv])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err and "\n" not in err
    assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as exc:
        main(["study", "beta-cautious", "--seeds", "2"])
    assert exc.value.code == 2


def test_bound_labels_come_from_localization_records_when_the_summary_has_them():
    tag = {"localized": True, "reason": "localized: 4 bearings; 467 s, Theorem 5.1 bound 469 s (within)"}
    records = [{"tag": "carp01", "time_s": 600.0, "bound_s": 500.0, "within_bound": False, "why_over": "2 rejected"},
               {"tag": "carp02", "time_s": 100.0, "bound_s": 300.0, "within_bound": True, "why_over": None},
               {"tag": "carp01", "time_s": 50.0, "bound_s": None, "within_bound": None, "why_over": "no bound"}]
    got = consistency._bound_records("carp01", tag, records)
    assert [(r["time_s"], r["bound_s"], r["within_bound"], r["why_over"], r["label_source"]) for r in got] == [
        (600.0, 500.0, 0, "2 rejected", "localization"), (50.0, "", "", "no bound", "localization")]
    assert consistency._bound_records("carp03", tag, records) == []  # records, none for this tag: no run
    old = consistency._bound_records("carp01", tag, None)  # a summary without records: the reason text
    assert [(r["time_s"], r["bound_s"], r["within_bound"], r["label_source"]) for r in old] == [
        (467.0, 469.0, 1, "reason")]
    over = dict(tag, reason="localized: 3 bearings; 606 s, Theorem 5.1 bound 518 s (over: bearings took longer)")
    assert consistency._bound_records("carp01", over, None)[0]["within_bound"] == 0

"""``twin study pursuit`` (twin.studies.pursuit) and ``twin pursuit --rerun`` read back."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from rrd_content import component, rows
from twin.cli import main
from twin.pursuit import lion_man, theory
from twin.studies import pursuit as study


def twin(*argv) -> int:
    with pytest.raises(SystemExit) as exc:
        main(list(argv))
    return exc.value.code


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("pursuit")
    summary = study.run(trials=1, out_dir=out, workers=1, open_alphas=(math.pi / 4, math.pi / 2), open_turns=300,
                        lm_alphas=(math.pi / 6,), multiples=(0.5, 1.0), horizon=200, escape_alphas=())
    return out, summary


def test_study_writes_csv_png_json_with_the_issue_fields(small_study):
    out, summary = small_study
    data = json.loads((out / "pursuit.json").read_text())
    assert (out / "pursuit.png").stat().st_size > 10_000
    with open(out / "pursuit.csv") as fh:
        csv_rows = list(csv.DictReader(fh))
    assert len(csv_rows) == data["runs"] == 2 * 3 + 2
    assert len(data["open_plane"]) == 6
    for r in data["open_plane"]:
        assert set(r) >= {"alpha", "policy", "rate", "corollary_rate"}
        assert r["corollary_rate"] == pytest.approx(1 / math.cos(r["alpha"] / 2) - 1)
        assert r["rate"] > r["corollary_rate"] and r["min_margin"] >= 0.0
    cells = data["lion_man"]
    assert [c["arena_radius"] for c in cells] == pytest.approx([m * math.sqrt(2) / math.tan(math.pi / 6) for m in (0.5, 1.0)])
    for c in cells:  # at and below r / tan(alpha): Theorem 11.3
        assert set(c) >= {"arena_radius", "alpha", "capture_radius", "winner", "turns"}
        assert c["winner"] == "pursuer" and 1 <= c["turns"] <= 200
        assert c["capture_radius"] == pytest.approx(math.sqrt(2))


def test_study_is_reproducible(small_study, tmp_path):
    _, first = small_study
    again = study.run(trials=1, out_dir=tmp_path, workers=1, plot=False, open_alphas=(math.pi / 4, math.pi / 2),
                      open_turns=300, lm_alphas=(math.pi / 6,), multiples=(0.5, 1.0), horizon=200, escape_alphas=())
    for k in ("open_plane", "lion_man"):
        assert again[k] == first[k]


def test_pursuit_game_recorded_to_rerun_and_read_back(tmp_path, capsys):
    path = tmp_path / "game.rrd"
    assert twin("pursuit", "lion-man", "--alpha-deg", "22.5", "--evader", "flee", "--rerun", str(path)) == 0
    assert "pursuer wins" in capsys.readouterr().out
    alpha, r = math.radians(22.5), math.sqrt(2)
    R = theory.pursuer_win_radius(alpha, r)
    g = lion_man.play_lion_man(R, alpha, r, lion_man.FleeingEvader(alpha, 1.0), 500)
    got = rows(path)
    pursuer = [row for row in got["game/pursuer"] if not row["static"]]
    assert [row["turn"] for row in pursuer] == list(range(g.turns + 1))
    pos = np.array([v[0] for v in component(got["game/pursuer"], "positions")])
    assert np.allclose(pos, g.pursuer)
    ev = np.array([v[0] for v in component(got["game/evader"], "positions")])
    assert np.allclose(ev, g.evader)
    assert np.allclose(np.ravel(component(got["plots/separation"], "scalars")), g.separation)
    bearing = component(got["game/bearing"], "strips")
    assert len(bearing) == g.turns and len(bearing[0]) == 3  # measured bearing and the +-alpha cone
    b0 = np.array(bearing[0][0])
    assert math.remainder(math.atan2(*(b0[1] - b0[0])[::-1]) - g.bearing[0], 2 * math.pi) == pytest.approx(0, abs=1e-5)
    assert len(component(got["game/covered"], "strips")) == g.turns - 1  # from the first step off the centre
    assert "pursuer wins after" in str(got["log/result"])


def test_pursuit_cli_refuses_bad_input_with_one_line(capsys):
    assert twin("pursuit", "lion-man", "--alpha-deg", "60") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--alpha-deg" in err[0]
    assert twin("pursuit", "open-plane", "--policy", "covering") == 2
    assert "--policy" in capsys.readouterr().err

"""``twin locate``: hand-taken field bearings (degrees clockwise from north) to tag fixes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from twin.cli import main
from twin.cli.locate import (
    EARTH_RADIUS_M,
    Row,
    project_equirectangular,
    unproject_equirectangular,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "scenarios" / "examples" / "hand_bearings.csv"


def _run(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["locate", *argv])
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def _compass(from_xy, to_xy):
    """Field bearing, degrees clockwise from north, from one point to another."""
    dx, dy = to_xy[0] - from_xy[0], to_xy[1] - from_xy[1]
    return math.degrees(math.atan2(dx, dy)) % 360.0


def test_compass_convention_exact_fix(tmp_path, capsys):
    # NE from the origin and NW from (100, 0) cross at (50, 50)
    p = tmp_path / "b.csv"
    p.write_text("tag,x_m,y_m,bearing_deg\nA,0,0,45\nA,100,0,315\nA,50,-50,0\n")
    out_json = tmp_path / "out.json"
    code, out, err = _run([str(p), "--json", str(out_json)], capsys)
    assert code == 0, err
    rec = json.loads(out_json.read_text())["tags"]["A"]
    assert np.allclose(rec["estimate_xy_m"], [50.0, 50.0], atol=1e-6)
    assert rec["bearings"] == 3 and rec["method"] == "batch" and rec["located"]
    C = np.array(rec["cov_m2"])
    assert np.allclose(C, C.T) and np.all(np.linalg.eigvalsh(C) > 0)
    assert "tag A: 3 bearings used" in out and "50.0 m east" in out


def test_noisy_tags_are_located_by_every_method(tmp_path, capsys):
    rng = np.random.default_rng(42)
    truths = {"t1": (120.0, 80.0), "t2": (-60.0, 200.0)}
    lines = ["tag,x_m,y_m,bearing_deg,sigma_deg"]
    for tag, t in truths.items():
        for ang in np.linspace(0, 2 * math.pi, 8, endpoint=False):
            s = (t[0] + 150 * math.cos(ang), t[1] + 150 * math.sin(ang))
            b = _compass(s, t) + rng.normal(0, 3.0)
            lines.append(f"{tag},{s[0]:.2f},{s[1]:.2f},{b:.2f},3")
    p = tmp_path / "b.csv"
    p.write_text("\n".join(lines) + "\n")
    for method in ("batch", "ekf", "mhekf", "gsf"):
        out_json = tmp_path / f"{method}.json"
        code, out, err = _run([str(p), "--method", method, "--json", str(out_json)], capsys)
        assert code == 0, err
        data = json.loads(out_json.read_text())
        assert data["method"] == method
        for tag, t in truths.items():
            rec = data["tags"][tag]
            assert rec["method"] == method and rec["bearings"] == 8
            # 8 bearings at 150 m, sigma 3 deg: std ~ 150 * 0.052 / 2 ~ 4 m per axis
            assert np.linalg.norm(np.array(rec["estimate_xy_m"]) - t) < 12.0
            sd = np.sqrt(np.diag(rec["cov_m2"]))
            assert np.all((1.5 < sd) & (sd < 8.0))
            e = rec["ellipse"]
            assert e["semi_major_m"] >= e["semi_minor_m"] > 0
            assert 0.0 <= e["major_axis_deg_from_north"] < 180.0


def test_unreadable_rows_reported_by_line_and_skipped(tmp_path, capsys):
    p = tmp_path / "b.csv"
    p.write_text(
        "# comment line\n"
        "tag,x_m,y_m,bearing_deg\n"
        "A,0,0,45\n"
        "A,100,0,abc\n"  # line 4
        "A,100,0\n"  # line 5
        "\n"
        "A,100,0,315\n"
        ",5,5,10\n"  # line 8
        "A,1e999,0,10\n"  # line 9
        "A,0,100,400\n"  # line 10
    )
    out_json = tmp_path / "o.json"
    code, out, err = _run([str(p), "--json", str(out_json)], capsys)
    assert code == 0
    assert f"{p}:4: bearing_deg: 'abc' is not a number" in err
    assert f"{p}:5: row: expected 4 columns, got 3" in err
    assert f"{p}:8: tag: empty" in err
    assert f"{p}:9: x_m: " in err
    assert f"{p}:10: bearing_deg: 400 is not in [-360, 360]" in err
    assert "skipped 5 unreadable row(s): lines 4, 5, 8, 9, 10" in err
    data = json.loads(out_json.read_text())
    assert [r["line"] for r in data["skipped_rows"]] == [4, 5, 8, 9, 10]
    assert data["tags"]["A"]["bearings"] == 2 and data["tags"]["A"]["lines"] == [3, 7]
    assert np.allclose(data["tags"]["A"]["estimate_xy_m"], [50.0, 50.0], atol=1e-6)


def test_nothing_usable_exits_2(tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text("tag,x_m,y_m,bearing_deg\nA,x,0,1\n")
    code, _, err = _run([str(p)], capsys)
    assert code == 2 and f"{p}: no usable bearings" in err
    q = tmp_path / "hdr.csv"
    q.write_text("tag,east,north,bearing_deg\nA,0,0,1\n")
    code, _, err = _run([str(q)], capsys)
    assert code == 2 and f"{q}:1: header: missing column x_m,y_m (or lat,lon)" in err
    code, _, err = _run([str(tmp_path / "missing.csv")], capsys)
    assert code == 2 and "cannot read" in err
    e = tmp_path / "empty.csv"
    e.write_text("")
    code, _, err = _run([str(e)], capsys)
    assert code == 2 and "no header" in err


def test_degenerate_tag_is_reported_exit_1(tmp_path, capsys):
    p = tmp_path / "b.csv"
    p.write_text("tag,x_m,y_m,bearing_deg\nA,0,0,45\nA,100,0,315\nB,0,0,90\n")
    out_json = tmp_path / "o.json"
    code, out, _ = _run([str(p), "--json", str(out_json)], capsys)
    assert code == 1
    assert "tag B: 1 bearing used" in out and "not located: degenerate" in out
    data = json.loads(out_json.read_text())
    assert data["tags"]["A"]["located"] and not data["tags"]["B"]["located"]
    assert all(v is not None for v in np.ravel(data["tags"]["B"]["cov_m2"]))  # finite


def test_lat_lon_rows(tmp_path, capsys):
    lat0, lon0 = 44.97, -93.23
    m_per_deg_lat = EARTH_RADIUS_M * math.pi / 180.0
    m_per_deg_lon = m_per_deg_lat * math.cos(math.radians(lat0))
    target = (lat0 + 80.0 / m_per_deg_lat, lon0 + 60.0 / m_per_deg_lon)  # 60 m E, 80 m N
    sensors = [(0.0, 0.0), (150.0, 0.0), (0.0, 160.0), (140.0, 170.0)]
    lines = ["tag,lat,lon,bearing_deg"]
    for x, y in sensors:
        lat, lon = lat0 + y / m_per_deg_lat, lon0 + x / m_per_deg_lon
        lines.append(f"T,{lat:.8f},{lon:.8f},{_compass((x, y), (60.0, 80.0)):.4f}")
    p = tmp_path / "ll.csv"
    p.write_text("\n".join(lines) + "\n")
    out_json = tmp_path / "o.json"
    code, out, err = _run([str(p), "--json", str(out_json)], capsys)
    assert code == 0, err
    data = json.loads(out_json.read_text())
    assert data["frame"]["kind"] == "equirectangular"
    lat, lon = data["tags"]["T"]["estimate_lat_lon"]
    err_m = math.hypot((lat - target[0]) * m_per_deg_lat, (lon - target[1]) * m_per_deg_lon)
    assert err_m < 0.5
    assert "lat 44.97" in out


def test_projection_roundtrip_and_dateline():
    rows = [Row(i + 2, "t", 10.0 + 0.001 * i, 179.9995 + 0.0005 * i, 0.0, None) for i in range(3)]
    xy, lat0, lon0 = project_equirectangular(rows)
    assert lat0 == pytest.approx(10.001)
    assert abs(((lon0 - 180.0 + 180.0) % 360.0) - 180.0) < 1e-9  # mean lon is +-180
    assert xy[2][0] - xy[0][0] == pytest.approx(
        EARTH_RADIUS_M * math.cos(math.radians(lat0)) * math.radians(0.001), rel=1e-9)
    for r, (x, y) in zip(rows, xy):
        lat, lon = unproject_equirectangular(x, y, lat0, lon0)
        assert lat == pytest.approx(r.a, abs=1e-12)
        assert abs(((lon - r.b + 180.0) % 360.0) - 180.0) < 1e-9


def test_shipped_example(capsys):
    code, out, err = _run([str(EXAMPLE)], capsys)
    assert code == 0, err
    assert "tag carp-07: 5 bearings used" in out and "tag carp-12: 4 bearings used" in out

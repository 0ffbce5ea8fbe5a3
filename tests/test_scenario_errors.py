"""Every malformed scenario gives one line ``FILE:LINE: path: what``, exit code 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from twin.cli import main

BAD_DIR = Path(__file__).parent / "data" / "bad"
BAD = sorted(BAD_DIR.glob("*.yaml"))
BAD_CSV = sorted(BAD_DIR.glob("*.csv"))


def expectation(path: Path) -> tuple[int, str]:
    first = path.read_bytes().split(b"\n", 1)[0].decode("utf-8")  # the rest may be hostile bytes
    m = re.match(r"# expect: (\d+): (.*)", first)
    assert m, f"{path} lacks its '# expect: LINE: text' header"
    return int(m.group(1)), m.group(2)


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_file_gives_one_line_error(path, capsys):
    line, text = expectation(path)
    with pytest.raises(SystemExit) as exit_info:
        main(["validate", str(path)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err, err
    assert err.startswith(f"{path}:{line}: "), err
    assert text in err, err


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_file_is_refused_by_run_as_by_validate(path, capsys):
    # what validate refuses, run refuses with the same line, before writing anything
    line, text = expectation(path)
    with pytest.raises(SystemExit) as exit_info:
        main(["run", str(path), "--until", "60", "--quiet"])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = captured.err.strip()
    assert "\n" not in err and err.startswith(f"{path}:{line}: ") and text in err, err


@pytest.mark.parametrize("path", BAD_CSV, ids=[p.stem for p in BAD_CSV])
def test_bad_bearings_file_names_the_line(path, capsys):
    line, text = expectation(path)
    with pytest.raises(SystemExit) as exit_info:
        main(["locate", str(path)])
    assert exit_info.value.code in (0, 1, 2)
    err = capsys.readouterr().err.strip().splitlines()
    assert any(e.startswith(f"{path}:{line}: ") and text in e for e in err), err
    assert all(e.startswith(f"{path}:") for e in err), err


def test_corpus_is_large_enough():
    assert len(BAD) >= 50 and len(BAD_CSV) >= 5


def test_cli_prints_no_traceback_and_exits_2():
    path = Path(__file__).parent / "data" / "bad" / "wrong_type.yaml"
    proc = subprocess.run([sys.executable, "-m", "twin", "run", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert proc.stdout == ""


def test_missing_file(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["validate", "no/such/file.yaml"])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.startswith("no/such/file.yaml:0: cannot read")


def test_bad_override_names_the_field(capsys):
    small = Path(__file__).parent / "data" / "small.yaml"
    with pytest.raises(SystemExit) as exit_info:
        main(["run", str(small), "--set", "robots[0].speed_mps=-2", "--quiet"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"{small}:") and "robots[0].speed_mps: must be positive" in err


def test_validate_ok(capsys):
    small = Path(__file__).parent / "data" / "small.yaml"
    with pytest.raises(SystemExit) as exit_info:
        main(["validate", str(small)])
    assert exit_info.value.code == 0
    assert "ok" in capsys.readouterr().out


SMALL = Path(__file__).parent / "data" / "small.yaml"
BAD_SETS = [
    "robots[x].speed_mps=1",  # issue 21: ValueError
    "robots[0]].speed_mps=1",
    "name=[a, b",  # issue 21: a YAML error, printed on several lines
    'name="\\ud800"',
    "name=!!python/object:os.system echo",
    "mission.duration_s=1" + "0" * 400,
    "description=" + "[" * 200 + "]" * 200,
    "=3",
    "speed",
]


@pytest.mark.parametrize("command", ["run", "calibrate", "sweep", "hil"])
@pytest.mark.parametrize("override", BAD_SETS, ids=range(len(BAD_SETS)))
def test_bad_set_is_one_line_in_every_command(command, override, tmp_path, capsys):
    argv = [command, str(SMALL), "--set", override]
    argv += ["--out", str(tmp_path / "out"), "--runs", "1"] if command == "sweep" else []
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "internal error" not in err, err
    assert "--set" in err, err
    assert not (tmp_path / "out").exists()

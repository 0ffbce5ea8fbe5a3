"""Every malformed scenario gives one line ``FILE:LINE: path: what``, exit code 2."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from twin.cli import main

BAD = sorted((Path(__file__).parent / "data" / "bad").glob("*.yaml"))


def expectation(path: Path) -> tuple[int, str]:
    m = re.match(r"# expect: (\d+): (.*)", path.read_text().splitlines()[0])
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


def test_corpus_is_large_enough():
    assert len(BAD) >= 20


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

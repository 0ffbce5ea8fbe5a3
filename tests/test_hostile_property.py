"""Property tests: the shipped scenarios and bearings, mutated as a hostile user would.

Whatever the mutation, a command ends with exit 0 or its one-line error (exit 2; ``locate``
may also exit 1 for a tag it cannot locate), never a traceback, an internal error or a
hang; a mutated scenario that validates runs (with a short ``--until``); a mutation that
changes nothing a scenario means (comments, layout, key order) changes nothing it does.
Seeded (``derandomize``) and small budgets: the file takes tens of seconds.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import re
import signal
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twin.cli import main
from twin.scenario import ScenarioError, load_scenario, load_scenario_text, parse_override

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted([*ROOT.glob("scenarios/*.yaml"), *ROOT.glob("scenarios/whatif/*.yaml"),
                    *(ROOT / "tests" / "data" / n for n in ("small.yaml", "executive_short.yaml", "hil.yaml"))])
TEXTS = {p: p.read_text(encoding="utf-8") for p in SCENARIOS}
BEARINGS = (ROOT / "scenarios" / "examples" / "hand_bearings.csv").read_text(encoding="utf-8")

HANG_S = 30  # wall seconds an example may take before it counts as a hang (a busy 2-core machine)
COMMON = dict(derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

EXTREMES = ["0", "-0", "-1", "1", "0.01", "1e-300", "5e-324", "1e308", "-1e308", "1.0e+308", ".inf", "-.inf",
            ".nan", "1" + "0" * 30, "1" + "0" * 400, "9" * 5000, "0x7fffffffffffffff", "1e6", "30", "1000",
            "-999999", "1:30:00", "true", "null", "''", "[]", "{}", "x"]
MILD = ["0", "1", "2", "0.5", "0.001", "3", "10", "25", "30", "45", "100", "500", "1000", "5000", "1e5", "-1", "-5"]
SNIPPETS = ["x: &a [*a]\n", "name: !!python/object:os.system echo\n", "bad: \"\x00\"\n", 'name: "\\ud800"\n',
            "deep: " + "[" * 60 + "]" * 60 + "\n", "<<: {seed: 1}\n", "unknown_key: 1\n", "\t- tab\n", "---\n",
            "a: &b [1, 2, 3]\nc: [*b, *b, *b, *b]\n", "name: \x07\n", "? [1, 2]\n: 3\n", "%YAML 1.1\n",
            "!!binary aGVsbG8=\n", "seed: -5\n", "mission: {controller: executive}\n", "lake: 3\n", "robots: []\n"]
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?(?![\w.])")


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: float):
    def on_alarm(*_):
        raise Hang(f"no answer within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def twin(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), time_limit(HANG_S):
        try:
            main([str(a) for a in argv])
            code = 0
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def assert_one_line_or_ok(code: int, err: str, path: Path) -> None:
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 0:
        return
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}:"), err


# ----------------------------------------------------------------- mutations
@st.composite
def mutated_scenario(draw, values=EXTREMES, edits=True):
    """(source file, mutated text): numbers replaced, snippets inserted, spans cut."""
    src = draw(st.sampled_from(SCENARIOS))
    text = TEXTS[src]
    for _ in range(draw(st.integers(1, 3))):
        kinds = ["number"] + (["snippet", "cut", "duplicate", "truncate", "char"] if edits else [])
        kind = draw(st.sampled_from(kinds))
        if kind == "number":
            spots = list(NUMBER.finditer(text))
            if spots:
                m = spots[draw(st.integers(0, len(spots) - 1))]
                text = text[: m.start()] + draw(st.sampled_from(values)) + text[m.end():]
        elif kind == "snippet":
            lines = text.splitlines(keepends=True)
            i = draw(st.integers(0, len(lines)))
            text = "".join(lines[:i]) + draw(st.sampled_from(SNIPPETS)) + "".join(lines[i:])
        elif kind == "cut":
            a = draw(st.integers(0, len(text)))
            text = text[:a] + text[a + draw(st.integers(1, 80)):]
        elif kind == "duplicate" and text:
            lines = text.splitlines(keepends=True)
            i = draw(st.integers(0, len(lines) - 1))
            text = "".join(lines[: i + 1]) + lines[i] + "".join(lines[i + 1:])
        elif kind == "truncate":
            text = text[: draw(st.integers(0, len(text)))]
        else:
            a = draw(st.integers(0, len(text)))
            text = text[:a] + draw(st.characters(codec=None, max_codepoint=0x10FFFF)) + text[a:]
    return src, text


def write(path: Path, text: str) -> None:
    path.write_bytes(text.encode("utf-8", "surrogatepass"))  # a lone surrogate: bytes that are not UTF-8


# ----------------------------------------------------------------- scenario files
def validate_mutant(case, tmp_path) -> tuple[Path, int, str]:
    """Write a mutated scenario and ``twin validate`` it: (path, exit code, stdout)."""
    src, text = case
    path = tmp_path / src.name
    write(path, text)
    code, out, err = twin("validate", path)
    assert_one_line_or_ok(code, err, path)
    return path, code, out


@settings(max_examples=100, **COMMON)
@given(case=mutated_scenario())
def test_mutated_scenario_validates_or_gives_its_line(case, tmp_path):
    path, code, out = validate_mutant(case, tmp_path)
    if code == 0:
        assert out.startswith(f"{path}: ok: ")


@settings(max_examples=12, **COMMON)
@given(case=mutated_scenario(values=MILD, edits=False))
def test_what_validates_runs(case, tmp_path):
    path, code, _ = validate_mutant(case, tmp_path)
    if code != 0:
        return
    code, _, err = twin("run", path, "--until", 300, "--quiet", "--summary", tmp_path / "s.json")
    assert code == 0, err
    assert json.loads((tmp_path / "s.json").read_text())["sim_time_s"] <= 300


def _restyle(text: str, rng: random.Random) -> str:
    """The same tree, written another way: keys shuffled, flow or block style, comments."""
    tree = yaml.safe_load(text)

    def shuffle(v):
        if isinstance(v, dict):
            items = list(v.items())
            rng.shuffle(items)
            return {k: shuffle(x) for k, x in items}
        if isinstance(v, list):
            return [shuffle(x) for x in v]
        return v

    body = yaml.safe_dump(shuffle(tree), sort_keys=False, default_flow_style=rng.choice([False, None]),
                          width=rng.choice([40, 80, 1000]), allow_unicode=True)
    return "# restyled\n\n" + body + "\n# the end\n"


@settings(max_examples=20, **COMMON)
@given(src=st.sampled_from(SCENARIOS), seed=st.integers(0, 2**32 - 1))
def test_layout_changes_nothing(src, seed):
    original = load_scenario_text(TEXTS[src], str(src))
    restyled = load_scenario_text(_restyle(TEXTS[src], random.Random(seed)), str(src))
    assert restyled == original


def test_layout_changes_nothing_in_the_run(tmp_path):
    src = ROOT / "tests" / "data" / "executive_short.yaml"
    path = tmp_path / src.name
    write(path, _restyle(TEXTS[src], random.Random(1)))
    summaries = []
    for f in (src, path):
        assert twin("run", f, "--until", 900, "--quiet", "--summary", tmp_path / "s.json")[0] == 0
        s = json.loads((tmp_path / "s.json").read_text())
        summaries.append({k: v for k, v in s.items() if k not in ("wall_time_s", "source")})
    assert summaries[0] == summaries[1]


# ----------------------------------------------------------------- --set overrides
FIELD_PATHS = ["seed", "name", "mission.duration_s", "mission.params.laps", "mission.params.detection_range_m",
               "robots[0].speed_mps", "robots[0].antenna.front_back_db", "battery.capacity_wh",
               "lake.outline", "lake.outline[0]", "tags[0].position", "comms.links", "robots[9].name"]


@settings(max_examples=60, **COMMON)
@given(src=st.sampled_from(SCENARIOS),
       path=st.one_of(st.sampled_from(FIELD_PATHS), st.text(max_size=20)),
       value=st.one_of(st.sampled_from(EXTREMES + SNIPPETS), st.text(max_size=30)))
def test_any_set_loads_or_gives_one_line(src, path, value):
    try:
        with time_limit(HANG_S):
            load_scenario(src, overrides=[parse_override(f"{path}={value}", str(src))])
    except ScenarioError as exc:
        line = exc.one_line()
        assert "\n" not in line and line.startswith(f"{src}:")


# ----------------------------------------------------------------- bearings CSVs
CELLS = ["1e308", "-1e308", "nan", "inf", "-inf", "5e-324", "", "x", "1e15", "1e100", "9e6", "-1e7", "0", "-0",
         "360", "-360", "361", "1e-300", "180", "0.01", "carp-07", "é", "\"", "a,b", "9" * 400]


@st.composite
def mutated_bearings(draw):
    lines = BEARINGS.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        kind = draw(st.sampled_from(["cell", "cell", "cell", "drop", "copy", "text", "many"]))
        if kind == "cell":
            cells = lines[i].split(",")
            cells[draw(st.integers(0, len(cells) - 1))] = draw(st.sampled_from(CELLS))
            lines[i] = ",".join(cells)
        elif kind == "drop":
            del lines[i]
        elif kind == "copy":
            lines.insert(i, lines[i])
        elif kind == "text":
            lines[i] = draw(st.text(max_size=40))
        else:
            lines += [lines[i]] * draw(st.integers(1, 300))
        if not lines:
            break
    return "\n".join(lines) + "\n"


@settings(max_examples=60, **COMMON)
@given(text=mutated_bearings(), method=st.sampled_from(["batch", "ekf", "mhekf", "gsf"]),
       ambiguous=st.booleans())
def test_mutated_bearings_locate_or_name_the_line(text, method, ambiguous, tmp_path):
    path = tmp_path / "bearings.csv"
    write(path, text)
    argv = ["locate", path, "--method", method, "--json", tmp_path / "out.json"] + (["--ambiguous"] if ambiguous else [])
    code, out, err = twin(*argv)
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err and "Warning" not in err, err
    assert all(line.startswith(f"{path}:") for line in err.strip().splitlines()), err
    if code != 2:
        json.loads((tmp_path / "out.json").read_text())  # strict JSON (no NaN), complete


@pytest.mark.parametrize("rows", [2001])
def test_bearings_file_over_the_row_limit(rows, tmp_path):
    path = tmp_path / "many.csv"
    path.write_text("tag,x_m,y_m,bearing_deg\n" + "a,0,0,45\n" * rows)
    code, _, err = twin("locate", path)
    assert code == 2 and err.strip() == f"{path}:{rows + 1}: more than 2,000 bearing rows (the limit for one file)"


def test_scenario_file_over_the_size_limit(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(TEXTS[SCENARIOS[0]] + "#" * (1 << 20))
    code, _, err = twin("validate", path)
    assert code == 2 and err.strip() == f"{path}:0: file is larger than 1,048,576 bytes (the limit for a scenario file)"

"""``--resume`` with the executive: cut the journal at checkpoints (and between them),
resume, and end exactly as the uninterrupted run; bearings before the last checkpoint
are not repeated, those after it are taken again (the same ones)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from journal_tools import cli, write_journal

from twin.record.journal import read_journal

SCENARIO = Path(__file__).parent / "data" / "executive_short.yaml"


def _bearings(records):
    return [(b["tag"], b["t_s"], b["z_rad"]) for b in records if b["kind"] == "bearing"]


@pytest.fixture(scope="module")
def full_journal(tmp_path_factory):
    path = tmp_path_factory.mktemp("journal") / "full.jsonl"
    assert cli("run", SCENARIO, "--journal", path, "--quiet") == 0
    return read_journal(path)


def _checkpoints(records):
    out = []
    for r in records:
        if r["kind"] == "checkpoint":
            st = {k: v for k, v in r["state"].items() if k != "n_events"}
            out.append((r["t_s"], r["step"], st, r["truth"]))
    return out


def _same_summary(got: dict, want: dict) -> None:
    # what the executive's docstring says differs: wall time, SimPy event count, the log (resume line)
    skip = {"wall_time_s", "events", "log"}
    assert {k: v for k, v in got.items() if k not in skip} == {k: v for k, v in want.items() if k not in skip}


def test_a_resumed_executive_ends_exactly_as_the_uninterrupted_one(tmp_path, full_journal):
    end = full_journal[-1]["summary"]
    assert end["controller"] == "executive" and end["tags_localized"] >= 1
    full_b = _bearings(full_journal)
    assert len(full_b) >= 4
    cps = [i for i, r in enumerate(full_journal) if r["kind"] == "checkpoint"]
    bear = [i for i, r in enumerate(full_journal) if r["kind"] == "bearing"]
    todo = [i for i in cps if full_journal[i]["state"]["todo"]]  # between two localizations
    assert len(todo) == 1
    first = [i for i in bear if i < todo[0]]
    second = [i for i in bear if i > todo[0]]
    assert first and second
    # at the first checkpoint, mid-localization (bearings after the last checkpoint), between two
    # localizations, in the second one, after it, at the last checkpoint and just before the end
    cuts = sorted({cps[0], first[len(first) // 2], todo[0], second[0],
                   next(i for i in cps if i > bear[-1]), cps[-1], len(full_journal) - 3})
    for k, cut in enumerate(cuts):
        path = tmp_path / f"cut{k}.jsonl"
        write_journal(path, full_journal[:cut + 1], torn=k % 2 == 1)
        summary = tmp_path / f"cut{k}.json"
        assert cli("run", SCENARIO, "--resume", path, "--quiet", "--summary", summary) == 0
        recs = read_journal(path)
        at = next(i for i, r in enumerate(recs) if r["kind"] == "resume")
        assert [r["kind"] for r in recs].count("resume") == 1 and recs[-1]["kind"] == "run_end"
        last_cp = max(i for i in cps if i <= cut)
        kept = _bearings(full_journal[:last_cp + 1])  # completed at the checkpoint: not repeated
        before, after = _bearings(recs[:at]), _bearings(recs[at:])
        assert before == full_b[:len(before)]
        assert kept + after == full_b, (cut, full_journal[cut]["kind"])
        assert any("bearings after the last checkpoint are repeated" in r.get("text", "")
                   for r in recs[at:] if r["kind"] == "log")
        _same_summary(recs[-1]["summary"], end)
        # the executive's state (budget, odometer, counts, ...) and the world at every later
        # checkpoint are the uninterrupted run's (the log holds one line more: the resume)
        redo = full_journal[last_cp]["state"]["leg"] is None  # a lane restarts: its checkpoint is taken again
        assert _checkpoints(recs[at:]) == _checkpoints(full_journal[last_cp + (0 if redo else 1):])


def test_multi_robot_executive_refuses_to_resume(tmp_path, capsys):
    path = tmp_path / "multi.jsonl"
    scen = tmp_path / "multi.yaml"
    doc = yaml.safe_load(SCENARIO.read_text())
    doc["robots"].append({"name": "boat2", "start": {"x_m": 40, "y_m": 30}})
    scen.write_text(yaml.safe_dump(doc))
    assert cli("run", scen, "--journal", path, "--quiet", "--until", "120") == 0
    recs = read_journal(path)
    part = [r for r in recs if r["kind"] != "run_end"]
    write_journal(path, part)
    assert cli("run", scen, "--resume", path, "--quiet") == 2
    assert "single-robot missions only" in capsys.readouterr().err
    assert len(read_journal(path)) == len(part)  # a refused resume leaves the journal alone


def test_a_checkpoint_holds_each_outcome_as_asdict_would():
    import dataclasses

    import numpy as np

    from twin.missions.executive import _outcome_state
    from twin.runtime import TagOutcome

    cases = [TagOutcome("carp1", 48.1),
             TagOutcome("carp2", 48.2, True, [1.5, -2.0], [[4.0, 0.5], [0.5, 9.0]], True, 812.0, 7, "beta", "ok", 800.0),
             TagOutcome("carp3", 48.3, True, (1.0, 2.0), np.eye(2), reason="estimate")]
    for o in cases:
        st, ref = _outcome_state(o), dataclasses.asdict(o)
        assert list(st) == list(ref)
        for k in ref:
            assert type(st[k]) is type(ref[k])
            assert np.array_equal(st[k], ref[k]) if isinstance(ref[k], np.ndarray) else st[k] == ref[k]
    st = _outcome_state(cases[1])
    st["cov_m2"][0][0] = -1.0  # a copy: the outcome itself is untouched
    assert cases[1].cov_m2[0][0] == 4.0

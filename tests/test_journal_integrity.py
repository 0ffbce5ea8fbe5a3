"""Journal integrity: every record sealed by a chained CRC-32; a damaged journal, or one
whose records lack what a resume needs, is one line ``FILE:LINE: ...`` and exit 2, never a
traceback or a silently different result; a torn last line is still ignored.

The property test mutates a journal cut mid-mission (bytes flipped, inserted, deleted,
lines dropped, repeated or swapped; fields given wrong values and sealed again) and
resumes it: exit 0 with the uninterrupted run's result, or one error line."""

from __future__ import annotations

import json
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from journal_tools import cli, write_journal

from twin.record import journal
from twin.record.journal import (DURABLE_KINDS, JournalError, JournalReader, JournalWriter, _jsonable, dumps, read_journal,
                                 seal, seal_records)
from twin.record.replay import replay_journal
from twin.record.telemetry import ListSink

SCENARIO = Path(__file__).parent / "data" / "hil.yaml"


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    """The records of the uninterrupted run, and the file as JournalWriter wrote it."""
    path = tmp_path_factory.mktemp("journal") / "full.jsonl"
    assert cli("run", SCENARIO, "--journal", path, "--quiet") == 0
    return read_journal(path), path.read_bytes()


@pytest.fixture(scope="module")
def cut(full):
    """A journal of the run killed after its second bearing, mid-sweep (bytes, records)."""
    records, _ = full
    second = [i for i, r in enumerate(records) if r["kind"] == "bearing"][1]
    part = records[: second + 6]
    return seal_records(part), part


def _same_result(summary: dict, want: dict) -> bool:
    keep = ("sim_time_s", "tags", "tags_localized")
    return all(summary[k] == want[k] for k in keep) and \
        summary["robots"]["boat1"]["bearings"] == want["robots"]["boat1"]["bearings"]


def _resume(path: Path, capsys) -> tuple[int, list[str]]:
    capsys.readouterr()
    code = cli("run", SCENARIO, "--resume", path, "--quiet")
    return code, capsys.readouterr().err.splitlines()


def _refused(path: Path, capsys, what: str, line: int | None = None) -> str:
    """Resume ``path``: exit 2, one line naming the file (and ``line``) and ``what``; the journal untouched."""
    before = path.read_bytes()
    code, err = _resume(path, capsys)
    assert code == 2 and len(err) == 1, err
    where = re.escape(str(path)) + (rf":{line}: " if line is not None else r"(:\d+)?: ")
    assert re.match(where, err[0]) and what in err[0], err[0]
    assert path.read_bytes() == before  # nothing written to a journal that is refused
    return err[0]


def _seal_texts(texts) -> bytes:
    out, crc = [], 0
    for t in texts:
        line, crc = seal(t, crc)
        out.append(line)
    return b"".join(out)


def _resealed(records, i, edit) -> bytes:
    recs = json.loads(json.dumps(records))
    edit(recs[i])
    return seal_records(recs)


def test_every_line_is_sealed_and_chained(full):
    records, data = full
    lines = data.splitlines(keepends=True)
    assert len(lines) == len(records) and all(re.search(rb',"crc":"[0-9a-f]{8}"}\n$', ln) for ln in lines)
    assert json.loads(lines[3])["crc"]  # still plain JSON for other tools
    assert seal_records(records) == data  # the writer's bytes, buffered or not
    assert records[0]["kind"] == "run_start" and records[-1]["kind"] == "run_end"


_ODD = st.one_of(st.integers(-2, 2), st.booleans(), st.none(), st.floats().map(np.float64), st.text(max_size=3),
                 st.lists(st.floats(), max_size=3), st.tuples(st.floats(), st.floats()))


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(data=st.data())
def test_pose_and_battery_lines_are_the_encoders(data):
    """The recorder's records (by orjson, or by the encoder where orjson's bytes would
    differ) are the bytes of the general encoder (NaN and inf as null, numpy values as
    Python's), whatever values or keys they hold."""
    num = st.floats()  # NaN and the infinities too
    pose = {"kind": "pose", "t_s": data.draw(num), "robot": data.draw(st.text(max_size=6)),
            "true_xy_m": [data.draw(num), data.draw(num)], "est_xy_m": [data.draw(num), data.draw(num)],
            "heading_rad": data.draw(num), "fix": data.draw(st.booleans())}
    battery = {"kind": "battery", "t_s": data.draw(num), "robot": "boat1",
               **{k: data.draw(num) for k in ("soc", "voltage_v", "power_w", "energy_used_wh")}}
    for rec in (pose, battery):
        odd = {**rec, data.draw(st.sampled_from(sorted(rec))): data.draw(_ODD)}
        odd_xy = {**rec, "true_xy_m": data.draw(st.lists(st.one_of(num, _ODD), max_size=3))}
        for r in (rec, odd, odd_xy, dict(reversed(rec.items())), {**rec, "wall_time": 1.5e9}):
            want = json.dumps(_jsonable(r), separators=(",", ":"), allow_nan=False)
            assert dumps(r) == want and journal._encoded_head(r) + "}" == want


# Floats of every magnitude (where Python and orjson write them differently: below 1e-4 and
# from 1e16), texts with escapes, DEL and non-ASCII, integers past 64 bits, keys that are
# not text, numpy values and nesting.
_FLOAT = st.one_of(st.floats(), st.floats(1e-4, 1e16), st.floats(-1e-4, 1e-4),
                   st.integers(-400, 400).map(lambda e: 1.5 * 10.0 ** e if abs(e) < 300 else float(e)))
_LEAF = st.one_of(_FLOAT, _FLOAT.map(np.float64), st.floats(width=32).map(np.float32), st.integers(),
                  st.integers(-3, 3).map(np.int64), st.booleans(), st.none(), st.text(max_size=4))
_VALUE = st.recursive(_LEAF, lambda inner: st.one_of(st.lists(inner, max_size=3), st.tuples(inner, inner),
                                                      st.dictionaries(st.one_of(st.text(max_size=3), st.integers()), inner,
                                                                      max_size=3),
                                                      st.lists(_FLOAT, max_size=3).map(np.array)), max_leaves=8)


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@example(fields={"del": "\x7f", "é": "é", "small": 1e-05, "exp": 1.5e-07, "big": 1e16, "int": 2 ** 70, "keys": {1: 2},
                 "ok": [0.5, 1e-4]}, t=2.5)
@given(fields=st.dictionaries(st.text(max_size=4).filter(lambda k: k not in ("kind", "t_s", "crc")), _VALUE, max_size=4),
       t=_FLOAT)
def test_any_record_is_the_encoders_bytes_by_either_path(fields, t):
    """Whichever path writes a record (orjson where its bytes are the encoder's, else the
    encoder), the line is the general encoder's."""
    records = [{"kind": "checkpoint", "t_s": t, **fields}] + [{"kind": "log", "t_s": 1.0, k: v} for k, v in fields.items()]
    for rec in records:  # (each field alone too: one odd value sends a whole record to the encoder)
        want = json.dumps(_jsonable(rec), separators=(",", ":"), allow_nan=False)
        assert dumps(rec) == want and journal._encoded_head(rec) + "}" == want
        assert seal_records([rec, rec]) == _seal_texts([want, want])


def test_damaged_records_are_one_line_errors_naming_the_line(tmp_path, cut, capsys):
    data, part = cut
    lines = data.splitlines(keepends=True)
    i = next(k for k, r in enumerate(part) if r["kind"] == "sample")  # 0-based: line i + 1
    path = tmp_path / "j.jsonl"

    def case(blob: bytes, what: str, line: int | None):
        path.write_bytes(blob)
        return _refused(path, capsys, what, line)

    bad = lines[i].replace(b'"kind"', b'"ki\xffnd"')  # a byte that is not UTF-8
    case(b"".join(lines[:i] + [bad] + lines[i + 1:]), "checksum mismatch", i + 1)
    digit = re.search(rb'"t_s":\d', lines[i]).end() - 1  # a bit flip that is still valid JSON
    flipped = lines[i][:digit] + bytes([lines[i][digit] ^ 1]) + lines[i][digit + 1:]
    json.loads(flipped)
    case(b"".join(lines[:i] + [flipped] + lines[i + 1:]), "checksum mismatch", i + 1)
    case(b"".join(lines[:i] + lines[i + 1:]), "checksum mismatch", i + 1)  # a record dropped
    case(b"".join(lines[: i + 1] + [lines[i]] + lines[i + 1:]), "checksum mismatch", i + 2)  # repeated
    case(b"".join(lines[:i] + [lines[i + 1], lines[i]] + lines[i + 2:]), "checksum mismatch", i + 1)  # swapped
    case(b"".join(lines[:i] + [lines[i][:40] + b"\n"] + lines[i + 1:]), "no checksum", i + 1)  # cut short
    # values a resume cannot use, sealed again (a hand edit, or a writer's bug)
    case(_resealed(part, i, lambda r: r.update(t_s="x")), "sample.t_s: 'x' is not a finite number", i + 1)
    case(_resealed(part, i, lambda r: r.update(t_s=None)), "sample.t_s: None is not a finite number", i + 1)
    case(_resealed(part, i, lambda r: r.pop("t_s")), "sample.t_s: None", i + 1)
    cp = max(k for k, r in enumerate(part) if r["kind"] == "checkpoint")
    case(_resealed(part, cp, lambda r: r.pop("state")), "checkpoint.state: missing", cp + 1)
    case(_resealed(part, cp, lambda r: r.update(truth=None)), "checkpoint.truth: missing", cp + 1)
    case(_resealed(part, cp, lambda r: r["truth"]["boat1"].pop("battery_j")), "truth.boat1.battery_j", cp + 1)
    b = max(k for k, r in enumerate(part) if r["kind"] == "bearing")
    case(_resealed(part, b, lambda r: r.update(z_rad="north")), "bearing.z_rad: 'north' is not a finite", b + 1)
    at_b = part[: b + 1]  # the bearing's checkpoint is the one resumed from
    case(_resealed(at_b, b, lambda r: r["checkpoint"]["state"].update(pending=7)), "checkpoint.state: pending", b + 1)
    case(_resealed(at_b, b, lambda r: r["checkpoint"]["state"].update(step=99)), "step 99 is not a step", b + 1)
    case(_resealed(part, 0, lambda r: r.update(kind="start")), "kind: 'start' is not a record kind", 1)
    texts = [dumps(r) for r in part]
    texts[i] = re.sub(r'"t_s":[^,]*', '"t_s":NaN', texts[i])
    case(_seal_texts(texts), "not a JSON record (NaN is not JSON)", i + 1)
    case(b'{"kind":"run_start","t_s":0}\n' + data, "no checksum (a journal from before checksums", 1)
    case(b"", "not a run journal", 1)


def test_a_torn_last_line_is_ignored_and_cut_before_appending(tmp_path, full, cut, capsys):
    data, part = cut
    path = tmp_path / "torn.jsonl"
    path.write_bytes(data + data.splitlines(keepends=True)[-1][:30])
    assert len(read_journal(path)) == len(part)
    code, err = _resume(path, capsys)
    assert code == 0, err
    recs = read_journal(path)  # the torn line is gone, the appended records chain on
    assert recs[: len(part)] == part and recs[len(part)]["kind"] == "resume"
    assert _same_result(recs[-1]["summary"], full[0][-1]["summary"])


def test_a_journal_from_before_checksums(tmp_path, cut, capsys):
    """Decided: replayed, marked unverified on stderr; refused by a resume and by a writer."""
    _, part = cut
    old = tmp_path / "old.jsonl"
    old.write_text("".join(json.dumps(r, separators=(",", ":")) + "\n" for r in part))
    _refused(old, capsys, "no checksum (a journal from before checksums", 1)
    with pytest.raises(JournalError, match="journal to a new file"):
        JournalWriter(old, fsync=False)
    capsys.readouterr()
    assert cli("replay", old, "--rerun", tmp_path / "old.rrd") == 0
    assert "replayed unverified" in capsys.readouterr().err
    reader = JournalReader(old, allow_unverified=True)
    assert len(list(reader)) == len(part) and reader.verified is False
    old.write_bytes(old.read_bytes().replace(b'"kind":"sample"', b'"kind":"sam\xffple"', 1))
    with pytest.raises(JournalError, match=r"old\.jsonl:\d+: not UTF-8 text"):
        replay_journal(old, recorder=ListSink())


def test_journal_refuses_to_append_to_what_is_not_a_journal(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("field notes\nday 2\n")
    assert cli("run", SCENARIO, "--journal", notes, "--quiet", "--until", "10") == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{notes}: its last record has no checksum")
    assert notes.read_text() == "field notes\nday 2\n"


def test_replay_names_the_line_of_a_damaged_record(tmp_path, cut, capsys):
    data, part = cut
    lines = data.splitlines(keepends=True)
    path = tmp_path / "r.jsonl"
    path.write_bytes(b"".join(lines[:5] + [lines[5].replace(b"boat1", b"boat2")] + lines[6:]))
    capsys.readouterr()
    assert cli("replay", path, "--rerun", tmp_path / "r.rrd") == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"{path}:6: checksum mismatch: the record was changed or damaged, or one before it is missing"]


def test_what_reaches_the_os_before_a_write_returns(tmp_path, cut):
    """Group commit: every record (kill -9 loses nothing). Buffered (simulation): every
    record up to the last one a resume needs (kill -9 loses only work a resume redoes)."""
    _, part = cut
    path = tmp_path / "g.jsonl"
    w = JournalWriter(path, fsync=True, interval_s=0.05)
    try:
        for k, r in enumerate(part[:30]):
            w.write(r)
            assert len(read_journal(path)) == k + 1
    finally:
        w.close()
    w = JournalWriter(path, fsync=False)  # appends chain on from the last record
    durable = 29
    for k, r in enumerate(part[30:], start=30):
        w.write(r)
        if r["kind"] in DURABLE_KINDS:
            durable = k
        assert read_journal(path) == part[: durable + 1]
    assert durable < len(part) - 1  # the cut journal ends with records still in the buffer
    w.close()
    assert read_journal(path) == part and path.read_bytes() == seal_records(part)


# -- the property ---------------------------------------------------------------------------
def _byte_mutation(data: bytes, draw) -> bytes:
    lines = data.splitlines(keepends=True)
    kind = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "drop", "repeat", "swap"]))
    n = len(data)
    if kind == "flip":
        k = draw(st.integers(0, n - 1))
        return data[:k] + bytes([data[k] ^ (1 << draw(st.integers(0, 7)))]) + data[k + 1:]
    if kind == "insert":
        k = draw(st.integers(0, n))
        return data[:k] + draw(st.binary(min_size=1, max_size=3)) + data[k:]
    if kind == "delete":
        k = draw(st.integers(0, n - 1))
        return data[:k] + data[k + draw(st.integers(1, 40)):]
    if kind == "truncate":  # a crash: any prefix
        return data[: draw(st.integers(0, n))]
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "drop":
        return b"".join(lines[:i] + lines[i + 1:])
    if kind == "repeat":
        return b"".join(lines[: i + 1] + lines[i:])
    j = draw(st.integers(0, len(lines) - 1))
    lines[i], lines[j] = lines[j], lines[i]
    return b"".join(lines)


_WRONG = st.sampled_from([None, "x", "", [], {}, [1], True, -1, 0, 1e308, -0.5, [None, None], {"a": 1}])


def _field_mutation(part, draw) -> bytes:
    """A field of one record given a wrong value (or removed), sealed again."""
    recs = json.loads(json.dumps(part))
    rec = recs[draw(st.integers(0, len(recs) - 1))]
    target = rec
    while True:
        keys = sorted(target)
        key = draw(st.sampled_from(keys))
        if isinstance(target[key], dict) and target[key] and draw(st.booleans()):
            target = target[key]
            continue
        break
    if draw(st.booleans()) and key != "kind":
        del target[key]
    else:
        target[key] = draw(_WRONG)
    return seal_records(recs)


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_journals_resume_to_the_same_result_or_fail_in_one_line(tmp_path, full, cut, capsys, data):
    blob, part = cut
    sealed_again = data.draw(st.booleans())
    mutated = _field_mutation(part, data.draw) if sealed_again else _byte_mutation(blob, data.draw)
    path = tmp_path / "m.jsonl"
    path.write_bytes(mutated)
    code, err = _resume(path, capsys)
    if code == 2:
        assert len(err) == 1 and err[0].startswith(f"{path}"), err
        assert path.read_bytes() == mutated
        return
    assert code == 0, err
    if not sealed_again:  # damage is found, or it was a crash's prefix: the uninterrupted result
        assert _same_result(read_journal(path)[-1]["summary"], full[0][-1]["summary"])


def test_resume_refuses_a_journal_of_another_version_of_the_scenario(tmp_path, cut, capsys):
    path = tmp_path / "j.jsonl"
    path.write_bytes(cut[0])
    capsys.readouterr()
    assert cli("run", SCENARIO, "--resume", path, "--set", "robots[0].speed_mps=0.7", "--quiet") == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"{path}:1: run_start.scenario_digest: the journal is of another")
    assert path.read_bytes() == cut[0]


def test_a_buffered_journal_killed_at_random_points_resumes_to_the_uninterrupted_result(tmp_path, full, capsys):
    """``twin run --journal`` (buffered) killed with SIGKILL as soon as its journal holds a
    seeded random number of lines: what reached the OS resumes to the same result."""
    rng = random.Random(20261216)
    want = full[0][-1]["summary"]
    killed = 0
    for k in range(3):
        path = tmp_path / f"kill{k}.jsonl"
        proc = subprocess.Popen([sys.executable, "-m", "twin", "run", str(SCENARIO), "--journal", str(path), "--quiet"],
                                cwd=Path(__file__).parents[1], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            end = time.monotonic() + 120  # against a hang only
            lines = rng.randint(1, 80)  # of the ~270: the file grows at each checkpoint and bearing
            while proc.poll() is None and time.monotonic() < end and \
                    (not path.exists() or path.read_bytes().count(b"\n") < lines):
                time.sleep(0.002)
        finally:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        recs = read_journal(path) if path.exists() else []
        if not recs or recs[-1]["kind"] == "run_end":
            continue  # killed before its first record, or after its last
        killed += 1
        code, err = _resume(path, capsys)
        assert code == 0, err
        assert _same_result(read_journal(path)[-1]["summary"], want), (k, len(recs))
    assert killed >= 2  # (a run may end between the last look at its journal and the kill)

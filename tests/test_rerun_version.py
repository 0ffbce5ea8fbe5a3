"""A recording says which rerun-sdk wrote it (a viewer opens only its own minor's .rrd)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import rerun as rr

from rrd_content import rows


def test_the_recording_names_its_sdk_version_and_the_summary_is_the_same_with_and_without_it(tmp_path):
    scenario = Path(__file__).parent / "data" / "small.yaml"
    base = [sys.executable, "-m", "twin", "run", str(scenario), "--seed", "2", "--quiet"]
    plain, rec, jour = tmp_path / "plain.json", tmp_path / "rec.json", tmp_path / "jour.json"
    subprocess.run([*base, "--summary", str(plain)], check=True)
    subprocess.run([*base, "--summary", str(rec), "--rerun", str(tmp_path / "run.rrd")], check=True)
    subprocess.run([*base, "--summary", str(jour), "--journal", str(tmp_path / "run.jsonl")], check=True)
    props = rows(tmp_path / "run.rrd")["__properties/twin"]
    assert props[0]["rerun_sdk_version"] == [rr.__version__]
    summaries = []
    for f in (plain, rec, jour):
        s = json.loads(f.read_text())
        s.pop("wall_time_s")
        summaries.append(s)
    assert summaries[0]["events"] > 0
    assert summaries[0] == summaries[1] == summaries[2]  # events too: the world's, not the recorder's

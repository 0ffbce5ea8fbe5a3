"""Reading ``.rrd`` recordings back with the SDK (``rerun.chunk.RrdReader``) for tests."""

from __future__ import annotations

import json
from collections import defaultdict

import pyarrow as pa
from rerun.chunk import RrdReader

CONTROL = "rerun.controls.RowId"


def rows(path, store=None) -> dict[str, list[dict]]:
    """Rows of every entity of the recording: ``{entity: [{"static", "sim_time",
    "wall_time", <component>: value, ...}]}``, temporal rows sorted by ``sim_time``."""
    out: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(path).stream(store=store):
        rb = chunk.to_record_batch()
        names = rb.schema.names
        cols = {}
        for name in names:
            if name == CONTROL:
                continue
            col = rb.column(name)
            if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
                cols[name] = [None if v is None else v / 1e9 for v in col.cast(pa.int64()).to_pylist()]
            else:
                cols[name] = col.to_pylist()
        for i in range(chunk.num_rows):
            row = {"static": chunk.is_static}
            for name, values in cols.items():
                row[name] = values[i]
            out[chunk.entity_path.lstrip("/")].append(row)
    for entity in out:
        out[entity].sort(key=lambda r: (not r["static"], r.get("sim_time") or 0.0))
    return dict(out)


def content(path, ignore=("wall_time",)) -> list[str]:
    """The recording as a sorted list of canonical row strings, without row ids (nor,
    by default, wall-clock data): equal lists mean equal content."""
    lines = []
    for entity, entity_rows in rows(path).items():
        for r in entity_rows:
            lines.append(json.dumps([entity, {k: v for k, v in r.items() if k not in ignore}], sort_keys=True, default=str))
    return sorted(lines)


def component(entity_rows: list[dict], suffix: str) -> list:
    """Values of the component named ``...:suffix`` in temporal rows (static rows skipped)."""
    out = []
    for r in entity_rows:
        if r["static"]:
            continue
        for k, v in r.items():
            if k.endswith(":" + suffix):
                out.append(v)
    return out

"""Sweep results in Parquet: one row per run, one file per finished chunk, then one table.

A row holds ``point``, ``run``, ``seed``, ``scenario`` (the file), ``overrides`` (JSON),
``status`` (``ok`` or ``failed``), ``error`` and ``traceback`` (failed runs),
``repro`` (the ``twin run`` command that repeats it), ``param.<path>`` per override,
``metric.<name>`` (``twin.sweep.metrics``) and ``summary.<a.b.c>``: every field of the
run summary, nested mappings flattened with dots, lists kept as Parquet lists.

Chunks land in ``DIR/results/part-NNNNNN.parquet`` (written to a temporary name, then
renamed), so a killed sweep keeps every finished chunk and ``--resume`` reads them back.
``consolidate`` joins the parts into ``DIR/results.parquet``, sorted by (point, run),
a later part replacing an earlier row of the same run (a retried failure).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

KEY_COLUMNS = ("point", "run", "seed", "scenario", "overrides", "status", "error", "traceback", "repro")
_PART = re.compile(r"^part-(\d{6,})\.parquet$")


def _plain_list(value: Any) -> bool:
    return all(_plain_list(v) if isinstance(v, (list, tuple)) else not isinstance(v, dict) for v in value)


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}, "c": [1, 2], "d": {}}`` -> ``{"a.b": 1, "c": [1, 2]}``.

    Lists of numbers (or of lists of numbers) stay lists; a list holding mappings is
    stored as JSON text; an empty mapping has no fields, so no column.
    """
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, name + "."))
        elif isinstance(value, (list, tuple)):
            out[name] = json.dumps(value, default=str) if not _plain_list(value) else _lists(value)
        else:
            out[name] = value
    return out


def _lists(value: Any) -> Any:
    return [_lists(v) for v in value] if isinstance(value, (list, tuple)) else value


def _column(values: list[Any]) -> pa.Array:
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        return pa.array([None if v is None else json.dumps(v, default=str) for v in values], pa.string())


def _order(name: str) -> tuple[int, int, str]:
    if name in KEY_COLUMNS:
        return (0, KEY_COLUMNS.index(name), "")
    for rank, prefix in enumerate(("param.", "metric.", "summary."), start=1):
        if name.startswith(prefix):
            return (rank, 0, name)
    return (4, 0, name)


def rows_table(rows: list[dict[str, Any]]) -> pa.Table:
    """Rows (dicts with possibly different keys) -> a table, columns in a fixed order."""
    names = sorted({k for r in rows for k in r}, key=_order)
    return pa.table({n: _column([r.get(n) for r in rows]) for n in names})


def _as_text(table: pa.Table) -> pa.Table:
    cols = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_nested(col.type):
            col = pa.array([None if v is None else json.dumps(v, default=str) for v in col.to_pylist()], pa.string())
        cols[name] = col
    return pa.table(cols)


def _unify(tables: list[pa.Table]) -> pa.Table:
    try:
        return pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        rows = [r for t in tables for r in t.to_pylist()]
        return rows_table(rows)


class ResultStore:
    """The results folder of one sweep."""

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.parts_dir = self.dir / "results"
        self.table_path = self.dir / "results.parquet"

    def parts(self) -> list[Path]:
        if not self.parts_dir.is_dir():
            return []
        found = [(int(m.group(1)), p) for p in self.parts_dir.iterdir() if (m := _PART.match(p.name))]
        return [p for _, p in sorted(found)]

    def _next_index(self) -> int:
        parts = self.parts()
        return int(_PART.match(parts[-1].name).group(1)) + 1 if parts else 0  # type: ignore[union-attr]

    def write_part(self, rows: list[dict[str, Any]]) -> Path:
        """Write one finished chunk atomically; returns its path."""
        self.parts_dir.mkdir(parents=True, exist_ok=True)
        path = self.parts_dir / f"part-{self._next_index():06d}.parquet"
        tmp = path.with_suffix(".tmp")
        table = rows_table(rows)
        try:
            pq.write_table(table, tmp)
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            pq.write_table(_as_text(table), tmp)  # a type Parquet cannot hold: nested columns as JSON
        os.replace(tmp, path)
        return path

    def done(self) -> dict[tuple[int, int], str]:
        """``(point, run) -> status`` of every recorded run (the latest record wins)."""
        status: dict[tuple[int, int], str] = {}
        for path in self.parts():
            t = pq.read_table(path, columns=["point", "run", "status"])
            for p, r, s in zip(*(t.column(c).to_pylist() for c in ("point", "run", "status"))):
                status[(p, r)] = s
        return status

    def read(self) -> pa.Table | None:
        """Every part, deduplicated (latest wins) and sorted by (point, run)."""
        parts = self.parts()
        if not parts:
            return None
        tables = [pq.read_table(p) for p in parts]
        table = _unify(tables) if len(tables) > 1 else tables[0]
        keys = list(zip(table.column("point").to_pylist(), table.column("run").to_pylist()))
        last = {k: i for i, k in enumerate(keys)}
        keep = sorted(last.values(), key=lambda i: keys[i])
        table = table.take(pa.array(keep, pa.int64()))
        names = sorted(table.column_names, key=_order)
        return table.select(names)

    def consolidate(self) -> pa.Table | None:
        """Write ``results.parquet`` from the parts and return it."""
        table = self.read()
        if table is not None:
            tmp = self.table_path.with_suffix(".tmp")
            pq.write_table(table, tmp)
            os.replace(tmp, self.table_path)
        return table


def without(table: pa.Table, suffixes: Iterable[str] = ("wall_time_s",)) -> pa.Table:
    """The table less its non-deterministic columns (``wall_time_s``), for comparisons."""
    suffixes = tuple(suffixes)
    return table.drop_columns([c for c in table.column_names if c.endswith(suffixes)])

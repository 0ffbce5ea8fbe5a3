"""The per-point table: rates with Wilson intervals, means with Student-t intervals.

Columns: success rate, tags localized, time to localize all tags (runs that did),
mean time to localize a tag (over localized tags), energy used, return-home failures.

Rates and means are over the runs that finished (``status == ok``); runs that raised are
counted in ``errors``. A mean over fewer than two values has no interval (NaN).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
from scipy import stats


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float, float]:
    """Rate and Wilson score interval (NaNs when ``n`` is 0)."""
    if n == 0:
        return (math.nan, math.nan, math.nan)
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, float(centre - half))
    hi = 1.0 if successes == n else min(1.0, float(centre + half))
    return (p, lo, hi)


def t_interval(values: list[float], confidence: float = 0.95) -> tuple[float, float, float, int]:
    """Mean, Student-t interval and count of the finite values."""
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    n = len(x)
    if n == 0:
        return (math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if n < 2:
        return (mean, math.nan, math.nan, n)
    half = float(stats.t.ppf(0.5 + confidence / 2, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return (mean, mean - half, mean + half, n)


RATES = {"success": "metric.success", "home_failure": "metric.return_home_failure"}
MEANS = {"tags_localized": "metric.tags_localized", "time_to_localize_s": "metric.time_to_localize_s",
         "tag_time_s": "metric.mean_time_to_localize_s",
         "energy_wh": "metric.energy_wh", "battery_left_soc": "metric.battery_left_soc"}


def point_table(table: pa.Table, confidence: float = 0.95) -> list[dict[str, Any]]:
    """One dict per point: its parameters, counts, and every rate and mean with its interval."""
    cols = table.to_pydict()
    params = [c for c in table.column_names if c.startswith("param.")]
    by_point: dict[int, list[int]] = {}
    for i, p in enumerate(cols["point"]):
        by_point.setdefault(p, []).append(i)
    out = []
    for p in sorted(by_point):
        rows = by_point[p]
        ok = [i for i in rows if cols["status"][i] == "ok"]
        rec: dict[str, Any] = {"point": p, "scenario": cols["scenario"][rows[0]]}
        for c in params:
            rec[c[len("param."):]] = cols[c][rows[0]]
        rec.update(runs=len(rows), errors=len(rows) - len(ok))
        for name, col in RATES.items():
            vals = cols.get(col, [None] * len(cols["point"]))
            k = sum(1 for i in ok if vals[i])
            rec[name], rec[f"{name}_lo"], rec[f"{name}_hi"] = wilson(k, len(ok), confidence)
        for name, col in MEANS.items():
            vals = cols.get(col, [None] * len(cols["point"]))
            m, lo, hi, n = t_interval([vals[i] for i in ok], confidence)
            rec[name], rec[f"{name}_lo"], rec[f"{name}_hi"], rec[f"{name}_n"] = m, lo, hi, n
        rec["tags_total"] = max((cols.get("metric.tags_total", [0] * len(rows))[i] or 0 for i in ok), default=0)
        out.append(rec)
    return out


def _fmt(v: float, lo: float, hi: float, scale: float = 1.0, digits: int = 2) -> str:
    if v is None or not math.isfinite(v):
        return "-"
    if not math.isfinite(lo):
        return f"{v * scale:.{digits}f}"
    return f"{v * scale:.{digits}f} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"


def _value(v: Any) -> str:
    return v if isinstance(v, str) else json.dumps(v)


def format_table(points: list[dict[str, Any]], swept: list[str], confidence: float = 0.95) -> str:
    """A fixed-width text table, one line per point."""
    pct = f"{round(confidence * 100)}%"
    head = [*swept, "runs", "err", f"success [{pct}]", "tags localized", "time to all (min)",
            "time per tag (min)", "energy (Wh)", "home failures"]
    lines = []
    for r in points:
        cells = [_value(r["scenario"] if s == "scenario" else r.get(s)) for s in swept]
        cells += [str(r["runs"]), str(r["errors"]),
                  _fmt(r["success"], r["success_lo"], r["success_hi"]),
                  _fmt(r["tags_localized"], r["tags_localized_lo"], r["tags_localized_hi"], digits=1)
                  + (f" /{r['tags_total']}" if r["tags_total"] else ""),
                  _fmt(r["time_to_localize_s"], r["time_to_localize_s_lo"], r["time_to_localize_s_hi"], 1 / 60, 0),
                  _fmt(r["tag_time_s"], r["tag_time_s_lo"], r["tag_time_s_hi"], 1 / 60, 0),
                  _fmt(r["energy_wh"], r["energy_wh_lo"], r["energy_wh_hi"], digits=0),
                  _fmt(r["home_failure"], r["home_failure_lo"], r["home_failure_hi"])]
        lines.append(cells)
    widths = [max(len(h), *(len(c[i]) for c in lines)) if lines else len(h) for i, h in enumerate(head)]
    fmt = lambda cells: "  ".join(c.rjust(w) for c, w in zip(cells, widths))  # noqa: E731
    return "\n".join([fmt(head), fmt(["-" * w for w in widths]), *map(fmt, lines)])


def write_csv(points: list[dict[str, Any]], path: str | Path) -> None:
    if not points:
        return
    names = list(points[0])
    for r in points[1:]:
        names += [k for k in r if k not in names]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=names)
        w.writeheader()
        for r in points:
            w.writerow({k: (_value(v) if isinstance(v, (list, dict)) else v) for k, v in r.items()})

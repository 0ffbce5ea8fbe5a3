"""What every study writes: ``DIR/NAME.csv``, ``.png`` and ``.json``."""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Callable, Iterable


def write_outputs(out_dir, name: str, columns: list[str], rows: Iterable[dict], summary: dict,
                  plot: Callable[[Path], None] | None, t0: float, workers: int) -> dict:
    """Write ``rows`` to ``NAME.csv`` (``columns``, extra keys ignored), ``plot(path)`` to ``NAME.png`` when
    given, and ``summary`` with ``wall_time_s`` (since ``t0``) and ``workers`` to
    ``NAME.json``; returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{name}.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    if plot is not None:
        plot(out / f"{name}.png")
    summary["wall_time_s"] = time.perf_counter() - t0
    summary["workers"] = workers
    (out / f"{name}.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary

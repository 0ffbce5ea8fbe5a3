"""Sweep plots (matplotlib Agg PNGs) from the results table.

- ``effect_<param>.png``: success probability (Wilson band) and tags localized (t band)
  against each swept parameter; with two swept parameters one line per value of the
  other, with more the others are pooled;
- ``heatmap_<p>__<q>.png``: success and tags localized over each pair of swept parameters;
- ``distributions.png``: time to localize all tags and battery left, per value of the
  first swept parameter.

A numeric parameter with more than 12 distinct values (a ``--sample`` sweep) is binned
into 8 quantile bins, each plotted at the mean of its values.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from .report import t_interval, wilson

MAX_LEVELS = 12
BINS = 8


def _safe(name: str) -> str:
    return re.sub(r"[^\w.-]+", "_", name).strip("_")


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Levels:
    """The levels of one parameter over the runs: keys per run, x positions, labels."""

    def __init__(self, name: str, values: list[Any]) -> None:
        self.name = name
        if values and all(_is_num(v) for v in values) and len(set(values)) > MAX_LEVELS:
            arr = np.asarray(values, float)
            edges = np.unique(np.quantile(arr, np.linspace(0, 1, BINS + 1)))
            idx = np.clip(np.searchsorted(edges, arr, side="right") - 1, 0, len(edges) - 2)
            self.keys = [int(i) for i in idx]
            order = sorted(set(self.keys))
            self.x = [float(arr[idx == i].mean()) for i in order]
            self.labels = [f"{x:.3g}" for x in self.x]
            self.numeric, self.binned = True, True
        else:
            self.keys = [v if isinstance(v, (str, int, float, bool)) or v is None else json.dumps(v) for v in values]
            order = sorted(set(self.keys), key=lambda k: (not _is_num(k), k if _is_num(k) else str(k)))
            self.numeric = all(_is_num(k) for k in order)
            self.x = [float(k) for k in order] if self.numeric else list(range(len(order)))
            self.labels = [str(k) for k in order]
            self.binned = False
        self.order = order

    def __len__(self) -> int:
        return len(self.order)


def _runs(table: pa.Table, swept: list[str]) -> tuple[dict[str, list[Any]], dict[str, Levels]]:
    ok = table.filter(pc.equal(table.column("status"), "ok"))
    cols = ok.to_pydict()
    n = ok.num_rows
    get = lambda c: cols.get(c, [None] * n)  # noqa: E731
    data = {
        "success": [bool(v) for v in get("metric.success")],
        "tags": [float("nan") if v is None else float(v) for v in get("metric.tags_localized")],
        "time_min": [float("nan") if v is None else v / 60 for v in get("metric.time_to_localize_s")],
        "battery_pct": [float("nan") if v is None else 100 * v for v in get("metric.battery_left_soc")],
        "tags_total": max((v or 0 for v in get("metric.tags_total")), default=0),
    }
    levels = {}
    for s in swept:
        vals = [Path(v).stem for v in get("scenario")] if s == "scenario" else get(f"param.{s}")
        levels[s] = Levels(s, vals)
    return data, levels


def _stats(data, idx: list[int], confidence: float):
    p = wilson(sum(data["success"][i] for i in idx), len(idx), confidence)
    t = t_interval([data["tags"][i] for i in idx], confidence)
    return p, t[:3]


def _axis_ticks(ax, lv: Levels) -> None:
    if not lv.numeric:
        ax.set_xticks(lv.x, lv.labels, rotation=20 if max(map(len, lv.labels)) > 6 else 0)
    ax.set_xlabel(lv.name + (" (binned)" if lv.binned else ""))


def _effect(data, levels: dict[str, Levels], name: str, out: Path, confidence: float, plt) -> Path:
    lv = levels[name]
    others = [o for o in levels if o != name]
    group = levels[others[0]] if len(others) == 1 and len(levels[others[0]]) <= 8 else None
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    series = [(None, None)] if group is None else list(zip(group.order, group.labels))
    for gkey, glabel in series:
        ps, ts, xs = [], [], []
        for key, x in zip(lv.order, lv.x):
            idx = [i for i, k in enumerate(lv.keys) if k == key and (group is None or group.keys[i] == gkey)]
            if not idx:
                continue
            p, t = _stats(data, idx, confidence)
            ps.append(p)
            ts.append(t)
            xs.append(x)
        if not xs:
            continue
        label = None if group is None else f"{group.name} = {glabel}"
        for ax, vals in ((a1, ps), (a2, ts)):
            v = np.array(vals, float)
            line, = ax.plot(xs, v[:, 0], marker="o", label=label)
            ax.fill_between(xs, v[:, 1], v[:, 2], alpha=0.2, color=line.get_color(), linewidth=0)
    pct = f"{round(confidence * 100)}%"
    a1.set_ylabel("P(success): all tags localized, all robots home")
    a1.set_ylim(-0.02, 1.02)
    a1.set_title(f"success probability ({pct} Wilson band)")
    a2.set_ylabel("tags localized per run")
    a2.set_ylim(-0.02 * max(1, data["tags_total"]), 1.02 * max(1, data["tags_total"]))
    a2.set_title(f"tags localized (mean, {pct} t band)")
    for ax in (a1, a2):
        _axis_ticks(ax, lv)
        ax.grid(alpha=0.3)
        if group is not None:
            ax.legend(fontsize=8)
    if len(others) > 1 or (others and group is None):
        fig.suptitle(f"pooled over {', '.join(others)}", fontsize=9)
    fig.tight_layout()
    path = out / f"effect_{_safe(name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heatmap(data, lx: Levels, ly: Levels, out: Path, plt) -> Path:
    grids = {"success": np.full((len(ly), len(lx)), np.nan), "tags": np.full((len(ly), len(lx)), np.nan)}
    for (j, ky), (i, kx) in itertools.product(enumerate(ly.order), enumerate(lx.order)):
        idx = [r for r in range(len(lx.keys)) if lx.keys[r] == kx and ly.keys[r] == ky]
        if idx:
            grids["success"][j, i] = np.mean([data["success"][r] for r in idx])
            grids["tags"][j, i] = np.nanmean([data["tags"][r] for r in idx])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, (key, title, vmax) in zip(axes, (("success", "P(success)", 1.0), ("tags", "tags localized (mean)", None))):
        g = grids[key]
        im = ax.imshow(g, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=vmax)
        fig.colorbar(im, ax=ax)
        ax.set_xticks(range(len(lx)), lx.labels, rotation=30 if len(lx) > 6 else 0)
        ax.set_yticks(range(len(ly)), ly.labels)
        ax.set_xlabel(lx.name)
        ax.set_ylabel(ly.name)
        ax.set_title(title)
        if g.size <= 120:
            for (j, i), v in np.ndenumerate(g):
                if math.isfinite(v):
                    ax.text(i, j, f"{v:.2f}" if key == "success" else f"{v:.1f}", ha="center", va="center",
                            fontsize=7, color="white" if v < np.nanmax(g) * 0.6 else "black")
    fig.tight_layout()
    path = out / f"heatmap_{_safe(lx.name)}__{_safe(ly.name)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _distributions(data, levels: dict[str, Levels], out: Path, plt) -> Path:
    first = next(iter(levels.values()), None)
    groups: list[tuple[str, list[int]]]
    n = len(data["success"])
    if first is None or len(first) > 8:
        groups = [("all runs", list(range(n)))]
    else:
        groups = [(f"{first.name} = {lab}", [i for i, k in enumerate(first.keys) if k == key])
                  for key, lab in zip(first.order, first.labels)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, xlabel in ((axes[0], "time_min", "time to localize all tags (min)"),
                            (axes[1], "battery_pct", "battery left at the end (%, lowest robot)")):
        allv = np.array([v for v in data[key] if math.isfinite(v)])
        if allv.size == 0:
            ax.text(0.5, 0.5, "no values", ha="center", va="center", transform=ax.transAxes)
        else:
            lo, hi = float(allv.min()), float(allv.max())
            bins = np.linspace(lo, hi if hi > lo else lo + 1, 25)
            for label, idx in groups:
                v = [data[key][i] for i in idx if math.isfinite(data[key][i])]
                if v:
                    ax.hist(v, bins=bins, histtype="step", linewidth=1.5, label=f"{label} (n={len(v)})")
            ax.legend(fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("runs")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "distributions.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def make_plots(table: pa.Table, swept: list[str], out_dir: str | Path, confidence: float = 0.95) -> list[Path]:
    """Write every plot for a results table; returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data, levels = _runs(table, swept)
    if not data["success"]:
        return []
    paths = [_effect(data, levels, name, out, confidence, plt) for name in swept]
    for a, b in list(itertools.combinations(swept, 2))[:6]:
        paths.append(_heatmap(data, levels[a], levels[b], out, plt))
    paths.append(_distributions(data, levels, out, plt))
    return paths

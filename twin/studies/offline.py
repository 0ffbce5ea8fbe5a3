"""Study ``offline``: the optimal offline trajectories of thesis Figures 6.4 and 6.7.

Figure 6.4 (Algorithm 6.1): one robot from (5, 0), target at the origin, lambda_d in
{1, 2, 4, 6, 12}. Figure 6.7 (Algorithm 6.2, and 6.3 where r_c is set): two robots from
(3, 0); top-left lambda_d in {.1, 1, 3, 8}, top-right r_c in {2.1, 1.1, .1}, bottom-left
sigma in {.1, 1, 4, 8}, bottom-right t_m in {.01, .1, 1}. The captions leave the fixed
parameters unstated; here sigma = 1 rad, t_m = 0.1, v = 1, lambda_d = 1 (unit-free, as
the figures) unless a panel varies them. Deterministic (no randomness): ``trials`` and
``seed`` are accepted for the CLI and ignored.

Outputs in ``out_dir``: ``offline.csv`` (one row per robot and location: figure, panel,
the varied parameter's value, counts, cost, lambda_min of Eq 3.24), ``offline.png``
(the five panels) and ``offline.json`` (``plans``: each plan as
``twin.multirobot.offline.OfflinePlan.as_dict``, by figure and panel; ``all_meet_eq_3_24``).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from twin.multirobot import offline as O
from twin.studies.output import write_outputs

NAME = "offline"
BASE = dict(sigma_rad=1.0, t_m_s=0.1, lambda_d=1.0, speed_mps=1.0)
PANELS = [  # (figure, panel, varied parameter, values, start)
    ("6.4", "one robot", "lambda_d", (1.0, 2.0, 4.0, 6.0, 12.0), (5.0, 0.0)),
    ("6.7", "top-left", "lambda_d", (0.1, 1.0, 3.0, 8.0), (3.0, 0.0)),
    ("6.7", "top-right", "comm_range_m", (2.1, 1.1, 0.1), (3.0, 0.0)),
    ("6.7", "bottom-left", "sigma_rad", (0.1, 1.0, 4.0, 8.0), (3.0, 0.0)),
    ("6.7", "bottom-right", "t_m_s", (0.01, 0.1, 1.0), (3.0, 0.0)),
]
COLUMNS = ["figure", "panel", "parameter", "value", "algorithm", "robot", "location", "x", "y", "count",
           "rendezvous_x", "rendezvous_y", "cost", "min_eig", "lambda_d", "meets_eq_3_24"]


def plans() -> list[tuple[str, str, str, float, O.OfflinePlan]]:
    out = []
    for fig, panel, par, values, s0 in PANELS:
        for v in values:
            kw = dict(BASE)
            if par == "comm_range_m":
                plan = O.communication_constrained(s0, (0.0, 0.0), v, **kw)
            else:
                kw[par] = v
                plan = (O.one_robot if fig == "6.4" else O.two_robots)(s0, (0.0, 0.0), **kw)
            out.append((fig, panel, par, v, plan))
    return out


def _plot(items, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 8))
    for ax, (f, panel, par, _values, _s0) in zip(axes.ravel(), PANELS):
        for fg, pn, pr, v, plan in items:
            if (fg, pn) != (f, panel):
                continue
            for u, (locs, meet) in enumerate(zip(plan.locations, plan.rendezvous_xy_m)):
                pts = [plan.start_xy_m, *locs, meet]
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "-o", ms=3,
                                label=f"{par} = {v:g} (N = {plan.counts[u]})" if u == 0 else None)
        ax.plot(0, 0, "k*", ms=12)
        ax.set(title=f"Figure {f}: {panel}, {par} varies", aspect="equal")
        ax.legend(fontsize=7)
    axes.ravel()[-1].axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(trials: int = 1, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True) -> dict:
    t0 = time.perf_counter()
    items = plans()
    rows = []
    for fig, panel, par, v, plan in items:
        for u, (locs, counts, meet) in enumerate(zip(plan.locations, plan.counts, plan.rendezvous_xy_m)):
            for i, (p, c) in enumerate(zip(locs, counts)):
                rows.append({"figure": fig, "panel": panel, "parameter": par, "value": v, "algorithm": plan.algorithm,
                             "robot": u, "location": i, "x": p[0], "y": p[1], "count": c, "rendezvous_x": meet[0],
                             "rendezvous_y": meet[1], "cost": plan.cost_s, "min_eig": plan.min_eig,
                             "lambda_d": plan.lambda_d, "meets_eq_3_24": plan.meets})
    summary = {"study": NAME, "parameters": dict(BASE),
               "plans": [{"figure": f, "panel": pn, "parameter": pr, "value": v, **plan.as_dict()}
                         for f, pn, pr, v, plan in items],
               "all_meet_eq_3_24": all(plan.meets for *_, plan in items)}
    return write_outputs(out_dir, NAME, COLUMNS, rows, summary, (lambda path: _plot(items, path)) if plot else None, t0,
                         workers=1)


def report(summary: dict) -> str:
    lines = ["Offline optimal plans (thesis Figures 6.4, 6.7)",
             f"{'figure':<8}{'panel':<14}{'parameter':<14}{'value':>7}{'alg':>13}{'N':>10}{'cost':>9}  Eq 3.24"]
    for p in summary["plans"]:
        lines.append(f"{p['figure']:<8}{p['panel']:<14}{p['parameter']:<14}{p['value']:>7g}{p['algorithm']:>13}"
                     f"{str(p['counts'][0]):>10}{p['cost_s']:>9.3f}  {'met' if p['meets_eq_3_24'] else 'NOT MET'}")
    return "\n".join(lines)

"""Study ``pursuit``: the games of thesis chapters 10 and 11 (``twin.pursuit``).

* Open plane (Theorem 10.1, Corollary 1): Algorithm 10.1's evader against each pursuer
  policy (``bearing``, ``smoothed``, ``drift-corrected``) for every alpha in
  ``OPEN_ALPHAS``, ``OPEN_TURNS`` turns from a separation of 2 steps. ``rate`` is the
  least-squares slope of the separation over turns (steps per turn, the unit of
  Corollary 1's ``corollary_rate`` = 1/cos(alpha/2) - 1); ``min_margin`` is the smallest
  d(t) - d(0) - gamma t over the ends of rounds (>= 0: the theorem held).
* Lion and man (11.1): the pursuer of 11.1.2 (starts at the centre) in arenas of radius
  m * r/tan(alpha), m in ``MULTIPLES``, capture radius r = sqrt(2) steps (step =
  r/sqrt(2), Lemma 11.3), against the three-phase evader, three fleeing evaders (offset
  +alpha, -alpha, 0) and ``trials`` random evaders (capped at ``MAX_RANDOM``). The cell's
  ``winner`` is "pursuer" if it captured every evader within ``HORIZON`` turns (``turns``:
  the slowest capture), else "evader" (``turns``: the horizon).
* Above Theorem 11.1: the three-phase evader against the open-plane pursuers in the
  arena of Eq 11.12's radius, for alpha in ``ESCAPE_ALPHAS``, 10 R turns (the covering
  pursuer needs alpha <= pi/4, where that radius is ~18000 steps: too long to play here).

Outputs: ``pursuit.csv`` (one row per game), ``pursuit.png`` (separation against time;
the winner map with R = r/tan(alpha), Theorem 11.3, and Eq 11.12, Theorem 11.1),
``pursuit.json`` (``open_plane``, ``lion_man`` and ``escape`` rows, parameters).
Everything is deterministic given ``seed`` (random evaders: ``twin.rng`` streams).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np


from ..pursuit import lion_man, open_plane, pursuers, theory
from ..pursuit.game import play
from ..rng import stream
from .output import write_outputs
from .pool import map_jobs

NAME = "pursuit"
OPEN_ALPHAS = (math.pi / 16, math.pi / 8, math.pi / 6, math.pi / 4, math.pi / 3, math.pi / 2)
OPEN_TURNS = 2000
LM_ALPHAS = (math.pi / 4, math.pi / 6, math.pi / 8, math.pi / 12)
MULTIPLES = (0.5, 1.0, 2.0, 4.0, 8.0)
CAPTURE_RADIUS = math.sqrt(2.0)
HORIZON = 800
MAX_RANDOM = 2
ESCAPE_ALPHAS = (math.pi / 2, math.pi / 3)

COLUMNS = ["game", "alpha", "policy", "evader", "rate", "corollary_rate", "min_margin", "arena_radius",
           "capture_radius", "winner", "turns", "horizon", "pursuer_win_radius", "evader_win_radius",
           "clipped_offsets"]


def open_plane_game(alpha: float, policy: str, turns: int = OPEN_TURNS) -> tuple[dict, np.ndarray]:
    """One open-plane game; returns its row and the separation per turn."""
    ev = open_plane.RoundEvader(alpha)
    g = play(pursuers.make_policy(policy, alpha), ev, turns, alpha, evader_start=(2.0, 0.0))
    sep, gamma = g.separation, theory.corollary_rate(alpha)
    t = np.arange(len(sep))
    ends = ev.round_starts[1:]
    margin = min((float(sep[k] - sep[0] - gamma * k) for k in ends), default=math.nan)
    row = {"game": "open_plane", "alpha": alpha, "policy": policy, "evader": "algorithm-10.1",
           "rate": float(np.polyfit(t, sep, 1)[0]), "corollary_rate": gamma, "min_margin": margin,
           "winner": g.winner, "turns": g.turns, "horizon": turns, "clipped_offsets": g.clipped_offsets}
    return row, sep


def _evaders(alpha: float, r: float, R: float, n_random: int, seed: int, m: float):
    out = [("three-phase", lion_man.ThreePhaseEvader(alpha, r, R))]
    out += [(f"flee{b:+g}", lion_man.FleeingEvader(alpha, b)) for b in (1.0, -1.0, 0.0)]
    out += [(f"random{i}", lion_man.RandomEvader(alpha, stream(seed, NAME, "random", round(alpha, 9), m, i)))
            for i in range(n_random)]
    return out


def lion_man_cell(alpha: float, m: float, n_random: int, seed: int, horizon: int = HORIZON,
                  r: float = CAPTURE_RADIUS) -> dict:
    """Who wins in the arena m * r/tan(alpha): the 11.1.2 pursuer against every evader."""
    R = m * theory.pursuer_win_radius(alpha, r)
    games = {name: lion_man.play_lion_man(R, alpha, r, ev, horizon) for name, ev in _evaders(alpha, r, R, n_random, seed, m)}
    escaped = [n for n, g in games.items() if g.winner == "evader"]
    return {"game": "lion_man", "alpha": alpha, "policy": "covering", "evader": ",".join(escaped) or "none escaped",
            "arena_radius": R, "capture_radius": r, "winner": "evader" if escaped else "pursuer",
            "turns": horizon if escaped else max(g.turns for g in games.values()), "horizon": horizon,
            "pursuer_win_radius": theory.pursuer_win_radius(alpha, r),
            "evader_win_radius": theory.evader_win_radius(alpha, r),
            "clipped_offsets": sum(g.clipped_offsets for g in games.values())}


def escape_game(alpha: float, policy: str, r: float = CAPTURE_RADIUS) -> dict:
    """The three-phase evader in the arena of Theorem 11.1's radius, 10 R turns."""
    R = math.ceil(theory.evader_win_radius(alpha, r))
    ev = lion_man.ThreePhaseEvader(alpha, r, R)
    g = lion_man.play_lion_man(R, alpha, r, ev, 10 * R, pursuer=pursuers.make_policy(policy, alpha, R))
    return {"game": "escape", "alpha": alpha, "policy": policy, "evader": "three-phase", "arena_radius": float(R),
            "capture_radius": r, "winner": g.winner, "turns": g.turns, "horizon": 10 * R,
            "evader_win_radius": theory.evader_win_radius(alpha, r), "clipped_offsets": g.clipped_offsets,
            "min_margin": float(g.separation.min() - r)}


def _job(job):
    kind, args = job
    if kind == "open":
        row, sep = open_plane_game(*args)
        return row, sep[:: max(1, len(sep) // 400)].tolist()
    if kind == "cell":
        return lion_man_cell(*args), None
    return escape_game(*args), None


def _plot(summary: dict, curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 5))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(summary["parameters"]["open_alphas"])))
    styles = {"bearing": "-", "smoothed": "--", "drift-corrected": ":"}
    turns = summary["parameters"]["open_turns"]
    for c, alpha in zip(colours, summary["parameters"]["open_alphas"]):
        for policy, style in styles.items():
            sep = curves.get((round(alpha, 12), policy))
            if sep is None:
                continue
            t = np.linspace(0, turns, len(sep))
            a1.plot(t, sep, style, color=c, lw=1, label=f"{math.degrees(alpha):.1f} deg" if policy == "bearing" else None)
        g = theory.corollary_rate(alpha)
        a1.plot([0, turns], [2, 2 + g * turns], color=c, lw=0.6, alpha=0.6)
    a1.set(yscale="log", xlabel="turn", ylabel="separation (steps)",
           title="open plane: separation (bearing -, smoothed --, drift-corrected :)\nthin: Corollary 1, d(0) + gamma t")
    a1.legend(title="alpha", fontsize=8)
    rows = summary["lion_man"]
    for w, mk, col in (("pursuer", "o", "tab:red"), ("evader", "s", "tab:blue")):
        pts = [(math.degrees(r["alpha"]), r["arena_radius"]) for r in rows if r["winner"] == w]
        if pts:
            a2.scatter(*zip(*pts), marker=mk, color=col, label=f"{w} wins (11.1.2 pursuer, {summary['parameters']['horizon']} turns)")
    for r_ in summary["escape"]:
        a2.scatter(math.degrees(r_["alpha"]), r_["arena_radius"], marker="^", facecolor="none",
                   color="tab:blue" if r_["winner"] == "evader" else "tab:red")
    al = np.linspace(math.pi / 40, math.pi / 2, 200)
    rc = summary["parameters"]["capture_radius"]
    a2.plot(np.degrees(al[al <= math.pi / 4 + 1e-9]), [theory.pursuer_win_radius(a, rc) for a in al[al <= math.pi / 4 + 1e-9]],
            "r-", label="Theorem 11.3: R = r / tan(alpha)")
    a2.plot(np.degrees(al), [theory.evader_win_radius(a, rc) for a in al], "b-", label="Theorem 11.1: Eq 11.12 radius")
    a2.set(yscale="log", xlabel="alpha (deg)", ylabel="arena radius (steps)",
           title=f"lion and man, capture radius {rc:.3g} steps\n(triangles: three-phase evader vs open-plane pursuers)")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run(trials: int = 2, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True, open_alphas=OPEN_ALPHAS, open_turns: int = OPEN_TURNS, lm_alphas=LM_ALPHAS,
        multiples=MULTIPLES, horizon: int = HORIZON, escape_alphas=ESCAPE_ALPHAS) -> dict:
    """Play every game; write CSV, PNG and JSON into ``out_dir``; return the summary.
    ``trials``: random evaders per lion-and-man cell (capped at ``MAX_RANDOM``)."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    t0 = time.perf_counter()
    n_random = min(trials, MAX_RANDOM)
    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    jobs = [("open", (a, p, open_turns)) for a in open_alphas for p in pursuers.POLICY_NAMES]
    jobs += [("cell", (a, m, n_random, seed, horizon)) for a in lm_alphas for m in multiples]
    jobs += [("escape", (a, p)) for a in escape_alphas for p in pursuers.POLICY_NAMES]
    results = map_jobs(_job, jobs, workers)
    rows = [r for r, _ in results]
    curves = {(round(r["alpha"], 12), r["policy"]): s for r, s in results if s is not None}
    keep = {"open_plane": ["alpha", "policy", "rate", "corollary_rate", "min_margin", "turns"],
            "lion_man": ["arena_radius", "alpha", "capture_radius", "winner", "turns", "horizon", "evader",
                         "pursuer_win_radius", "evader_win_radius", "clipped_offsets"],
            "escape": ["arena_radius", "alpha", "capture_radius", "policy", "winner", "turns", "horizon",
                       "evader_win_radius", "clipped_offsets", "min_margin"]}
    summary = {
        "study": NAME,
        "parameters": {"open_alphas": list(open_alphas), "open_turns": open_turns, "start_separation": 2.0,
                       "lm_alphas": list(lm_alphas), "multiples_of_r_over_tan_alpha": list(multiples),
                       "capture_radius": CAPTURE_RADIUS, "step": 1.0, "horizon": horizon,
                       "random_evaders_per_cell": n_random, "trials_requested": trials, "seed": seed,
                       "escape_alphas": list(escape_alphas)},
        **{k: [{c: r.get(c) for c in cols} for r in rows if r["game"] == k] for k, cols in keep.items()},
        "runs": len(rows),
    }
    return write_outputs(out_dir, NAME, COLUMNS, rows, summary,
                         (lambda path: _plot(summary, curves, path)) if plot else None, t0, workers)


def report(summary: dict) -> str:
    """A few readable lines for the terminal."""
    s = summary
    lines = [f"pursuit study: {s['runs']} games",
             f"open plane ({s['parameters']['open_turns']} turns): fitted separation rate vs Corollary 1 "
             "(steps per turn; margin = min over round ends of d(t) - d(0) - gamma t)"]
    for r in s["open_plane"]:
        lines.append(f"  alpha {math.degrees(r['alpha']):5.1f} deg  {r['policy']:<16} rate {r['rate']:.4f}  "
                     f">= {r['corollary_rate']:.4f}  margin {r['min_margin']:.2f}")
    lines.append(f"lion and man (11.1.2 pursuer, r = {s['parameters']['capture_radius']:.3g}, "
                 f"{s['parameters']['horizon']} turns): winner by arena radius")
    for a in sorted({r["alpha"] for r in s["lion_man"]}, reverse=True):
        cells = [r for r in s["lion_man"] if r["alpha"] == a]
        lines.append(f"  alpha {math.degrees(a):5.1f} deg (r/tan = {cells[0]['pursuer_win_radius']:.2f}, "
                     f"Thm 11.1 {cells[0]['evader_win_radius']:.3g}): "
                     + ", ".join(f"R {c['arena_radius']:.1f} {c['winner']} ({c['turns']})" for c in cells))
    for r in s["escape"]:
        lines.append(f"  escape: alpha {math.degrees(r['alpha']):.0f} deg, R {r['arena_radius']:.0f} (Thm 11.1), "
                     f"{r['policy']} pursuer: {r['winner']} after {r['turns']} turns, "
                     f"closest {r['min_margin'] + r['capture_radius']:.2f}")
    lines.append(f"wall time {s['wall_time_s']:.1f} s ({s['workers']} worker(s))")
    return "\n".join(lines)

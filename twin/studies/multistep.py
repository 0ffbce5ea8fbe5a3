"""Study ``multistep``: MULTI-STEP against the offline optimum (thesis 7.2.1, Figure 7.3).

Abstract setting (``twin.multirobot.multistep``): two robots, r_c = 20 m (the low-power
link), bearings Gaussian with sigma = 15 deg, t_m = 60 s, v = 1 m/s, a final request of
3 m (lambda_d = 1/9: "as accurate as a commercial GPS fix"). For each information gain
G = lambda_d / lambda_F0 in ``GAINS`` the prior is circular with sigma_0 = 3 sqrt(G) m
(G = 10^6: a 3-sigma circle of 254 km^2 as in the text is G ~ 3.6e5), the true target is
drawn from it, and the robots start 4 sigma_0 from the prior mean in a random direction
(outside the 3-sigma region, as Lemma 7.1 assumes). Per trial: the number of calls to
the offline solver (Algorithm 6.3) and the ratio of MULTI-STEP's cost (the largest
distance driven / v plus the largest time measuring) to Algorithm 6.3's from the start
with the true target. One random stream per gain and trial (``twin.rng``): results do
not depend on the number of workers.

Outputs in ``out_dir``: ``multistep.csv`` (one row per trial), ``.png`` (Figure 7.3:
calls and worst cost ratio against the gain) and ``.json`` (``trials``,
``calls_by_gain``: mean calls, ``calls_max_by_gain``, ``max_cost_ratio_by_gain``,
``median_cost_ratio_by_gain``, ``converged_by_gain``, ``truth_in_regions_by_gain``, the
least-squares slope of mean calls against log10 G, the parameters).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np


from ..rng import stream
from .output import write_outputs
from .pool import map_jobs

NAME = "multistep"
DEFAULT_TRIALS = 100  # per gain; a trial is a few to ~10 solver calls
GAINS = (10.0, 31.6, 100.0, 316.0, 1e3, 3.16e3, 1e4, 3.16e4, 1e5, 3.16e5, 1e6)
PARAMS = dict(sigma_rad=math.pi / 12, lambda_d=1.0 / 9.0, t_m_s=60.0, comm_range_m=20.0, n_robots=2,
              speed_mps=1.0)
START_SIGMAS = 4.0
COLUMNS = ["gain", "trial", "calls", "cost_s", "offline_cost_s", "cost_ratio", "converged", "truth_in_regions",
           "final_error_m", "final_sigma_m"]


def trial(gain: float, k: int, seed: int, step_gain: float | None = 10.0) -> dict:
    """One MULTI-STEP run at information gain ``gain`` (row of the CSV)."""
    from twin.multirobot.multistep import multistep

    rng = stream(seed, NAME, f"{gain:g}", k)
    sigma0 = math.sqrt(gain / PARAMS["lambda_d"])
    a = rng.uniform(0.0, 2.0 * math.pi)
    start = (START_SIGMAS * sigma0 * math.cos(a), START_SIGMAS * sigma0 * math.sin(a))
    target = rng.normal(0.0, sigma0, 2)
    r = multistep(start, (0.0, 0.0), sigma0**2 * np.eye(2), target, rng, step_gain=step_gain, **PARAMS)
    cov = np.asarray(r.cov_m2)
    return {"gain": gain, "trial": k, "calls": r.calls, "cost_s": r.cost_s, "offline_cost_s": r.offline.cost_s,
            "cost_ratio": r.cost_ratio, "converged": r.converged, "truth_in_regions": r.truth_in_regions,
            "final_error_m": float(math.dist(r.estimate_xy_m, target)),
            "final_sigma_m": float(math.sqrt(np.linalg.eigvalsh(cov)[-1]))}


def _job(args) -> list[dict]:
    gain, trials, seed = args
    return [trial(gain, k, seed) for k in range(trials)]


def summarize(rows: list[dict], trials: int, gains=GAINS) -> dict:
    by = {f"{g:g}": [r for r in rows if r["gain"] == g] for g in gains}
    mean_calls = {g: float(np.mean([r["calls"] for r in rs])) for g, rs in by.items()}
    x = np.log10([float(g) for g in by])
    slope = float(np.polyfit(x, list(mean_calls.values()), 1)[0]) if len(x) > 1 else None
    return {"study": NAME, "trials": trials, "gains": [float(g) for g in gains], "parameters": dict(PARAMS),
            "start_sigmas": START_SIGMAS,
            "calls_by_gain": mean_calls,
            "calls_max_by_gain": {g: int(max(r["calls"] for r in rs)) for g, rs in by.items()},
            "max_cost_ratio_by_gain": {g: float(max(r["cost_ratio"] for r in rs)) for g, rs in by.items()},
            "median_cost_ratio_by_gain": {g: float(np.median([r["cost_ratio"] for r in rs])) for g, rs in by.items()},
            "converged_by_gain": {g: float(np.mean([r["converged"] for r in rs])) for g, rs in by.items()},
            "truth_in_regions_by_gain": {g: float(np.mean([r["truth_in_regions"] for r in rs]))
                                         for g, rs in by.items()},
            "calls_per_decade": slope}


def _plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [float(k) for k in summary["calls_by_gain"]]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.semilogx(g, list(summary["calls_by_gain"].values()), "o-", label="mean")
    a.semilogx(g, list(summary["calls_max_by_gain"].values()), "s--", label="max")
    a.set(xlabel="information gain lambda_d / lambda_F0", ylabel="calls to the offline solver",
          title="(a) number of calls to A")
    a.legend()
    b.semilogx(g, list(summary["max_cost_ratio_by_gain"].values()), "o-", label="max")
    b.semilogx(g, list(summary["median_cost_ratio_by_gain"].values()), "s--", label="median")
    b.set(xlabel="information gain lambda_d / lambda_F0", ylabel="MULTI-STEP cost / offline cost",
          title="(b) ratio of costs")
    b.legend()
    fig.suptitle(f"MULTI-STEP (Algorithm 7.1), {summary['trials']} trials per gain")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(trials: int = DEFAULT_TRIALS, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True, gains=GAINS) -> dict:
    """The study; writes CSV, PNG and JSON into ``out_dir``; returns the summary."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    t0 = time.perf_counter()
    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    jobs = [(g, trials, seed) for g in gains]
    parts = map_jobs(_job, jobs, workers)
    rows = [r for p in parts for r in p]
    summary = summarize(rows, trials, gains)
    return write_outputs(out_dir, NAME, COLUMNS, rows, summary, (lambda path: _plot(summary, path)) if plot else None,
                       t0, workers=workers)


def report(summary: dict) -> str:
    lines = [f"MULTI-STEP vs offline (Algorithm 6.3), {summary['trials']} trials per gain",
             f"{'gain':>10}{'calls':>8}{'max':>6}{'worst ratio':>13}{'median':>9}{'converged':>11}{'R_i held':>10}"]
    for g in summary["calls_by_gain"]:
        lines.append(f"{float(g):>10.3g}{summary['calls_by_gain'][g]:>8.2f}{summary['calls_max_by_gain'][g]:>6}"
                     f"{summary['max_cost_ratio_by_gain'][g]:>13.2f}{summary['median_cost_ratio_by_gain'][g]:>9.2f}"
                     f"{100 * summary['converged_by_gain'][g]:>10.0f}%{100 * summary['truth_in_regions_by_gain'][g]:>9.0f}%")
    lines.append(f"calls per decade of gain: {summary['calls_per_decade']:.2f}")
    return "\n".join(lines)

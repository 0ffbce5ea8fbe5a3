"""Study ``beta-cautious``: the thesis' section 5.5 simulations in the abstract setting.

Setup (section 5.5, Table 5.1): prior N(0, sigma_0^2 I) with sigma_0 = 100 m, robot
hat r_0 = 220 m from the prior mean, t_m = 120 s, sigma_s = 15 deg, gamma = beta = 0.1,
unit speed, targets x* drawn from the prior.  Sweeps, ``trials`` runs each (the
Table 5.1 configuration is shared by all sweeps and runs once):

* beta in BETAS with EKF planning and MH-EKF, GSF and an omniscient EKF (true,
  unambiguous bearings) fed the same readings: Figures 5.7a/b, 5.8, 5.9d, 5.10b;
* gamma in GAMMAS: Figures 5.9a-c (distance, measurements, time vs their bounds);
* hat r_0 in R0S and t_m in TMS: Figures 5.10a and 5.10c (performance ratios).

The targets are common random numbers (the same x* sequence in every configuration);
bearing noise has one stream per configuration (``twin.rng``), so results do not depend
on the number of worker processes.

Outputs in ``out_dir``: ``beta-cautious.csv`` (one row per run, time next to its
Theorem 5.1 bound), ``beta-cautious.png`` (Figures 5.7-5.10), ``beta-cautious.json``
(summary; ``ratio_observed`` = mean T(S_beta) / mean T(S'(x*)) with Theorem 5.2, and
``ratio_theory`` = Eq 5.15, both at Table 5.1).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np


from .. import bounds as B
from ..rng import stream
from .output import write_outputs
from .pool import map_jobs

NAME = "beta-cautious"
BASE = dict(beta=0.1, gamma=0.1, r0_m=220.0, t_m_s=120.0)
SIGMA0_M = 100.0
SIGMA_RAD = math.radians(15.0)
SPEED_MPS = 1.0
BETAS = (0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45)
GAMMAS = (0.5, 0.3, 0.2, 0.1, 0.05, 0.02)
R0S = (50.0, 100.0, 220.0, 500.0, 1000.0)
TMS = (15.0, 30.0, 60.0, 120.0, 240.0, 480.0)
FILTERS = ("ekf", "mhekf", "gsf", "omniscient")
FIG58_BETAS = (0.01, 0.3)

COLUMNS = [
    "sweep_key", "beta", "gamma", "r0_m", "t_m_s", "trial", "n_measurements", "bound_n",
    "travel_m", "d_s0_s1_m", "time_s", "bound_s", "bound_ok", "r_star_m",
    "T_lower_offline_s", "initial_error_m", "final_error_ekf_m", "final_error_mhekf_m",
    "final_error_gsf_m", "final_error_omniscient_m", "same_hypothesis",
]


def configurations() -> list[dict]:
    """Every distinct (beta, gamma, r0, t_m) run by the study; ``filters`` marks the beta
    sweep (all filters)."""
    cfgs: dict[tuple, dict] = {}

    def add(filters: bool, **kw):
        c = {**BASE, **kw}
        key = (c["beta"], c["gamma"], c["r0_m"], c["t_m_s"])
        if key in cfgs:
            cfgs[key]["filters"] |= filters
        else:
            cfgs[key] = {**c, "filters": filters}

    for b in BETAS:
        add(True, beta=b)
    for g in GAMMAS:
        add(False, gamma=g)
    for r in R0S:
        add(False, r0_m=r)
    for t in TMS:
        add(False, t_m_s=t)
    return list(cfgs.values())


def _key(c: dict) -> str:
    return f"beta={c['beta']:g},gamma={c['gamma']:g},r0={c['r0_m']:g},tm={c['t_m_s']:g}"


def _targets(seed: int, trials: int) -> np.ndarray:
    return stream(seed, NAME, "targets").normal(0.0, SIGMA0_M, size=(trials, 2))


def run_configuration(cfg: dict, trials: int, seed: int) -> tuple[list[dict], list[np.ndarray]]:
    """Run one configuration; returns CSV rows and, for the beta sweep, the per-step
    error curves (trials, n + 1, len(FILTERS)) used by Figure 5.8."""
    from ..missions.beta_cautious_core import simulate_abstract

    targets = _targets(seed, trials)
    rng = stream(seed, NAME, "noise", _key(cfg))
    P0 = SIGMA0_M**2 * np.eye(2)
    compare = ("mhekf", "gsf") if cfg["filters"] else ()
    rows, curves = [], []
    for i in range(trials):
        r = simulate_abstract(
            rng, targets[i], (0.0, 0.0), P0, (cfg["r0_m"], 0.0), cfg["beta"], cfg["gamma"],
            SIGMA_RAD, cfg["t_m_s"], SPEED_MPS, "ekf", compare=compare, omniscient=cfg["filters"],
        )
        fe = r.final_error_by_filter
        rows.append({
            "sweep_key": _key(cfg), "beta": cfg["beta"], "gamma": cfg["gamma"],
            "r0_m": cfg["r0_m"], "t_m_s": cfg["t_m_s"], "trial": i,
            "n_measurements": r.n_measurements, "bound_n": r.bound_n,
            "travel_m": r.travel_m, "d_s0_s1_m": r.d_s0_s1_m, "time_s": r.time_s,
            "bound_s": r.bound_s, "bound_ok": int(r.bound_ok), "r_star_m": r.r_star_m,
            "T_lower_offline_s": r.T_lower_offline_s, "initial_error_m": r.initial_error_m,
            **{f"final_error_{f}_m": fe.get(f, "") for f in FILTERS},
            "same_hypothesis": "" if r.same_hypothesis is None else int(r.same_hypothesis),
        })
        if cfg["filters"] and cfg["beta"] in FIG58_BETAS:
            curves.append(np.stack([r.errors_by_filter[f] for f in FILTERS], axis=1))
    return rows, curves


def _median(xs) -> float:
    return float(np.median(np.asarray(xs, dtype=float))) if len(xs) else float("nan")


def _summarize(cfg_rows: dict, cfgs: list[dict], trials: int) -> dict:
    def rows_of(**kw):
        c = {**BASE, **kw}
        return cfg_rows[_key({**c, "filters": False})]

    def ratio_obs(rs):
        return float(np.mean([r["time_s"] for r in rs]) / np.mean([r["T_lower_offline_s"] for r in rs]))

    def ratio_th(c):
        return B.ratio_eq5_15(c["beta"], c["gamma"], SIGMA_RAD, SIGMA0_M, c["r0_m"], c["t_m_s"], SPEED_MPS)

    base = rows_of()
    bb = B.beta_cautious_bounds(
        BASE["beta"], BASE["gamma"], SIGMA_RAD, SIGMA0_M, BASE["r0_m"], BASE["t_m_s"], SPEED_MPS,
        d_s0_s1_m=base[0]["d_s0_s1_m"],
    )
    all_rows = [r for rs in cfg_rows.values() for r in rs]
    err_norm = {f: {} for f in FILTERS}
    err_m = {f: {} for f in FILTERS}
    p_diff = {}
    for b in BETAS:
        rs = rows_of(beta=b)
        for f in FILTERS:
            err_norm[f][f"{b:g}"] = _median([r[f"final_error_{f}_m"] / r["initial_error_m"] for r in rs])
            err_m[f][f"{b:g}"] = _median([r[f"final_error_{f}_m"] for r in rs])
        p_diff[f"{b:g}"] = float(1.0 - np.mean([r["same_hypothesis"] for r in rs]))

    def sweep(name, values, field):
        out = []
        for v in values:
            rs = rows_of(**{field: v})
            c = {**BASE, field: v}
            out.append({
                name: v,
                "bound_violations": int(sum(1 - r["bound_ok"] for r in rs)),
                "n_measurements_max": int(max(r["n_measurements"] for r in rs)),
                "N": int(rs[0]["bound_n"]),
                "time_median_s": _median([r["time_s"] for r in rs]),
                "time_max_s": float(max(r["time_s"] for r in rs)),
                "bound_s": float(max(r["bound_s"] for r in rs)),
                "travel_median_m": _median([r["travel_m"] for r in rs]),
                "travel_max_m": float(max(r["travel_m"] for r in rs)),
                "ratio_observed": ratio_obs(rs),
                "ratio_theory": ratio_th(c),
            })
        return out

    return {
        "study": NAME,
        "setting": "abstract",
        "trials": trials,
        "runs": len(all_rows),
        "configurations": len(cfgs),
        "parameters": {**BASE, "sigma0_m": SIGMA0_M, "sigma_rad": SIGMA_RAD, "speed_mps": SPEED_MPS},
        "bound_violations": int(sum(1 - r["bound_ok"] for r in base)),
        "bound_violations_all_runs": int(sum(1 - r["bound_ok"] for r in all_rows)),
        "measurements_median": _median([r["n_measurements"] for r in base]),
        "measurements_max": int(max(r["n_measurements"] for r in base)),
        "N": bb.N,
        "time_median_s": _median([r["time_s"] for r in base]),
        "time_max_s": float(max(r["time_s"] for r in base)),
        "T_upper_s": bb.T_upper_s,
        "time_over_bound_max": float(max(r["time_s"] / r["bound_s"] for r in base)),
        "ratio_observed": ratio_obs(base),
        "ratio_observed_online": float(np.mean([r["time_s"] for r in base]) / bb.T_lower_online_s),
        "ratio_theory": bb.C_eq5_15,
        "bounds_table_5_1": bb.to_json_dict(),
        "final_error_median_by_beta": err_norm,
        "final_error_median_by_beta_note": "median of ||x_n - x*|| / ||x_0 - x*|| (Figure 5.7b)",
        "final_error_m_median_by_beta": err_m,
        "prob_different_hypothesis_by_beta": p_diff,
        "sweep_beta": sweep("beta", BETAS, "beta"),
        "sweep_gamma": sweep("gamma", GAMMAS, "gamma"),
        "sweep_r0": sweep("r0_m", R0S, "r0_m"),
        "sweep_t_m": sweep("t_m_s", TMS, "t_m_s"),
    }


def _plot(summary: dict, curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matplotlib.ticker import NullFormatter, ScalarFormatter

    def logx_ticks(a, xs):
        a.set_xscale("log")
        a.set_xticks(xs)
        a.xaxis.set_major_formatter(ScalarFormatter())
        a.xaxis.set_minor_formatter(NullFormatter())

    fig, ax = plt.subplots(3, 4, figsize=(18, 12.5))
    betas = list(BETAS)
    a = ax[0, 0]
    a.plot(betas, [summary["prob_different_hypothesis_by_beta"][f"{b:g}"] for b in betas], "o-")
    a.set(title="Fig 5.7a: P(MH-EKF tracks another hypothesis)", xlabel="beta", ylabel="probability")
    a = ax[0, 1]
    for f in FILTERS:
        a.plot(betas, [summary["final_error_median_by_beta"][f][f"{b:g}"] for b in betas], "o-", label=f)
    a.set(title="Fig 5.7b: median final error / initial error", xlabel="beta", ylabel="normalized error")
    a.legend()
    for j, b in enumerate(FIG58_BETAS):
        a = ax[0, 2 + j]
        c = curves.get(b)
        if c is not None:
            med = np.median(c, axis=0)
            for k, f in enumerate(FILTERS):
                a.plot(range(med.shape[0]), med[:, k], "o-", label=f)
        a.set(title=f"Fig 5.8{'ab'[j]}: median error, beta = {b:g}", xlabel="measurement", ylabel="error (m)")
        a.legend()

    def sweep_plot(a, rows, x, key_obs, key_bound, title, xlabel, ylabel, logx=False, med=None):
        xs = [r[x] for r in rows]
        a.plot(xs, [r[key_obs] for r in rows], "o-", label="observed max")
        if med:
            a.plot(xs, [r[med] for r in rows], "s--", label="observed median")
        a.plot(xs, [r[key_bound] for r in rows], "k^-", label="bound")
        a.set(title=title, xlabel=xlabel, ylabel=ylabel)
        if logx:
            logx_ticks(a, xs)
        a.legend()

    sg = [{**r, "travel_bound_m": r["bound_s"] - r["N"] * BASE["t_m_s"]} for r in summary["sweep_gamma"]]
    sweep_plot(ax[1, 0], sg, "gamma", "travel_max_m", "travel_bound_m", "Fig 5.9a: distance vs gamma",
               "gamma", "distance (m)", True, "travel_median_m")
    sweep_plot(ax[1, 1], sg, "gamma", "n_measurements_max", "N", "Fig 5.9b: measurements vs gamma",
               "gamma", "measurements", True)
    sweep_plot(ax[1, 2], sg, "gamma", "time_max_s", "bound_s", "Fig 5.9c: time vs gamma (Thm 5.1)",
               "gamma", "time (s)", True, "time_median_s")
    sweep_plot(ax[1, 3], summary["sweep_beta"], "beta", "time_max_s", "bound_s", "Fig 5.9d: time vs beta (Thm 5.1)",
               "beta", "time (s)", False, "time_median_s")
    for a, name, x, title, logx in (
        (ax[2, 0], "sweep_r0", "r0_m", "Fig 5.10a: ratio vs hat r_0", True),
        (ax[2, 1], "sweep_beta", "beta", "Fig 5.10b: ratio vs beta", False),
        (ax[2, 2], "sweep_t_m", "t_m_s", "Fig 5.10c: ratio vs t_m", True),
    ):
        rows = summary[name]
        xs = [r[x] for r in rows]
        a.plot(xs, [r["ratio_theory"] for r in rows], "k^-", label="theory (Eq 5.15)")
        a.plot(xs, [r["ratio_observed"] for r in rows], "o-", label="observed E[T]/E[T(S')]")
        a.set(title=title, xlabel=x, ylabel="performance ratio")
        if logx:
            logx_ticks(a, xs)
        a.legend()
    a = ax[2, 3]
    ratios = curves.get("time_over_bound")
    if ratios is not None:
        a.hist(ratios, bins=40)
    a.axvline(1.0, color="k")
    a.set(title="Table 5.1: time / Theorem 5.1 bound per run", xlabel="T / T_upper", ylabel="runs")
    fig.suptitle(
        f"beta-cautious, abstract setting ({summary['trials']} trials per configuration; "
        f"Table 5.1: beta = gamma = 0.1, hat r_0 = 220 m, t_m = 120 s, sigma_s = 15 deg, sigma_0 = 100 m)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _run_cfg(args):
    cfg, trials, seed = args
    return run_configuration(cfg, trials, seed)


def run(trials: int = 1000, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True) -> dict:
    """Run the study; write CSV, PNG and JSON into ``out_dir``; return the summary.

    ``workers``: processes for the configurations (default: min(2, cpu count))."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    t0 = time.perf_counter()
    cfgs = configurations()
    # the expensive (all-filter) configurations first, for load balance
    cfgs.sort(key=lambda c: not c["filters"])
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    jobs = [(c, trials, seed) for c in cfgs]
    results = map_jobs(_run_cfg, jobs, workers)
    cfg_rows, curves = {}, {}
    for c, (rows, cv) in zip(cfgs, results):
        cfg_rows[_key(c)] = rows
        if cv:
            n = max(len(x) for x in cv)  # pad (isotropic priors all take the same n)
            curves[c["beta"]] = np.array([np.concatenate([x, np.repeat(x[-1:], n - len(x), 0)]) for x in cv])
    summary = _summarize(cfg_rows, cfgs, trials)
    base = cfg_rows[_key({**BASE, "filters": False})]
    curves["time_over_bound"] = np.array([r["time_s"] / r["bound_s"] for r in base])

    return write_outputs(out_dir, NAME, COLUMNS, (r for rows in cfg_rows.values() for r in rows), summary,
                         (lambda path: _plot(summary, curves, path)) if plot else None, t0, workers)


def report(summary: dict) -> str:
    """A few readable lines for the terminal."""
    s = summary
    lines = [
        f"beta-cautious study (abstract setting): {s['runs']} runs, {s['trials']} trials x "
        f"{s['configurations']} configurations",
        f"Table 5.1: measurements median {s['measurements_median']:g} (N = {s['N']}), "
        f"time median {s['time_median_s']:.0f} s, max {s['time_max_s']:.0f} s, "
        f"bound {s['T_upper_s']:.0f} s (max T/bound {s['time_over_bound_max']:.3f})",
        f"Theorem 5.1 violations: {s['bound_violations']} at Table 5.1, "
        f"{s['bound_violations_all_runs']} over all runs",
        f"ratio observed {s['ratio_observed']:.3f} (E[T]/E[T(S')]), theory (Eq 5.15) {s['ratio_theory']:.3f}",
        "median final error / initial error by beta:",
    ]
    for f, d in s["final_error_median_by_beta"].items():
        lines.append(f"  {f:<10} " + "  ".join(f"{b}:{v:.3f}" for b, v in d.items()))
    lines.append(f"wall time {s['wall_time_s']:.1f} s ({s['workers']} worker(s))")
    return "\n".join(lines)

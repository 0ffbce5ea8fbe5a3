"""Study ``local-search``: Four-Path against Twelve-Path (thesis 8.3, Figures 8.8 and 8.9).

Abstract setting (default, ``twin.missions.local_search_abstract``): disc sensing with
r uniform in [50, 100] m per tag, v = 1 m/s, a stop every 2 m to sample (t = 0.03 s a
frequency, 8.3), N = 10 fish in the lake.

* Figure 8.8: 1..10 aggregations (at least one fish each, the rest assigned at random),
  time to initialize all 10 fish, mean / min / max over ``trials``.
* Figure 8.9: one aggregation of 1..10 fish, at sampling times ``T_SAMPLES``.

Both strategies see the same aggregations and approach directions (common random
numbers); one random stream per configuration and trial (``twin.rng``), so results do
not depend on the number of workers.

Physics setting (``--physics``, ``run_physics``): the full twin. Each aggregation sits
alone in a 3 km x 3 km lake (the lake's other tags far away, still on the frequency
list); depths uniform in [0.75, 2] m (detection ranges ~70-100 m, the 50-100 m of 8.3),
tags uniform in a disc of half the smallest range (Definition 1); a boat 250 m away
drives towards it scanning, and the local search (``twin.missions.local_search``,
entry step included) runs from the first detection. Time = detection to the end of the
search, summed over the lake's aggregations.

Outputs in ``out_dir``: ``local-search.csv`` (one row per trial and configuration),
``.png`` (Figures 8.8, 8.9), ``.json`` (``by_n_aggregations``: ``four_path_mean_s``,
``twelve_path_mean_s``, min, max, initialized and consistent counts per number of
aggregations; ``by_aggregation_size``: the same per size and sampling time; Eq 8.2/8.3
bounds).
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

NAME = "local-search"
N_FISH = 10
N_AGGREGATIONS = tuple(range(1, 11))
SIZES = tuple(range(1, 11))
T_SAMPLE_S = 0.03  # 8.3
T_SAMPLES = (0.03, 1.0)  # Figure 8.9: low and high sampling time
SPEED_MPS = 1.0
STEP_M = 2.0
R_RANGE_M = (50.0, 100.0)
STRATEGIES = ("four-path", "twelve-path")
PHYSICS_N_AGGREGATIONS = (1, 2, 5, 10)
PHYSICS_MAX_TRIALS = 20  # a physics trial is 2 x 18 world runs; the CLI's default 1000 is capped here

COLUMNS = ["figure", "setting", "n_aggregations", "size", "t_sample_s", "trial",
           "four_path_s", "twelve_path_s", "four_path_travel_m", "twelve_path_travel_m",
           "four_path_initialized", "twelve_path_initialized", "four_path_consistent",
           "twelve_path_consistent", "n_fish"]


def _trial(figure: str, n_aggs: int, size: int | None, t_sample: float, trial: int, seed: int) -> dict:
    from ..missions import local_search_abstract as L

    rng = stream(seed, NAME, figure, n_aggs, size, trial)  # shared by both strategies
    sizes = L.split_fish(rng, N_FISH, n_aggs) if size is None else [size]
    aggs = [L.make_aggregation(rng, m, R_RANGE_M, step_m=STEP_M) for m in sizes]
    row = {"figure": figure, "setting": "abstract", "n_aggregations": n_aggs, "size": size or "",
           "t_sample_s": t_sample, "trial": trial, "n_fish": sum(sizes)}
    for s in STRATEGIES:
        out = L.evaluate(aggs, s, N_FISH, speed_mps=SPEED_MPS, t_sample_s=t_sample, step_m=STEP_M)
        k = s.replace("-", "_")
        row[f"{k}_s"] = out.time_s
        row[f"{k}_travel_m"] = out.travel_m
        row[f"{k}_initialized"] = out.initialized
        row[f"{k}_consistent"] = out.consistent
    return row


def _jobs(trials: int) -> list[tuple]:
    jobs = [("8.8", m, None, T_SAMPLE_S) for m in N_AGGREGATIONS]
    jobs += [("8.9", 1, m, t) for t in T_SAMPLES for m in SIZES]
    return jobs


def _run_job(args) -> list[dict]:
    (figure, n_aggs, size, t), trials, seed = args
    return [_trial(figure, n_aggs, size, t, i, seed) for i in range(trials)]


def _stats(rows: list[dict], key: str) -> dict:
    v = np.array([r[key] for r in rows], dtype=float)
    return {"mean_s": float(v.mean()), "min_s": float(v.min()), "max_s": float(v.max())}


def _group(rows: list[dict]) -> dict:
    out = {}
    for s in STRATEGIES:
        k = s.replace("-", "_")
        st = _stats(rows, f"{k}_s")
        out.update({f"{k}_{a}": b for a, b in st.items()})
        out[f"{k}_travel_mean_m"] = float(np.mean([r[f"{k}_travel_m"] for r in rows]))
        out[f"{k}_initialized_fraction"] = float(np.sum([r[f"{k}_initialized"] for r in rows])
                                                 / np.sum([r["n_fish"] for r in rows]))
        init = np.sum([r[f"{k}_initialized"] for r in rows])
        out[f"{k}_consistent_fraction"] = float(np.sum([r[f"{k}_consistent"] for r in rows]) / max(init, 1))
    out["four_path_faster_fraction"] = float(np.mean([r["four_path_s"] < r["twelve_path_s"] for r in rows]))
    return out


def _summarize(rows: list[dict], trials: int, setting: str) -> dict:
    by_n = []
    for m in sorted({r["n_aggregations"] for r in rows if r["figure"] == "8.8"}):
        rs = [r for r in rows if r["figure"] == "8.8" and r["n_aggregations"] == m]
        by_n.append({"n_aggregations": m, "trials": len(rs), **_group(rs)})
    by_size = []
    for t in sorted({r["t_sample_s"] for r in rows if r["figure"] == "8.9"}):
        for m in sorted({r["size"] for r in rows if r["figure"] == "8.9" and r["t_sample_s"] == t}):
            rs = [r for r in rows if r["figure"] == "8.9" and r["t_sample_s"] == t and r["size"] == m]
            by_size.append({"t_sample_s": t, "size": m, "trials": len(rs), **_group(rs)})
    r_max = R_RANGE_M[1]
    return {
        "study": NAME,
        "setting": setting,
        "trials": trials,
        "runs": len(rows),
        "parameters": {"n_fish": N_FISH, "r_range_m": list(R_RANGE_M), "speed_mps": SPEED_MPS,
                       "step_m": STEP_M, "t_sample_s": T_SAMPLE_S, "t_samples_fig_8_9": list(T_SAMPLES)},
        "four_path_faster_fraction": float(np.mean([r["four_path_s"] < r["twelve_path_s"] for r in rows])),
        "by_n_aggregations": by_n,
        "by_aggregation_size": by_size,
        "bounds_r100": {"eq_8_2_single_worst_s": B.local_search_cost_worst("single", r_max, SPEED_MPS, 0.0),
                        "eq_8_3_four_path_worst_s": B.local_search_cost_worst("four-path", r_max, SPEED_MPS, 0.0),
                        "twelve_path_worst_s": B.local_search_cost_worst("twelve-path", r_max, SPEED_MPS, 0.0)},
    }


def _plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_n = summary["by_n_aggregations"]
    by_size = summary["by_aggregation_size"]
    ts = sorted({r["t_sample_s"] for r in by_size})
    fig, ax = plt.subplots(1, 1 + len(ts), figsize=(6 * (1 + len(ts)), 4.8))
    ax = np.atleast_1d(ax)

    def band(a, rows, x, k, label, style):
        xs = [r[x] for r in rows]
        mean = np.array([r[f"{k}_mean_s"] for r in rows]) / 60
        lo = mean - np.array([r[f"{k}_min_s"] for r in rows]) / 60
        hi = np.array([r[f"{k}_max_s"] for r in rows]) / 60 - mean
        a.errorbar(xs, mean, yerr=[lo, hi], fmt=style, capsize=3, label=label)

    a = ax[0]
    band(a, by_n, "n_aggregations", "four_path", "Four-Path", "o-")
    band(a, by_n, "n_aggregations", "twelve_path", "Twelve-Path", "s--")
    a.set(title=f"Fig 8.8: initialize all {summary['parameters']['n_fish']} fish ({summary['setting']})",
          xlabel="number of aggregations", ylabel="time (min): mean, bars min..max")
    a.legend()
    for j, t in enumerate(ts):
        a = ax[1 + j]
        rows = [r for r in by_size if r["t_sample_s"] == t]
        band(a, rows, "size", "four_path", "Four-Path", "o-")
        band(a, rows, "size", "twelve_path", "Twelve-Path", "s--")
        a.set(title=f"Fig 8.9: one aggregation, sampling {t:g} s per frequency", xlabel="fish in the aggregation",
              ylabel="time (min)")
        a.legend()
    fig.suptitle(f"local search, {summary['setting']} setting, {summary['trials']} trials per point")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _write(rows: list[dict], summary: dict, out_dir, plot: bool, t0: float, workers: int) -> dict:
    return write_outputs(out_dir, NAME, COLUMNS, rows, summary, (lambda path: _plot(summary, path)) if plot else None,
                         t0, workers)


def run(trials: int = 1000, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True) -> dict:
    """The abstract study; writes CSV, PNG and JSON into ``out_dir``; returns the summary."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    t0 = time.perf_counter()
    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    jobs = [(j, trials, seed) for j in _jobs(trials)]
    parts = map_jobs(_run_job, jobs, workers)
    rows = [r for p in parts for r in p]
    return _write(rows, _summarize(rows, trials, "abstract"), out_dir, plot, t0, workers)


# --------------------------------------------------------------------------- physics
LAKE_M = 3000.0


def _physics_scenario(agg_targets, depths, others: int, seed: int, start_xy, frequencies):
    from ..scenario import load_scenario_text

    c = LAKE_M / 2
    tags = []
    for i, ((x, y), d) in enumerate(zip(agg_targets, depths)):
        tags.append(f"  - {{name: a{i}, frequency_mhz: {frequencies[i]:.3f}, position: [{c + x:.2f}, {c + y:.2f}], "
                    f"depth_m: {d:.2f}}}")
    corners = [(150, 150), (LAKE_M - 150, 150), (150, LAKE_M - 150), (LAKE_M - 150, LAKE_M - 150)]
    for j in range(others):  # the lake's other fish: on the list, never heard here
        x, y = corners[j % 4]
        x += 60 * (j // 4)
        tags.append(f"  - {{name: o{j}, frequency_mhz: {frequencies[len(agg_targets) + j]:.3f}, "
                    f"position: [{x:.1f}, {y:.1f}], depth_m: 1.0}}")
    text = f"""
name: local-search-physics
seed: {seed}
lake: {{outline: [[0, 0], [{LAKE_M}, 0], [{LAKE_M}, {LAKE_M}], [0, {LAKE_M}]]}}
tags:
{chr(10).join(tags)}
robots: [{{name: boat1, start: {{x_m: {c + start_xy[0]:.2f}, y_m: {c + start_xy[1]:.2f}}}}}]
mission: {{controller: executive, duration_s: 30000, params: {{localize: false}}}}
"""
    return load_scenario_text(text)


def physics_trial(strategy: str, agg_targets, depths, n_frequencies: int, seed: int, start_xy) -> dict:
    """One aggregation in the twin: approach, first detection, local search. Value: dict
    with ``time_s`` (detection to end), ``initialized``, ``consistent`` (true position
    inside the fitted circle), ``detected``."""
    from ..missions.local_search import LocalSearchParams, enter_circle, four_path, twelve_path
    from ..missions.scanning import drive_and_scan, scan_here
    from ..physics.navigation import water_map
    from ..record.telemetry import Telemetry
    from ..runtime import MissionContext
    from ..world import World

    freqs = [48.0 + 0.141 * k for k in range(n_frequencies)]
    s = _physics_scenario(agg_targets, depths, n_frequencies - len(agg_targets), seed, start_xy, freqs)
    w = World(s, Telemetry())
    env, robot = w.env, w.robots[0]
    ctx = MissionContext(env, s, w.robots, w.telemetry)
    water = water_map(ctx.water, clearance_m=13.0)  # one map per lake in a process
    p = LocalSearchParams(strategy=strategy)
    c = (LAKE_M / 2, LAKE_M / 2)
    out = {"time_s": math.nan, "initialized": 0, "consistent": 0, "detected": False}

    def controller():
        hit = {}

        def on(d):
            if d.n_pulses:
                hit["tag"] = ctx.tag_by_frequency(d.frequency_mhz)
                return "detection"
            return None

        far = (2 * c[0] - robot.home_xy_m[0], 2 * c[1] - robot.home_xy_m[1])  # drive through the aggregation
        while "tag" not in hit:  # a detection, confirmed at rest as the executive does
            res = yield env.process(drive_and_scan(env, robot, far, lambda: list(freqs), 2.0, on))
            if "tag" not in hit:
                return
            heard = yield env.process(scan_here(env, robot, [hit["tag"].frequency_mhz], p.center_dwell_s,
                                                [math.radians(a) for a in p.servo_angles_deg],
                                                p.center_min_pulses))
            if not heard:
                del hit["tag"]
                if res.goto.reached:
                    return
        out["detected"] = True
        t0 = env.now
        entry = yield from enter_circle(env, robot, ctx, hit["tag"], far, p)
        fn = four_path if strategy == "four-path" else twelve_path
        res = yield from fn(env, robot, ctx, water, hit["tag"], entry.origin_xy_m, ctx.tags, p)
        out["time_s"] = env.now - t0
        truth = {t.name: (c[0] + x, c[1] + y) for t, (x, y) in zip(s.tags, agg_targets)}
        for name, ti in res.inits.items():
            if ti.ok and name in truth:
                out["initialized"] += 1
                out["consistent"] += int(math.dist(ti.circle.center_xy_m, truth[name]) <= ti.circle.radius_m)

    proc = env.process(controller())
    env.run(until=proc)
    return out


def _physics_aggregation(rng, size: int):
    from ..physics.propagation import Propagation
    from ..physics.radio import detection_range_m

    depths = rng.uniform(0.75, 2.0, size)
    rstar = min(detection_range_m(float(d), Propagation()) for d in depths)
    rho = 0.5 * rstar * np.sqrt(rng.uniform(0, 1, size)) * (1 - 1e-9)
    ang = rng.uniform(0, 2 * math.pi, size)
    targets = [(float(a * math.cos(b)), float(a * math.sin(b))) for a, b in zip(rho, ang)]
    phi = rng.uniform(0, 2 * math.pi)
    start = (250.0 * math.cos(phi), 250.0 * math.sin(phi))
    return targets, depths.tolist(), start


def _physics_job(args) -> list[dict]:
    n_aggs, trial, seed = args
    from ..missions import local_search_abstract as L

    rng = stream(seed, NAME, "physics", n_aggs, trial)
    sizes = L.split_fish(rng, N_FISH, n_aggs)
    aggs = [_physics_aggregation(rng, m) for m in sizes]
    row = {"figure": "8.8", "setting": "physics", "n_aggregations": n_aggs, "size": "",
           "t_sample_s": 2.0, "trial": trial, "n_fish": N_FISH}
    for s in STRATEGIES:
        k = s.replace("-", "_")
        tot, init, cons = 0.0, 0, 0
        for j, (targets, depths, start) in enumerate(aggs):
            world_seed = int(stream(seed, NAME, "physics-world", n_aggs, trial, j).integers(2**31))
            o = physics_trial(s, targets, depths, N_FISH, world_seed, start)
            tot += o["time_s"] if o["detected"] else 0.0
            init += o["initialized"]
            cons += o["consistent"]
        row[f"{k}_s"] = tot
        row[f"{k}_travel_m"] = math.nan
        row[f"{k}_initialized"] = init
        row[f"{k}_consistent"] = cons
    return [row]


def run_physics(trials: int = 3, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
                plot: bool = True, n_aggregations=PHYSICS_N_AGGREGATIONS) -> dict:
    """The study through the full twin (Figure 8.8 only: dwell 2 s a frequency, so the
    sampling time is the twin's). ``trials`` per number of aggregations."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    requested, trials = trials, min(trials, PHYSICS_MAX_TRIALS)
    t0 = time.perf_counter()
    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    jobs = [(m, i, seed) for m in n_aggregations for i in range(trials)]
    parts = map_jobs(_physics_job, jobs, workers)
    rows = [r for p in parts for r in p]
    summary = _summarize(rows, trials, "physics")
    summary["parameters"].update({"lake_m": LAKE_M, "depth_range_m": [0.75, 2.0], "dwell_s": 2.0,
                                  "approach_m": 250.0})
    summary["trials_requested"] = requested
    return _write(rows, summary, out_dir, plot, t0, workers)


def report(summary: dict) -> str:
    """A few readable lines for the terminal."""
    s = summary
    lines = [f"local-search study ({s['setting']} setting): {s['runs']} runs, {s['trials']} trials per point; "
             f"Four-Path faster in {100 * s['four_path_faster_fraction']:.0f}% of them",
             f"{'aggregations':>12} {'Four-Path mean':>15} {'Twelve-Path mean':>17}  (min..max, min)"]
    for r in s["by_n_aggregations"]:
        lines.append(f"{r['n_aggregations']:>12} {r['four_path_mean_s'] / 60:>12.1f} min {r['twelve_path_mean_s'] / 60:>13.1f} min"
                     f"  ({r['four_path_min_s'] / 60:.0f}..{r['four_path_max_s'] / 60:.0f} vs "
                     f"{r['twelve_path_min_s'] / 60:.0f}..{r['twelve_path_max_s'] / 60:.0f})")
    if s.get("trials_requested", s["trials"]) != s["trials"]:
        lines.append(f"(physics: {s['trials_requested']} trials requested, capped at {s['trials']})")
    for k, name in (("four_path", "Four-Path"), ("twelve_path", "Twelve-Path")):
        rows = s["by_n_aggregations"]
        lines.append(f"{name}: initialized {100 * np.mean([r[k + '_initialized_fraction'] for r in rows]):.0f}% of the fish, "
                     f"{100 * np.mean([r[k + '_consistent_fraction'] for r in rows]):.0f}% of those inside their circle")
    b = s["bounds_r100"]
    lines.append(f"bounds at r = 100 m: Eq 8.2 {b['eq_8_2_single_worst_s'] / 60:.1f} min, Eq 8.3 (Four-Path, 5 fish) "
                 f"{b['eq_8_3_four_path_worst_s'] / 60:.1f} min, Twelve-Path {b['twelve_path_worst_s'] / 60:.1f} min")
    lines.append(f"wall time {s['wall_time_s']:.1f} s ({s['workers']} worker(s))")
    return "\n".join(lines)

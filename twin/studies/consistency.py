"""Study ``consistency``: are the twin's localized fixes as good as they say, over seeds?

Runs one scenario (the executive's search, local search and beta-cautious) over ``seeds``
seeds with each estimator (``mission.estimator``: ``ekf``, ``batch``, ``mhekf``,
``gsf``) and judges every localized fix against the truth the world knows:

* NEES = e' P^-1 e (thesis 3.3; e the error against where the fish was when the estimate
  was made, P the reported covariance) should follow chi-square with 2 degrees of
  freedom: 5 % above 5.99, 0.1 % above 13.82; the QQ plot sets the sorted NEES against the
  chi-square(2) quantiles -2 ln(1 - p) at p = (i - 0.5) / n;
* the error against the reported 1-sigma (major axis);
* the wrong-half rate: a bearing whose used half (``z`` or ``z + pi``) points more than
  90 deg from the true direction from the robot's true position to where the fish was at
  mid-bearing (Lemma 5.1 allows it with probability beta). The used half is the one the
  filter applied at its update (``ekf``, ``mhekf``, ``gsf``: the bearing record's
  ``used_rad``); the batch estimator keeps both and picks in every solve, so its used
  half is the one toward the reported fix. ``wrong_half_at_fix`` judges every estimator
  that way: the half toward the tag's final estimate, as the final batch MAP uses it;
* the Theorem 5.1 labels of the beta-cautious runs (the summary's ``localization``
  records when present, else the bound printed in the tag's reason).

NEES is computed here from the summary's estimate and covariance and the world's truth;
the summary's own ``nees`` (when the run reports one) is kept beside it. Seeds are those
of ``twin sweep`` (``twin.sweep.run_seed``, common seeding), so each row's ``repro``
command repeats the run alone; runs go through the sweep's process pool.

Outputs in ``out_dir``: ``consistency.csv`` (one row per localized fix),
``consistency-bearings.csv`` (one row per bearing), ``consistency-runs.csv`` (one row per
beta-cautious run with its bound label), ``consistency.png`` (per estimator: NEES
histogram, QQ plot, error against 1-sigma) and ``consistency.json`` (per estimator).
"""

from __future__ import annotations

import csv
import math
import re
from pathlib import Path

import numpy as np

NAME = "consistency"
ESTIMATORS = ("ekf", "batch", "mhekf", "gsf")
CHI2_2_95 = -2.0 * math.log(0.05)  # 5.991: chi-square(2) 95 % quantile
CHI2_2_999 = -2.0 * math.log(0.001)  # 13.816: 99.9 %
WRONG_HALF_RAD = math.pi / 2
QQ_POINTS = 99

FIX_COLUMNS = [
    "estimator", "seed", "tag", "method", "bearings", "wrong_half_bearings", "wrong_half_at_fix", "estimate_t_s",
    "estimate_x_m", "estimate_y_m", "true_x_m", "true_y_m", "cov_xx_m2", "cov_xy_m2", "cov_yy_m2",
    "error_m", "sigma_major_m", "sigma_minor_m",
    "error_over_sigma", "nees", "nees_summary", "repro",
]
BEARING_COLUMNS = [
    "estimator", "seed", "tag", "t_s", "ok", "reason", "true_range_m", "sensor_error_m", "z_rad", "used_rad",
    "true_direction_rad", "used_off_deg", "wrong_half", "fix_half_rad", "wrong_half_at_fix", "duration_s",
]
RUN_COLUMNS = [
    "estimator", "seed", "tag", "localized", "time_s", "bound_s", "within_bound", "why_over", "label_source",
]


def chi2_2_quantile(p):
    """Quantile of chi-square with 2 dof: -2 ln(1 - p)."""
    return -2.0 * np.log1p(-np.asarray(p, dtype=float))


def nees(error_xy, cov) -> float:
    """e' P^-1 e for a 2-vector error and a 2x2 covariance (inf if P is singular)."""
    e = np.asarray(error_xy, dtype=float)
    P = np.asarray(cov, dtype=float)
    try:
        return float(e @ np.linalg.solve(P, e))
    except np.linalg.LinAlgError:
        return math.inf


# -- one run (in a worker) -------------------------------------------------------------
def run_one(task: tuple) -> dict:
    """Simulate ``(file, text, overrides, estimator, seed)`` with the world's truth beside
    each bearing (``twin.truth``) and return its fix, bearing and run rows (plain data,
    for the pool)."""
    from twin.sweep.runner import load_point, repro_command
    from twin.truth import run_with_truth

    file, text, overrides, estimator, seed = task
    overrides = [list(o) for o in overrides] + [["mission.estimator", estimator]]
    summary, truth = run_with_truth(load_point(text, file, overrides, seed))
    bearings = []
    for b in truth:
        est = summary["tags"][b["tag"]]["estimate_xy_m"]
        fix_half = None
        if b["ok"] and est is not None:  # the half toward the final estimate
            toward = math.atan2(est[1] - b["sensor_xy_m"][1], est[0] - b["sensor_xy_m"][0])
            fix_half = b["z_rad"] if abs(_wrap(b["z_rad"] - toward)) <= WRONG_HALF_RAD else _wrap(b["z_rad"] + math.pi)
        used = fix_half if estimator == "batch" else b["used_rad"]
        off = None if used is None else abs(_wrap(used - b["true_direction_rad"]))
        off_fix = None if fix_half is None else abs(_wrap(fix_half - b["true_direction_rad"]))
        bearings.append({
            "estimator": estimator, "seed": seed, "tag": b["tag"], "t_s": b["t_s"], "ok": int(b["ok"]),
            "reason": b["reason"].split(":")[0], "true_range_m": b["true_range_m"],
            "sensor_error_m": b["sensor_error_m"], "z_rad": "" if b["z_rad"] is None else b["z_rad"],
            "used_rad": "" if used is None else used, "true_direction_rad": b["true_direction_rad"],
            "used_off_deg": "" if off is None else math.degrees(off),
            "wrong_half": "" if off is None else int(off > WRONG_HALF_RAD),
            "fix_half_rad": "" if fix_half is None else fix_half,
            "wrong_half_at_fix": "" if off_fix is None else int(off_fix > WRONG_HALF_RAD),
            "duration_s": b["duration_s"],
        })
    repro = repro_command(file, seed, overrides)
    fixes, runs = [], []
    for name, t in summary["tags"].items():
        for rec in _bound_records(name, t, summary.get("localization")):
            runs.append({"estimator": estimator, "seed": seed, **rec})
        if not t["localized"] or t["cov_m2"] is None:
            continue
        truth = np.asarray(t.get("true_xy_at_estimate_m") or t["true_xy_m"], dtype=float)
        est = np.asarray(t["estimate_xy_m"], dtype=float)
        cov = np.asarray(t["cov_m2"], dtype=float)
        ev = np.linalg.eigvalsh(0.5 * (cov + cov.T))
        err = float(np.hypot(*(est - truth)))
        smaj, smin = math.sqrt(max(ev[1], 0.0)), math.sqrt(max(ev[0], 0.0))
        mine = [b for b in bearings if b["tag"] == name and b["ok"]]
        fixes.append({
            "estimator": estimator, "seed": seed, "tag": name, "method": t["method"], "bearings": t["bearings"],
            "wrong_half_bearings": sum(b["wrong_half"] == 1 for b in mine),
            "wrong_half_at_fix": sum(b["wrong_half_at_fix"] == 1 for b in mine), "estimate_t_s": t["estimate_t_s"],
            "estimate_x_m": est[0], "estimate_y_m": est[1], "true_x_m": truth[0], "true_y_m": truth[1],
            "cov_xx_m2": cov[0, 0], "cov_xy_m2": cov[0, 1], "cov_yy_m2": cov[1, 1],
            "error_m": err, "sigma_major_m": smaj, "sigma_minor_m": smin,
            "error_over_sigma": err / smaj if smaj > 0 else math.inf, "nees": nees(est - truth, cov),
            "nees_summary": "" if t.get("nees") is None else t["nees"], "repro": repro,
        })
    return {"estimator": estimator, "seed": seed, "fixes": fixes, "bearings": bearings, "runs": runs,
            "tags": len(summary["tags"]), "localized": summary["tags_localized"]}


_BOUND_RE = re.compile(r"(\d+) s, Theorem 5\.1 bound (\d+) s \((within|over)[):]")


def _bound_records(name: str, tag: dict, records: list | None) -> list[dict]:
    """The tag's beta-cautious runs with their Theorem 5.1 labels: the summary's
    ``localization`` records of this tag (``records``, each with ``tag``), else the
    bound printed in its reason text."""
    recs = [r for r in records or [] if r.get("tag") == name]
    if records is not None:
        out = []
        for r in recs:
            within = r.get("within_bound")
            out.append({"tag": name, "localized": int(tag["localized"]), "time_s": r.get("time_s", ""),
                        "bound_s": "" if r.get("bound_s") is None else r["bound_s"],
                        "within_bound": "" if within is None else int(bool(within)),
                        "why_over": r.get("why_over") or "", "label_source": "localization"})
        return out
    m = _BOUND_RE.search(tag.get("reason") or "")
    if not m:
        return []
    return [{"tag": name, "localized": int(tag["localized"]), "time_s": float(m[1]), "bound_s": float(m[2]),
             "within_bound": int(m[3] == "within"), "why_over": "", "label_source": "reason"}]


# -- the study -------------------------------------------------------------------------
def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _mean01(flags) -> float | None:
    """Mean of the 0/1 flags that are set ("" = not defined), or None."""
    v = [f for f in flags if f != ""]
    return sum(v) / len(v) if v else None


def _frac(x, cond) -> float | None:
    return float(np.mean(cond)) if len(x) else None


def _summarize_estimator(name: str, results: list[dict], failed: list[dict]) -> dict:
    fixes = [f for r in results for f in r["fixes"]]
    bearings = [b for r in results for b in r["bearings"]]
    runs = [x for r in results for x in r["runs"]]
    v = np.array([f["nees"] for f in fixes], dtype=float)
    err = np.array([f["error_m"] for f in fixes], dtype=float)
    sig = np.array([f["sigma_major_m"] for f in fixes], dtype=float)
    ok = [b for b in bearings if b["ok"]]
    used = [b for b in ok if b["wrong_half"] != ""]
    tags = sum(r["tags"] for r in results)
    labelled = [x for x in runs if x["within_bound"] != ""]
    over = [x for x in labelled if not x["within_bound"]]
    out = {
        "runs": len(results) + len(failed),
        "runs_failed": [{"seed": f["seed"], "error": f["error"]} for f in failed],
        "tags": tags,
        "localized": len(fixes),
        "localized_in_summaries": sum(r["localized"] for r in results),
        "localized_fraction": len(fixes) / tags if tags else None,
        "nees": {
            "mean": float(v.mean()) if v.size else None,
            "median": float(np.median(v)) if v.size else None,
            "over_5_99": _frac(v, v > CHI2_2_95),
            "over_13_8": _frac(v, v > CHI2_2_999),
            "expected_over_5_99": 0.05, "expected_over_13_8": 0.001,
            "ks_p": None,
        },
        "error_m": {"median": float(np.median(err)) if err.size else None,
                    "p95": float(np.percentile(err, 95)) if err.size else None},
        "sigma_major_m": {"median": float(np.median(sig)) if sig.size else None},
        "error_over_sigma": {"median": float(np.median(err / sig)) if err.size else None,
                             "over_3": _frac(err, err > 3.0 * sig)},
        "bearings": {
            "taken": len(bearings), "ok": len(ok), "failed": len(bearings) - len(ok),
            "failure_rate": (len(bearings) - len(ok)) / len(bearings) if bearings else None,
            "used": len(used), "wrong_half": sum(b["wrong_half"] for b in used),
            "wrong_half_rate": sum(b["wrong_half"] for b in used) / len(used) if used else None,
            "wrong_half_at_fix_rate": _mean01([b["wrong_half_at_fix"] for b in ok]),
            "under_10_m": _frac(ok, np.array([b["true_range_m"] < 10.0 for b in ok])),
        },
        "fixes_with_wrong_half": _frac(fixes, np.array([f["wrong_half_bearings"] > 0 for f in fixes])),
        "fixes_with_wrong_half_at_fix": _frac(fixes, np.array([f["wrong_half_at_fix"] > 0 for f in fixes])),
        "bounds": {
            "runs": len(runs), "labelled": len(labelled), "unlabelled": len(runs) - len(labelled),
            "within": len(labelled) - len(over), "over": len(over),
            "within_fraction": (len(labelled) - len(over)) / len(labelled) if labelled else None,
            "over_without_why": sum(1 for x in over if not x["why_over"]),
            "label_source": sorted({x["label_source"] for x in runs}),
        },
        "qq": qq(v),
    }
    if v.size >= 2:
        from scipy import stats

        out["nees"]["ks_p"] = float(stats.kstest(v, "chi2", args=(2,)).pvalue)
    return out


def qq(v) -> dict:
    """QQ points of NEES against chi-square(2): at most QQ_POINTS probabilities
    (i - 0.5) / n, the chi-square quantiles there and the NEES order statistics."""
    v = np.sort(np.asarray(v, dtype=float))
    n = v.size
    if n == 0:
        return {"p": [], "chi2": [], "nees": []}
    idx = np.unique(np.linspace(0, n - 1, min(n, QQ_POINTS)).round().astype(int))
    p = (idx + 0.5) / n
    return {"p": p.tolist(), "chi2": chi2_2_quantile(p).tolist(), "nees": v[idx].tolist()}


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, columns, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def _plot(results_by: dict, summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    names = list(results_by)
    fig, axes = plt.subplots(len(names), 3, figsize=(14, 3.6 * len(names)), squeeze=False)
    for row, name in zip(axes, names):
        fixes = [f for r in results_by[name] for f in r["fixes"]]
        v = np.array([f["nees"] for f in fixes], dtype=float)
        s = summary["estimators"][name]
        a = row[0]
        cap = 30.0
        a.hist(np.minimum(v, cap), bins=np.linspace(0, cap, 31), density=True, alpha=0.6, label="NEES (>30 at 30)")
        x = np.linspace(0, cap, 200)
        a.plot(x, 0.5 * np.exp(-x / 2), "k", label="chi-square(2)")
        for q in (CHI2_2_95, CHI2_2_999):
            a.axvline(q, color="r", ls=":", lw=1)
        frac = s["nees"]
        a.set_title(f"{name}: {len(v)} fixes\n>5.99 {_pct(frac['over_5_99'])} (5 %), "
                    f">13.8 {_pct(frac['over_13_8'])} (0.1 %)", fontsize=9)
        a.set(xlabel="NEES", ylabel="density")
        a.legend(fontsize=7)
        a = row[1]
        q = s["qq"]
        if q["chi2"]:
            a.loglog(q["chi2"], np.maximum(q["nees"], 1e-3), "o", ms=3)
            lim = [q["chi2"][0], q["chi2"][-1]]
            a.loglog(lim, lim, "k", lw=1, label="NEES = quantile")
            a.legend(fontsize=7)
        a.set_title(f"{name}: QQ against chi-square(2)", fontsize=9)
        a.set(xlabel="chi-square(2) quantile", ylabel="NEES")
        a = row[2]
        sig = np.array([f["sigma_major_m"] for f in fixes])
        err = np.array([f["error_m"] for f in fixes])
        if sig.size:
            a.loglog(sig, np.maximum(err, 1e-2), "o", ms=3, alpha=0.6)
            lim = [0.5 * sig.min(), 2.0 * sig.max()]
            for k, ls in ((1, "-"), (3, "--")):
                a.loglog(lim, [k * lim[0], k * lim[1]], "k", ls=ls, lw=1, label=f"error = {k} sigma")
            a.legend(fontsize=7)
            # ticks at 1, 2, 5 x 10^k as plain numbers (matplotlib's minor labels of a decade overlap)
            a.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            a.xaxis.set_major_formatter(ScalarFormatter())
            a.xaxis.set_minor_formatter(NullFormatter())
        b = s["bearings"]
        a.set_title(f"{name}: wrong half {_pct(b['wrong_half_rate'])} of {b['used']} bearings\n"
                    f"Theorem 5.1 bound held in {_pct(s['bounds']['within_fraction'])} of runs", fontsize=9)
        a.set(xlabel="reported 1-sigma (major axis), m", ylabel="error, m")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    tmp.replace(path)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def run(seeds: int = 20, out_dir="out", scenario: str | None = None, estimators=ESTIMATORS,
        overrides=(), base_seed: int | None = None, workers: int | None = None, plot: bool = True) -> dict:
    """Run ``scenario`` (default ``scenarios/default.yaml``) for ``seeds`` seeds with each
    estimator and write the outputs (see the module doc). ``overrides``: ``(path, value)``
    pairs as ``--set``; ``base_seed``: instead of the scenario's seed. Returns the JSON."""
    import time

    from twin.cli.common import DEFAULT_SCENARIO
    from twin.scenario import load_scenario
    from twin.sweep import LocalPool, run_seed
    from twin.sweep.runner import yaml_value

    file = str(scenario or DEFAULT_SCENARIO)
    text = Path(file).read_text(encoding="utf-8")
    base = load_scenario(file, overrides=list(overrides), seed=base_seed)  # bad input fails here, before any run
    for e in estimators:
        if e not in ESTIMATORS:
            raise ValueError(f"unknown estimator {e!r} (one of {', '.join(ESTIMATORS)})")
    run_seeds = [run_seed(base.seed, i) for i in range(seeds)]
    ov = tuple((p, v) for p, v in overrides)
    tasks = [(file, text, ov, e, s) for e in estimators for s in run_seeds]
    t0 = time.perf_counter()
    done: dict[tuple, dict] = {}
    failed: dict[str, list] = {e: [] for e in estimators}
    with LocalPool(min(workers or 2, len(tasks))) as pool:
        for task, res in pool.map(run_one, tasks):
            if isinstance(res, BaseException):
                failed[task[3]].append({"seed": task[4], "error": f"{type(res).__name__}: {res}"})
            else:
                done[(task[3], task[4])] = res
    by = {e: [done[(e, s)] for s in run_seeds if (e, s) in done] for e in estimators}
    summary = {
        "study": NAME, "scenario": file, "overrides": [[p, yaml_value(v)] for p, v in ov], "seeds": run_seeds,
        "thresholds": {"chi2_2_95": CHI2_2_95, "chi2_2_999": CHI2_2_999, "wrong_half_deg": 90.0},
        "estimators": {e: _summarize_estimator(e, by[e], failed[e]) for e in estimators},
        "wall_time_s": time.perf_counter() - t0,
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = lambda key: [x for e in estimators for r in by[e] for x in r[key]]  # noqa: E731
    _write_csv(out / f"{NAME}.csv", FIX_COLUMNS, rows("fixes"))
    _write_csv(out / f"{NAME}-bearings.csv", BEARING_COLUMNS, rows("bearings"))
    _write_csv(out / f"{NAME}-runs.csv", RUN_COLUMNS, rows("runs"))
    if plot:
        _plot(by, summary, out / f"{NAME}.png")
    from twin.cli.common import write_json_atomic

    write_json_atomic(out / f"{NAME}.json", summary)
    return summary


def report(summary: dict) -> str:
    lines = [f"consistency: {summary['scenario']}, {len(summary['seeds'])} seeds per estimator "
             f"(NEES against chi-square(2): 5 % above 5.99, 0.1 % above 13.8)",
             f"{'estimator':9} {'fixes':>5} {'loc %':>6} {'>5.99':>7} {'>13.8':>7} {'NEES med':>8} {'err med':>7} "
             f"{'err>3s':>7} {'fail %':>6} {'wrong½':>7} {'@fix':>7} {'within':>7}"]
    for name, s in summary["estimators"].items():
        n, b = s["nees"], s["bearings"]
        med = "-" if n["median"] is None else f"{n['median']:.2f}"
        err = "-" if s["error_m"]["median"] is None else f"{s['error_m']['median']:.1f} m"
        lines.append(f"{name:9} {s['localized']:5d} {_pct(s['localized_fraction']):>6} {_pct(n['over_5_99']):>7} "
                     f"{_pct(n['over_13_8']):>7} {med:>8} {err:>7} {_pct(s['error_over_sigma']['over_3']):>7} "
                     f"{_pct(b['failure_rate']):>6} {_pct(b['wrong_half_rate']):>7} "
                     f"{_pct(b['wrong_half_at_fix_rate']):>7} "
                     f"{_pct(s['bounds']['within_fraction']):>7}")
        if s["runs_failed"]:
            lines.append(f"  {len(s['runs_failed'])} run(s) failed, first: {s['runs_failed'][0]['error']}")
    return "\n".join(lines)

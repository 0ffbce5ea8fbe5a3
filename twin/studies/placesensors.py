"""Study ``placesensors``: PlaceSensors' guarantee and GatherData's tour (thesis 9.3,
Figures 9.3b and 9.4; Lemma 9.1, Lemma 9.2, Theorem 9.1).

For sigma in {pi/36, pi/18, pi/12, pi/9} and U* in {4, 8, 16, 32, 64, 128} m^2: the
three sensors of one covering point x (on the circle of radius R' about x, 120 deg
apart, Algorithm 9.1) each take one bearing with Gaussian noise of sigma (unambiguous,
as in 9.3) of a target uniform in the disc D(x, 2R). Three answers per trial:

* ``thesis``, what section 9.3 computes: "an iterative batch estimator ... the maximum
  likelihood estimate", its covariance P (Eq 3.14, at the estimate) and the area
  ``pi sqrt(det P)``: ``twin.estimation.solve_batch`` (Eq 3.13-3.14; the global maximum
  of the likelihood, which with three bearings can be the singular peak on a sensor
  near the target, status ``at_sensor``, or far out along nearly parallel lines).
* ``posterior``: the exact posterior of the three bearings under the trial's own prior,
  the target uniform in D(x, 2R) (``twin.estimation.grid_posterior`` with that disc as
  support, the estimator the twin reports elsewhere): its mean, covariance and area.
* ``at_target``: Eq 9.4 ``U_sigma(S, w)`` (the best pair) at the true target, Lemma
  9.1's measure, and ``pi / sqrt(det F)`` of all three bearings' information at the
  target (the Cramer-Rao bound's area).

Per configuration (JSON ``configs``): the thesis' ``mean_area`` (converged fixes; an
``at_sensor`` fix has no meaningful covariance; ``mean_area_all`` includes them),
``mean_error_m``, ``fraction_above_5_5U`` (areas above 5.5 U*, all trials; the thesis
saw 4 in 1000 at U* = 32, sigma = pi/12), ``nees_over_5_99`` (how often the truth lies
outside the 95 % ellipse it claims); the same under ``posterior``; ``eq_9_4_max_m2``
and ``at_target``; and the tour: PlaceSensors over a square of side 10 R (about 40
covering points) and the LKH tour from a corner (``twin.gather``), its length over the
Lemma 9.2 bound for the covering discs. Since OPT is at least that bound, the ratio is
an upper estimate of SOL / OPT, which Theorem 9.1 bounds by 28.9.

One random stream per configuration (``twin.rng``): results do not depend on workers.
Outputs in ``out_dir``: ``placesensors.csv`` (one row per trial), ``.png`` (Figure 9.4a
and b, the Figure 9.3b histogram, the tour ratios) and ``.json``.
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

NAME = "placesensors"
DEFAULT_TRIALS = 200  # per configuration; the thesis' 1000 with --trials 1000
SIGMAS_RAD = (math.pi / 36, math.pi / 18, math.pi / 12, math.pi / 9)
U_STARS_M2 = (4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
TOUR_SQUARE_R = 10.0  # the tour instance: a square of this many R a side
COLUMNS = ["sigma_deg", "u_star_m2", "trial", "target_x_m", "target_y_m", "estimate_x_m", "estimate_y_m",
           "status", "area_m2", "error_m", "nees", "above_5_5U", "posterior_x_m", "posterior_y_m",
           "posterior_area_m2", "posterior_error_m", "posterior_nees", "u_eq_9_4_m2", "crlb_area_m2"]
NEES_95 = 5.991  # chi-square(2) 95 % quantile


def _tour_ratio(u_star: float, sigma: float) -> dict:
    import shapely

    from ..gather.placement import place_sensors
    from ..gather.tour import plan_tour, tsp_lower_bound_m
    from ..gather.uncertainty import covering_radius_m

    side = TOUR_SQUARE_R * covering_radius_m(u_star, sigma)
    pl = place_sensors(shapely.box(0.0, 0.0, side, side), u_star, sigma)
    tour = plan_tour((0.0, 0.0), pl.locations_xy_m)
    lb = tsp_lower_bound_m(len(pl.covering_xy_m), pl.disjoint_radius_m)
    return {"covering_points": len(pl.covering_xy_m), "locations": len(pl.locations_xy_m),
            "tour_length_m": tour.length_m, "lemma_9_2_lower_bound_m": lb,
            "tour_over_lower_bound": tour.length_m / lb if lb > 0 else None,
            "region_u_max_m2": pl.u_max_m2}


def _area(P) -> float:
    """``pi sqrt(det P)`` (m^2) of a 2x2 covariance (thesis 9.3)."""
    return math.pi * math.sqrt(max(P[0, 0] * P[1, 1] - P[0, 1] ** 2, 0.0))


def _nees(e, P) -> float:
    det = P[0, 0] * P[1, 1] - P[0, 1] ** 2
    if not det > 0.0:
        return math.inf
    return float((P[1, 1] * e[0] ** 2 - 2.0 * P[0, 1] * e[0] * e[1] + P[0, 0] * e[1] ** 2) / det)


def _measures(area, err, nees, u_star) -> dict:
    above = area > 5.5 * u_star
    return {"mean_area": float(area.mean()), "median_area": float(np.median(area)),
            "mean_error_m": float(err.mean()), "median_error_m": float(np.median(err)),
            "fraction_above_5_5U": float(np.mean(above)), "above_5_5U": int(np.sum(above)),
            "nees_over_5_99": float(np.mean(nees > NEES_95))}


def _run_config(args) -> tuple[list[dict], dict]:
    (sigma, u_star), trials, seed = args
    from ..estimation import grid_posterior, solve_batch
    from ..gather.uncertainty import covering_radius_m, set_uncertainty

    R = covering_radius_m(u_star, sigma)
    Rp = 2.0 * R / 4.0 ** (1.0 / 3.0)
    ang = np.arange(3) * 2.0 * math.pi / 3.0
    sensors = Rp * np.column_stack([np.cos(ang), np.sin(ang)])
    rng = stream(seed, NAME, round(math.degrees(sigma), 6), u_star)
    r = 2.0 * R * np.sqrt(rng.uniform(size=trials))
    th = rng.uniform(0.0, 2.0 * math.pi, size=trials)
    targets = np.column_stack([r * np.cos(th), r * np.sin(th)])
    noise = rng.normal(0.0, sigma, size=(trials, 3))
    u_true = set_uncertainty(sensors, targets, sigma)
    r_disc2 = (2.0 * R) ** 2

    def disc(X, Y):  # the targets' distribution D(x, 2R): the prior
        return X * X + Y * Y <= r_disc2

    disc_bounds = (-2.0 * R, -2.0 * R, 2.0 * R, 2.0 * R)
    rows = []
    for i, w in enumerate(targets):
        d = w - sensors
        z = np.arctan2(d[:, 1], d[:, 0]) + noise[i]
        res = solve_batch(z, sensors, sigma)
        post = grid_posterior(z, sensors, sigma, ambiguous=False, support=disc, support_bounds=disc_bounds)
        r2 = np.einsum("ij,ij->i", d, d)
        H = np.column_stack([-d[:, 1], d[:, 0]]) / r2[:, None]
        crlb_area = math.pi * sigma**2 / math.sqrt(max(np.linalg.det(H.T @ H), 1e-300))
        e, ep = res.estimate_xy_m - w, post.mean_xy_m - w
        area = _area(res.cov_m2)
        rows.append({"sigma_deg": math.degrees(sigma), "u_star_m2": u_star, "trial": i,
                     "target_x_m": float(w[0]), "target_y_m": float(w[1]),
                     "estimate_x_m": float(res.estimate_xy_m[0]), "estimate_y_m": float(res.estimate_xy_m[1]),
                     "status": res.status, "area_m2": area, "error_m": float(np.hypot(*e)),
                     "nees": _nees(e, res.cov_m2), "above_5_5U": bool(area > 5.5 * u_star),
                     "posterior_x_m": float(post.mean_xy_m[0]), "posterior_y_m": float(post.mean_xy_m[1]),
                     "posterior_area_m2": _area(post.cov_m2), "posterior_error_m": float(np.hypot(*ep)),
                     "posterior_nees": _nees(ep, post.cov_m2), "u_eq_9_4_m2": float(u_true[i]),
                     "crlb_area_m2": crlb_area})

    def col(k):
        return np.array([r[k] for r in rows], dtype=float)

    area = col("area_m2")
    conv = np.array([r["status"] == "converged" for r in rows])
    crlb = col("crlb_area_m2")
    thesis = _measures(area, col("error_m"), col("nees"), u_star)
    summary = {"sigma_rad": sigma, "sigma_deg": math.degrees(sigma), "u_star_m2": u_star, "R_m": R,
               "R_prime_m": Rp, "trials": trials,
               **thesis,
               "mean_area": float(area[conv].mean()) if conv.any() else None,  # converged fixes
               "mean_area_all": thesis["mean_area"],
               "converged": int(conv.sum()),
               "at_sensor": int(sum(r["status"] == "at_sensor" for r in rows)),
               "above_5_5U_converged": int(np.sum((area > 5.5 * u_star) & conv)),
               "posterior": _measures(col("posterior_area_m2"), col("posterior_error_m"), col("posterior_nees"), u_star),
               "at_target": {"eq_9_4_max_m2": float(u_true.max()),
                             "eq_9_4_fraction_above_5_5U": float(np.mean(u_true > 5.5 * u_star)),
                             "crlb_mean_area": float(crlb.mean()), "crlb_max_m2": float(crlb.max()),
                             "crlb_fraction_above_5_5U": float(np.mean(crlb > 5.5 * u_star))},
               "eq_9_4_max_m2": float(u_true.max()), "eq_9_4_within_5_5U": bool(u_true.max() < 5.5 * u_star),
               **_tour_ratio(u_star, sigma)}
    return rows, summary


def run(trials: int = DEFAULT_TRIALS, out_dir: str | os.PathLike = "out", seed: int = 0, workers: int | None = None,
        plot: bool = True) -> dict:
    """The study; writes CSV, PNG and JSON into ``out_dir``; returns the summary."""
    if trials < 1:
        raise ValueError("trials must be >= 1")
    t0 = time.perf_counter()
    workers = min(2, os.cpu_count() or 1) if workers is None else workers
    jobs = [((s, u), trials, seed) for s in SIGMAS_RAD for u in U_STARS_M2]
    parts = map_jobs(_run_config, jobs, workers)
    rows = [r for p, _ in parts for r in p]
    configs = [c for _, c in parts]
    ratios = [c["tour_over_lower_bound"] for c in configs if c["tour_over_lower_bound"] is not None]
    from ..gather.tour import THEOREM_9_1_FACTOR

    summary = {"study": NAME, "trials": trials, "seed": seed, "runs": len(rows),
               "sigmas_deg": [math.degrees(s) for s in SIGMAS_RAD], "u_stars_m2": list(U_STARS_M2),
               "configs": configs,
               "tour_over_lower_bound": {"max": max(ratios), "mean": float(np.mean(ratios)),
                                         "theorem_9_1_factor": THEOREM_9_1_FACTOR,
                                         "note": "tour length / Lemma 9.2 bound >= SOL / OPT: at most 28.9 "
                                                 "confirms Theorem 9.1 on the instance"},
               "above_5_5U_total": int(sum(c["above_5_5U"] for c in configs)),
               "posterior_above_5_5U_total": int(sum(c["posterior"]["above_5_5U"] for c in configs)),
               "measures": {
                   "thesis": "top-level mean_area, mean_error_m, fraction_above_5_5U, nees_over_5_99: what thesis 9.3 "
                             "computes, the iterative batch ML estimate of the three bearings and pi sqrt(det P) of "
                             "its Eq 3.14 covariance at the estimate (mean_area over converged fixes)",
                   "posterior": "the exact posterior of the three bearings under the targets' own prior (uniform in "
                                "D(x, 2R)), gridded: its mean as the estimate, pi sqrt(det) of its covariance",
                   "at_target": "Eq 9.4's best pair (Lemma 9.1) and the three bearings' Cramer-Rao area, both at "
                                "the true target"}}
    return write_outputs(out_dir, NAME, COLUMNS, rows, summary,
                         (lambda path: _plot(summary, rows, path)) if plot else None, t0, workers)


def _plot(summary: dict, rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cfg = summary["configs"]
    fig, ax = plt.subplots(1, 4, figsize=(22, 4.8))
    for u in summary["u_stars_m2"]:
        cs = [c for c in cfg if c["u_star_m2"] == u]
        xs = [c["sigma_deg"] for c in cs]
        line, = ax[0].plot(xs, [np.nan if c["mean_area"] is None else c["mean_area"] for c in cs], "o-",
                           label=f"U* = {u:g}")
        ax[0].plot(xs, [5.5 * u] * len(xs), ":", color=line.get_color())
        ax[0].plot(xs, [c["posterior"]["mean_area"] for c in cs], "s--", color=line.get_color())
        ax[1].plot(xs, [c["mean_error_m"] for c in cs], "o-", color=line.get_color(), label=f"U* = {u:g}")
        ax[1].plot(xs, [c["posterior"]["mean_error_m"] for c in cs], "s--", color=line.get_color())
    ax[0].set(title="Fig 9.4a: mean uncertainty area: batch ML at the estimate (o, converged),\n"
                    "exact posterior (s), 5.5 U* (dotted)", xlabel="sigma (deg)", ylabel="m^2", yscale="log")
    ax[1].set(title="Fig 9.4b: mean estimation error: batch ML (o), posterior mean (s)", xlabel="sigma (deg)",
              ylabel="m", yscale="log")
    ax[0].legend(fontsize=8)
    ax[1].legend(fontsize=8)
    sel = [r for r in rows if r["u_star_m2"] == 32.0 and abs(r["sigma_deg"] - 15.0) < 1e-9]
    if sel:
        a = np.asarray([r["area_m2"] for r in sel])
        b = np.asarray([r["posterior_area_m2"] for r in sel])
        over, over_b = int(np.sum(a > 5.5 * 32.0)), int(np.sum(b > 5.5 * 32.0))
        bins = np.linspace(0.0, 250.0, 51)
        ax[2].hist(np.minimum(a, 250.0), bins=bins, alpha=0.6, label=f"batch ML: {over} above")
        ax[2].hist(np.minimum(b, 250.0), bins=bins, alpha=0.6, label=f"posterior: {over_b} above")
        ax[2].axvline(5.5 * 32.0, color="r", ls="--", label="5.5 U* = 176")
        ax[2].set(title=f"Fig 9.3b: U* = 32, sigma = 15 deg, {len(a)} trials",
                  xlabel="uncertainty area (m^2, clipped at 250)", ylabel="trials")
        ax[2].legend()
    ratios = [c["tour_over_lower_bound"] for c in cfg]
    ax[3].bar(range(len(cfg)), ratios)
    ax[3].axhline(summary["tour_over_lower_bound"]["theorem_9_1_factor"], color="r", ls="--",
                  label="Theorem 9.1: 28.9")
    ax[3].set(title="tour / Lemma 9.2 bound (square of 10 R)", xlabel="configuration (sigma-major, U*)",
              ylabel="ratio")
    ax[3].legend()
    fig.suptitle(f"PlaceSensors and GatherData, {summary['trials']} trials per configuration")
    fig.subplots_adjust(left=0.04, right=0.99, wspace=0.25, top=0.82)  # tight_layout draws twice
    fig.savefig(path, dpi=80)
    plt.close(fig)


def report(summary: dict) -> str:
    """A few readable lines for the terminal."""
    s = summary
    lines = [f"placesensors study: {s['runs']} trials ({s['trials']} per configuration); areas above 5.5 U*: "
             f"{s['above_5_5U_total']} batch ML at the estimate (the thesis' measure), "
             f"{s['posterior_above_5_5U_total']} exact posterior (uniform disc prior)",
             f"{'':14} {'--- batch ML at the estimate (thesis 9.3) ---':^50} {'--- exact posterior ---':^33}",
             f"{'sigma':>7} {'U*':>6} {'mean area':>10} {'above':>7} {'at sensor':>10} {'error':>9} {'NEES>6':>7} "
             f"{'area':>7} {'above':>7} {'error':>8} {'NEES>6':>7} {'Eq 9.4 max':>11} {'tour/LB':>8}"]
    for c in s["configs"]:
        mean = "-" if c["mean_area"] is None else f"{c['mean_area']:.1f}"
        p = c["posterior"]
        lines.append(f"{c['sigma_deg']:>5.1f}deg {c['u_star_m2']:>6g} {mean:>10} {100 * c['fraction_above_5_5U']:>6.1f}% "
                     f"{100 * c['at_sensor'] / c['trials']:>9.1f}% {c['mean_error_m']:>7.2f} m "
                     f"{100 * c['nees_over_5_99']:>6.1f}% {p['mean_area']:>7.1f} {100 * p['fraction_above_5_5U']:>6.1f}% "
                     f"{p['mean_error_m']:>6.2f} m {100 * p['nees_over_5_99']:>6.1f}% "
                     f"{c['eq_9_4_max_m2']:>11.1f} {c['tour_over_lower_bound']:>8.2f}")
    t = s["tour_over_lower_bound"]
    lines.append(f"tour / Lemma 9.2 bound: max {t['max']:.2f}, mean {t['mean']:.2f} (an upper estimate of SOL / OPT; "
                 f"Theorem 9.1: at most {t['theorem_9_1_factor']:.1f})")
    if "wall_time_s" in s:
        lines.append(f"wall time {s['wall_time_s']:.1f} s ({s['workers']} worker(s))")
    return "\n".join(lines)

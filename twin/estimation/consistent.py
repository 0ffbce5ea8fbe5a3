"""A fix that is consistent with its own bearings: every mode of an ambiguous set, a
chi-square test of the residual, and outliers re-solved away (thesis 3.3, 5.1).

An ambiguous bearing {z, z + pi} constrains only the *line* through its sensor, so the
likelihood of a set of ambiguous bearings (times a prior) can have several modes: the
target on either side of a sensor, near different crossings of the lines.  Lemma 5.1
allows the wrong half with probability beta per bearing, so a controller must expect
it.  ``consistent_fix``:

1. finds the modes: batch MAP solves (``solve_batch``, with the sensor position error)
   started at the given points (previous fix, filter estimates), the prior mean and the
   lowest-cost pairwise crossings of the bearing lines; distinct converged solutions
   are the modes, weighted by their Laplace evidence exp(-J/2) sqrt(det P);
2. tests the best mode's cost J (bearings + prior) against chi-square with n degrees of
   freedom (n bearings plus the prior's 2, minus 2 estimated), and its largest
   studentized residual against the normal (Bonferroni over the n bearings): a fix
   failing either (p < ``alpha``) is not consistent with its bearings;
3. while it is not, and at least ``min_keep`` bearings would remain, removes the bearing
   whose removal lowers J most (its other half is always tried: the axial residual of
   an ambiguous bearing is that of its nearer half) and solves again, at most
   ``max_reject`` times.

``resolved`` is True when the best mode holds at least ``resolve_prob`` of the mass;
``mixture_mean_xy_m`` / ``mixture_cov_m2`` moment-match every mode (the prior to plan
the next measurement from while the halves are not resolved).  Units: m, m^2, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.special import chdtrc, erfc

from .batch import BatchProblem, BatchResult, Converged, per_bearing, solve_batch

#: Starts evaluated per solve at most (the lowest-cost distinct crossings).
MAX_STARTS = 6


@dataclass
class Mode:
    """One local maximum of the posterior: its batch result and normalized weight."""

    result: BatchResult
    weight: float


@dataclass
class ConsistentFix:
    """What ``consistent_fix`` concluded (see the module docstring)."""

    result: BatchResult  # the best mode, after removing the rejected bearings
    modes: list[Mode]
    kept: list[int]  # indices of the bearings in the fix
    rejected: list[int]  # indices removed as inconsistent, in order
    dof: int
    p_value: float  # of the best mode's cost under chi-square(dof)
    consistent: bool
    resolved: bool
    mixture_mean_xy_m: np.ndarray
    mixture_cov_m2: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """A usable, consistent, unambiguous fix."""
        return self.result.ok and self.consistent and self.resolved


def _line_crossings(z, S) -> np.ndarray:
    """All pairwise crossings of the bearing lines (either half), (k, 2) m."""
    n = len(z)
    out = []
    c, s = np.cos(z).tolist(), np.sin(z).tolist()  # Python floats: the same arithmetic, no numpy scalars
    sx, sy = S[:, 0].tolist(), S[:, 1].tolist()
    for i in range(n):
        for j in range(i + 1, n):
            cross = c[i] * s[j] - s[i] * c[j]
            if abs(cross) < 0.035:  # lines within 2 deg of parallel
                continue
            ex, ey = sx[j] - sx[i], sy[j] - sy[i]
            t = (ex * s[j] - ey * c[j]) / cross
            out.append((sx[i] + t * c[i], sy[i] + t * s[i]))
    return np.array(out).reshape(-1, 2)


_INFORMATION: dict[bytes, np.ndarray] = {}  # np.linalg.inv of the priors seen, by their bytes


def _information(prior_cov) -> np.ndarray:
    """np.linalg.inv(prior_cov) (read-only), kept for the next fix of the same prior: a
    controller asks for one after every bearing."""
    P = np.asarray(prior_cov, dtype=float)
    k = P.tobytes() + str(P.shape).encode()
    out = _INFORMATION.get(k)
    if out is None:
        out = np.linalg.inv(P)
        out.flags.writeable = False
        if len(_INFORMATION) >= 64:
            _INFORMATION.clear()
        _INFORMATION[k] = out
    return out


def _starts(z, S, sig, prior_mean, prior_cov, x0s, sep_m: float) -> list[np.ndarray]:
    """Given starts, the prior mean, and the lowest-prior-cost line crossings, at least
    ``sep_m`` apart."""
    pts = [np.asarray(p, dtype=float) for p in x0s if p is not None]
    if prior_mean is not None:
        pts.append(np.asarray(prior_mean, dtype=float))
    X = _line_crossings(z, S)
    if len(X):
        # rank the crossings by the (axial) residual cost plus the prior term
        d = z[None, :] - np.arctan2(X[:, 1:2] - S[None, :, 1], X[:, 0:1] - S[None, :, 0])
        r = 0.5 * ((2 * d + math.pi) % (2 * math.pi) - math.pi)
        J = np.sum((r / sig[None, :]) ** 2, axis=1)
        if prior_mean is not None:
            e = X - np.asarray(prior_mean)[None, :]
            J = J + np.einsum("ij,jk,ik->i", e, _information(prior_cov), e)
        for k in np.argsort(J, kind="stable"):
            pts.append(X[k])
            if len(pts) >= MAX_STARTS + len(x0s) + 1:
                break
    out: list[np.ndarray] = []
    kept: list[tuple[float, float]] = []  # the same points as floats (math.dist of arrays converts each time)
    for p in pts:
        q = (float(p[0]), float(p[1]))
        if all(math.dist(q, o) >= sep_m for o in kept):
            out.append(p)
            kept.append(q)
    return out


def _modes(z, S, sig, amb, prior_mean, prior_cov, x0s, sp, corr, common, sep_m) -> list[Mode]:
    problem = BatchProblem(z, S, sig, ambiguous=amb, prior_mean=prior_mean, prior_cov=prior_cov, position_sigma_m=sp)
    if problem.n == 0:  # no bearings: the prior (or nothing) is the one mode
        sols = [problem.solve(position_corr=corr, common_sigma_rad=common)]
    else:
        found: list[Converged] = []  # the distinct solutions; a BatchResult is built for these only
        for x0 in _starts(z, S, sig, prior_mean, prior_cov, x0s, sep_m):
            c = problem.converge(x0, start_at_x0=True)
            if c.rank < 2 or c.status not in ("converged", "max_iterations"):
                continue
            dup = False
            for k, q in enumerate(found):
                if math.hypot(c.xa - q.xa, c.xb - q.xb) < max(sep_m, 1e-6):
                    dup = True
                    if c.cost < q.cost:
                        found[k] = c
                    break
            if not dup:
                found.append(c)
        sols = [problem.result(c, position_corr=corr, common_sigma_rad=common) for c in found]
        if not sols:  # nothing converged: the plain multi-start solve, whatever its status
            sols = [problem.solve(position_corr=corr, common_sigma_rad=common)]
    if len(sols) == 1 and math.isfinite(sols[0].cost) and all(abs(v) < 1e100 for v in sols[0].cov_m2.flat):
        # one mode: its log weight below is finite (det |P| < 1e200), so its weight exp(0) / 1 is 1
        return [Mode(sols[0], 1.0)]
    logw = np.array([-0.5 * r.cost + 0.5 * math.log(max(np.linalg.det(r.cov_m2), 1e-300)) for r in sols])
    w = np.exp(logw - logw.max())
    w /= w.sum()
    order = np.argsort(-w, kind="stable")
    return [Mode(sols[k], float(w[k])) for k in order]


def studentized_residuals(res: BatchResult, sensors_xy_m) -> np.ndarray:
    """Residuals of a batch fix over their own standard deviation, sqrt(sigma_i^2 -
    H_i P H_i^T) (the fix absorbs part of each bearing's error), dimensionless."""
    S = np.asarray(sensors_xy_m, dtype=float).reshape(-1, 2)
    x = res.estimate_xy_m
    dx, dy = x[0] - S[:, 0], x[1] - S[:, 1]
    r2 = np.maximum(dx * dx + dy * dy, 1e-18)
    H = np.stack([-dy / r2, dx / r2], axis=1)
    var = res.sigma_used_rad**2 - np.einsum("ij,jk,ik->i", H, res.cov_m2, H)
    var = np.maximum(var, 0.05 * res.sigma_used_rad**2)  # high leverage: at most a 4.5x boost
    return res.residuals_rad / np.sqrt(var)


def consistent_fix(
    z_rad,
    sensors_xy_m,
    sigma_rad,
    *,
    prior_mean=None,
    prior_cov=None,
    ambiguous=True,
    position_sigma_m=0.0,
    times_s=None,
    position_tau_s: float | None = None,
    common_sigma_rad: float = 0.0,
    x0s=(),
    alpha: float = 0.01,
    resolve_prob: float = 0.99,
    max_reject: int = 2,
    min_keep: int = 3,
    sep_m: float = 1.0,
) -> ConsistentFix:
    """The fix of N bearings that is consistent with them (module docstring).

    ``times_s`` (N,) and ``position_tau_s`` give the sensor position errors the
    Gauss-Markov correlation exp(-|t_i - t_j| / tau) between bearings.  ``x0s``: extra
    start points (e.g. the previous fix).  Raises ValueError for malformed input."""
    z = np.asarray(z_rad, dtype=float).reshape(-1)
    S = np.asarray(sensors_xy_m, dtype=float).reshape(-1, 2)
    n = len(z)
    sig = per_bearing(sigma_rad, n, float).copy()
    amb = per_bearing(ambiguous, n, bool).copy()
    sp = per_bearing(position_sigma_m, n, float).copy()
    corr = None
    if times_s is not None and position_tau_s:
        t = np.asarray(times_s, dtype=float).reshape(-1)
        corr = np.exp(-np.abs(t[:, None] - t[None, :]) / float(position_tau_s))
    keep = list(range(n))
    rejected: list[int] = []
    notes: list[str] = []
    has_prior = prior_mean is not None

    def solve(idx):
        if len(idx) == n:  # all the bearings (the first solve): no copies of them
            return _modes(z, S, sig, amb, prior_mean, prior_cov, x0s, sp, corr, common_sigma_rad, sep_m)
        ix = np.array(idx, dtype=int)
        c = None if corr is None else corr[np.ix_(ix, ix)]
        return _modes(z[ix], S[ix], sig[ix], amb[ix], prior_mean, prior_cov, x0s, sp[ix], c, common_sigma_rad,
                      sep_m)

    def dof_of(k: int) -> int:
        return k + (2 if has_prior else 0) - 2

    def p_of(res: BatchResult, idx) -> float:
        """p-value of the fix: the smaller of the chi-square test of its cost and the
        Bonferroni-corrected test of its largest studentized residual."""
        d = dof_of(len(idx))
        if d <= 0:
            return 1.0
        p_cost = float(chdtrc(d, res.cost))
        t = studentized_residuals(res, S if len(idx) == n else S[np.array(idx, dtype=int)])
        if t.size == 0:
            return p_cost
        p_max = min(1.0, len(t) * float(erfc(np.max(np.abs(t)) / math.sqrt(2.0))))
        return min(p_cost, p_max)

    modes = solve(keep)
    p = p_of(modes[0].result, keep)
    while p < alpha and len(rejected) < max_reject and len(keep) > min_keep:
        best = None
        x_best = modes[0].result.estimate_xy_m
        for i in keep:  # leave-one-out from the best mode (one solve each) ...
            sub = [k for k in keep if k != i]
            ix = np.array(sub, dtype=int)
            r = solve_batch(z[ix], S[ix], sig[ix], ambiguous=amb[ix], x0=x_best, start_at_x0=True,
                            prior_mean=prior_mean, prior_cov=prior_cov, position_sigma_m=sp[ix])
            if best is None or r.cost < best[1]:
                best = (i, r.cost, sub)
        i, _, sub = best
        m = solve(sub)  # ... then every mode of the best subset
        p_new = p_of(m[0].result, sub)
        if p_new <= p:  # removing no single bearing helps: keep them all, say so
            break
        notes.append(f"bearing {i} rejected: residual cost {modes[0].result.cost:.1f} on {dof_of(len(keep))} dof "
                     f"(p = {p:.2g}) -> {m[0].result.cost:.1f} on {dof_of(len(sub))} dof without it")
        rejected.append(i)
        keep, modes, p = sub, m, p_new
    best = modes[0]
    W = np.array([md.weight for md in modes])
    M = np.array([md.result.estimate_xy_m for md in modes])
    mean = W @ M
    cov = sum(md.weight * (md.result.cov_m2 + np.outer(mu - mean, mu - mean)) for md, mu in zip(modes, M))
    return ConsistentFix(best.result, modes, keep, rejected, dof_of(len(keep)), p, p >= alpha,
                         best.weight >= resolve_prob, mean, 0.5 * (cov + cov.T), notes)

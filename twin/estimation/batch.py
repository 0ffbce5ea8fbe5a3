"""Batch maximum-likelihood bearing-only estimator (thesis Eq 3.3, 3.13-3.14).

The whole measurement set is kept; the estimate maximizes the Gaussian likelihood of
all bearings, i.e. minimizes the weighted sum of squared wrapped residuals

    J(x) = sum_i (wrap(z_i - h(s_i, x)) / sigma_i)^2  [+ (x - m0)^T P0^-1 (x - m0)]

(the bracket only with a prior, which turns the MLE into the MAP estimate).  The solver
is the Gauss-Newton iteration of Eq 3.13 with Levenberg-Marquardt step control (a step
is only taken if it lowers J), re-linearizing every H_i at each iterate.  The
covariance is the inverse of the information of Eq 3.14 at the solution.  Where the
exact Hessian (information minus the second-order residual term) is positive definite
the step uses it (a Newton step), which converges in a few iterations even with
sigma = 15 deg residuals where plain Gauss-Newton zig-zags slowly; the information
itself (Eq 3.14) is what the covariance is made of.  An
ambiguous bearing {z, z + pi} contributes the residual of its nearer half
(``axial_diff``), i.e. the max-mixture likelihood.

Without a prior or start point the solver starts from the best (lowest J) of: the
pseudo-linear least-squares point of all bearing lines, and the coordinate-wise median
of pairwise ray intersections that lie in front of both sensors.

Degenerate geometry (no bearing, one bearing, all sensors collinear with the target,
all bearings taken from one spot) gives rank-deficient information.  The result then
has ``status == "degenerate"`` (``"no_measurements"`` for none), ``ok == False``,
``rank < 2``, a finite estimate (on the common bearing line, its position along the
line arbitrary: by default one sensor-spread, at least 1 m, beyond the farthest sensor
along the mean bearing), and a finite covariance with variance ``UNOBSERVED_VAR_M2``
along the unobservable direction.  Bearings whose likelihood only grows towards
infinity (parallel rays from distinct sensors, diverging rays) stop as ``"diverged"``
with the last finite iterate.  No NaN, no exception escapes for any geometry.  The
solve cost is linear in the number of bearings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .base import (
    DEFAULT_SIGMA_RAD,
    UNOBSERVED_VAR_M2,
    UpdateResult,
    check_prior,
    make_bearing,
)
from .measurement import MIN_RANGE2_M2, TWO_PI, Bearing

STATUS_CONVERGED = "converged"
STATUS_MAX_ITER = "max_iterations"
STATUS_DEGENERATE = "degenerate"
STATUS_DIVERGED = "diverged"
STATUS_NO_MEASUREMENTS = "no_measurements"
STATUS_AT_SENSOR = "at_sensor"

#: A solution closer to a sensor than this fraction of the median sensor range is
#: reported as ``at_sensor``: the likelihood has its singular peak on that sensor.
AT_SENSOR_RTOL = 1e-3

#: Maximum number of bearing pairs intersected for the start point (keeps it O(N)).
MAX_START_PAIRS = 64
#: Pairs of rays closer to parallel than this (|sin| of the angle between) are skipped.
MIN_SIN_INTERSECT = math.sin(math.radians(2.0))


@dataclass
class BatchResult:
    """Result of ``solve_batch``.

    ``estimate_xy_m`` (2,) m and ``cov_m2`` (2, 2) m^2 are always finite.
    ``information`` is the Fisher information at the estimate (Eq 3.14, plus the
    prior's), 1/m^2.  ``status`` is one of converged, max_iterations, degenerate,
    diverged, at_sensor, no_measurements; ``ok`` is True only for a converged,
    full-rank fix.  ``at_sensor``: the iteration ran onto a sensor's own position,
    the singular point of the bearing likelihood (rare, few noisy bearings).
    ``cost`` is J at the estimate (chi-square with n - 2 degrees of freedom when the
    model holds, n with a prior); ``residuals_rad`` the wrapped residuals
    z_i - h(s_i, x_hat); ``sigma_used_rad`` each bearing's standard deviation as the
    solve weighted it (with the sensor position error at the solution's range);
    ``min_range_m`` the distance from the estimate to the nearest sensor.
    """

    estimate_xy_m: np.ndarray
    cov_m2: np.ndarray
    information: np.ndarray
    status: str
    rank: int
    iterations: int
    cost: float
    n: int
    message: str
    residuals_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma_used_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    min_range_m: float = math.inf

    @property
    def ok(self) -> bool:
        return self.status == STATUS_CONVERGED and self.rank == 2


def _sym_eig(a: float, b: float, c: float) -> tuple[float, float, float, float]:
    """Eigen-decomposition of [[a, b], [b, c]]: (lam_max, lam_min, vx, vy) with (vx, vy)
    the unit eigenvector of lam_max."""
    half_tr = 0.5 * (a + c)
    d = math.hypot(0.5 * (a - c), b)
    theta = 0.5 * math.atan2(2.0 * b, a - c)
    return half_tr + d, half_tr - d, math.cos(theta), math.sin(theta)


def information_rank(info: np.ndarray, rank_rtol: float = 1e-9) -> int:
    """Numerical rank (0, 1, 2) of a 2x2 symmetric PSD information matrix: eigenvalues
    at or below ``rank_rtol`` times the largest count as zero."""
    return _rank(float(info[0, 0]), float(info[0, 1]), float(info[1, 1]), rank_rtol)


def covariance_from_information(info: np.ndarray, rank_rtol: float = 1e-9) -> np.ndarray:
    """Covariance = information^-1 (Eq 3.14, 3.17); on rank deficiency the pseudo-inverse
    plus ``UNOBSERVED_VAR_M2`` along the null direction (finite, never NaN)."""
    return _rank_and_covariance(float(info[0, 0]), float(info[0, 1]), float(info[1, 1]), rank_rtol)[1]


def _rank(a: float, b: float, c: float, rank_rtol: float) -> int:
    """``information_rank`` of [[a, b], [b, c]] (the eigenvalues of ``_sym_eig``)."""
    half_tr = 0.5 * (a + c)
    d = math.hypot(0.5 * (a - c), b)
    lmax = half_tr + d
    if not lmax > 0.0:
        return 0
    return 2 if half_tr - d > rank_rtol * lmax else 1


def _rank_and_covariance(a: float, b: float, c: float, rank_rtol: float) -> tuple[int, np.ndarray]:
    """``information_rank`` and ``covariance_from_information`` of [[a, b], [b, c]]."""
    rank = _rank(a, b, c, rank_rtol)
    if rank == 0:
        return 0, UNOBSERVED_VAR_M2 * np.eye(2)
    if rank == 2:
        det = a * c - b * b
        return 2, np.array([[c / det, -b / det], [-b / det, a / det]])
    lmax, _, vx, vy = _sym_eig(a, b, c)
    v1 = np.array([vx, vy])
    v2 = np.array([-vy, vx])
    return 1, np.outer(v1, v1) / lmax + UNOBSERVED_VAR_M2 * np.outer(v2, v2)


class _Problem:
    """Vectorized residuals, cost, information and gradient for one measurement set."""

    def __init__(self, z, sx, sy, w, amb, prior):
        self.z, self.sx, self.sy, self.w, self.amb = z, sx, sy, w, amb
        self.any_amb = bool(amb.any())
        self.all_amb = bool(amb.all())
        self.prior = prior
        if prior is not None:
            m0, P0 = prior
            a, b, c = float(P0[0, 0]), float(P0[0, 1]), float(P0[1, 1])
            det = a * c - b ** 2
            self.m0 = (float(m0[0]), float(m0[1]))
            self.L = (c / det, -b / det, a / det)  # Python floats: numpy scalars would make every iterate one

    def with_weights(self, w) -> "_Problem":
        """This problem under the weights ``w`` (N,)."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.w = w
        return new

    def residuals(self, x0: float, x1: float) -> np.ndarray:
        d = self.z - np.arctan2(x1 - self.sy, x0 - self.sx)
        if self.all_amb:
            d2 = 2.0 * d
            return 0.5 * (d2 - TWO_PI * np.floor((d2 + math.pi) / TWO_PI))
        r = d - TWO_PI * np.floor((d + math.pi) / TWO_PI)
        if self.any_amb:
            r2 = 2.0 * r
            ra = 0.5 * (r2 - TWO_PI * np.floor((r2 + math.pi) / TWO_PI))
            r = np.where(self.amb, ra, r)
        return r

    def cost(self, x0: float, x1: float) -> float:
        r = self.residuals(x0, x1)
        J = float(np.dot(self.w, r * r))
        if self.prior is not None:
            J += self._prior_cost(x0, x1)
        return J

    def _prior_cost(self, x0: float, x1: float) -> float:
        """The prior's term of the cost, (x - m0)' P0^-1 (x - m0)."""
        e0, e1 = x0 - self.m0[0], x1 - self.m0[1]
        l00, l01, l11 = self.L
        return l00 * e0 * e0 + 2.0 * l01 * e0 * e1 + l11 * e1 * e1

    def _with_prior(self, x0: float, x1: float, J, F00, F01, F11, g0, g1):
        """The prior's terms added to the cost, information and gradient."""
        e0, e1 = x0 - self.m0[0], x1 - self.m0[1]
        l00, l01, l11 = self.L
        return (J + self._prior_cost(x0, x1), F00 + l00, F01 + l01, F11 + l11,
                g0 - (l00 * e0 + l01 * e1), g1 - (l01 * e0 + l11 * e1))

    def information(self, x0: float, x1: float):
        """(J, F00, F01, F11) at x: ``linearize``'s cost and information."""
        return self.linearize(x0, x1)[:4]

    def linearize(self, x0: float, x1: float):
        """(J, F00, F01, F11, g0, g1, T00, T01) at x: cost, information (Eq 3.14
        [+ prior]), the Gauss-Newton right-hand side of Eq 3.13, and the second-order
        residual term T = sum w r d2h/dx2 (T11 = -T00) of the exact Hessian F - T."""
        dx = x0 - self.sx
        dy = x1 - self.sy
        r2 = np.maximum(dx * dx + dy * dy, MIN_RANGE2_M2)
        res = self.residuals(x0, x1)
        w = self.w
        h0 = -dy / r2
        h1 = dx / r2
        wh0 = w * h0
        wh1 = w * h1
        F00 = float(np.dot(wh0, h0))
        F01 = float(np.dot(wh0, h1))
        F11 = float(np.dot(wh1, h1))
        g0 = float(np.dot(wh0, res))
        g1 = float(np.dot(wh1, res))
        J = float(np.dot(w, res * res))
        # d2h/dx0^2 = -2 h0 h1 = -d2h/dx1^2,  d2h/dx0dx1 = h0^2 - h1^2
        wr = w * res
        T00 = -2.0 * float(np.dot(wr, h0 * h1))
        T01 = float(np.dot(wr, h0 * h0 - h1 * h1))
        if self.prior is not None:
            return self._with_prior(x0, x1, J, F00, F01, F11, g0, g1) + (T00, T01)
        return J, F00, F01, F11, g0, g1, T00, T01


#: Up to this many bearings the solve runs in Python floats (``_FewProblem``): numpy's
#: per-call cost is most of the time of arrays this short (a beta-cautious fix holds 1-6).
FEW_BEARINGS = 12


class _FewProblem(_Problem):
    """``_Problem`` for a few bearings, in Python floats: the same residuals, cost,
    information and gradient (summed in order, so they may differ from numpy's dot
    products in the last bit)."""

    def __init__(self, z, sx, sy, w, amb, prior):
        super().__init__(z, sx, sy, w, amb, prior)
        self._lists = (z.tolist(), sx.tolist(), sy.tolist(), amb.tolist())
        self._rows = list(zip(*self._lists[:3], w.tolist(), self._lists[3]))

    def with_weights(self, w) -> "_FewProblem":
        """This problem under the weights ``w`` (a list of N floats, or an array)."""
        new = super().with_weights(w)
        z, sx, sy, a = self._lists
        new._rows = list(zip(z, sx, sy, w if type(w) is list else w.tolist(), a))
        return new

    def _residual(self, z: float, a: bool, dy: float, dx: float) -> float:
        d = z - math.atan2(dy, dx)
        if not self.all_amb:
            d = d - TWO_PI * math.floor((d + math.pi) / TWO_PI)
            if not a:
                return d
        d2 = 2.0 * d
        return 0.5 * (d2 - TWO_PI * math.floor((d2 + math.pi) / TWO_PI))

    def residuals(self, x0: float, x1: float) -> np.ndarray:
        res = self._residual
        return np.array([res(z, a, x1 - sy, x0 - sx) for z, sx, sy, _, a in self._rows])

    def cost(self, x0: float, x1: float) -> float:
        J = 0.0
        wrap_all = not self.all_amb
        pi, floor, atan2 = math.pi, math.floor, math.atan2
        for z, sx, sy, w, a in self._rows:
            r = z - atan2(x1 - sy, x0 - sx)  # the residual, as _residual (the wraps as in linearize)
            if wrap_all and not -3.0 < r < 3.0:
                r = r - TWO_PI * floor((r + pi) / TWO_PI)
            if a and not -1.5 < r < 1.5:
                r = 2.0 * r
                r = 0.5 * (r - TWO_PI * floor((r + pi) / TWO_PI))
            J += w * (r * r)
        if self.prior is not None:
            J += self._prior_cost(x0, x1)
        return J

    def linearize(self, x0: float, x1: float):
        J = F00 = F01 = F11 = g0 = g1 = T00 = T01 = 0.0
        wrap_all = not self.all_amb
        pi, floor, atan2, tau, r2_min = math.pi, math.floor, math.atan2, TWO_PI, MIN_RANGE2_M2
        for z, sx, sy, w, a in self._rows:
            dx = x0 - sx
            dy = x1 - sy
            r2 = dx * dx + dy * dy
            if r2 < r2_min:
                r2 = r2_min
            r = z - atan2(dy, dx)  # the residual, as _residual
            # each wrap leaves r as it is where it is well inside (-pi, pi) (doubled, for the
            # axial one): floor((r + pi) / tau) is 0 there, r - tau * 0 is r and 0.5 * (2 r) is r
            if wrap_all and not -3.0 < r < 3.0:
                r = r - tau * floor((r + pi) / tau)
            if a and not -1.5 < r < 1.5:
                r = 2.0 * r
                r = 0.5 * (r - tau * floor((r + pi) / tau))
            h0 = -dy / r2
            h1 = dx / r2
            wh0 = w * h0
            wh1 = w * h1
            F00 += wh0 * h0
            F01 += wh0 * h1
            F11 += wh1 * h1
            g0 += wh0 * r
            g1 += wh1 * r
            J += w * (r * r)
            wr = w * r
            T00 += wr * (h0 * h1)
            T01 += wr * (h0 * h0 - h1 * h1)
        if self.prior is None:
            return J, F00, F01, F11, g0, g1, -2.0 * T00, T01
        # the prior's terms (``_with_prior``, written out)
        m0, m1 = self.m0
        l00, l01, l11 = self.L
        e0 = x0 - m0
        e1 = x1 - m1
        return (J + (l00 * e0 * e0 + 2.0 * l01 * e0 * e1 + l11 * e1 * e1), F00 + l00, F01 + l01, F11 + l11,
                g0 - (l00 * e0 + l01 * e1), g1 - (l01 * e0 + l11 * e1), -2.0 * T00, T01)


def _start_candidates(z, sx, sy, w, amb) -> list[tuple[float, float]]:
    """Start points without a prior: pseudo-linear LS point of the bearing lines and
    the median of forward pairwise ray intersections (at most MAX_START_PAIRS pairs)."""
    out: list[tuple[float, float]] = []
    n = z.size
    c = np.cos(z)
    s = np.sin(z)
    # Pseudo-linear estimator: the line through s_i along z_i is n_i . x = n_i . s_i
    # with normal n_i = (sin z_i, -cos z_i).  Weighted least squares, closed form 2x2.
    rhs = s * sx - c * sy
    A00 = float(np.dot(w, s * s))
    A01 = float(-np.dot(w, s * c))
    A11 = float(np.dot(w, c * c))
    b0 = float(np.dot(w, s * rhs))
    b1 = float(-np.dot(w, c * rhs))
    det = A00 * A11 - A01 * A01
    if det > 1e-9 * (A00 + A11) ** 2:
        out.append(((A11 * b0 - A01 * b1) / det, (A00 * b1 - A01 * b0) / det))
    if n >= 2:
        # pair each bearing with the one half-way round in (axial) angle order, so the
        # pairs cross at large angles; subsample evenly to keep it O(N)
        axial = np.mod(z, math.pi)
        order = np.argsort(axial, kind="stable")
        half = max(1, n // 2)
        idx = np.arange(n)
        if n > MAX_START_PAIRS:
            idx = np.linspace(0, n - 1, MAX_START_PAIRS).astype(int)
        i = order[idx]
        j = order[(idx + half) % n]
        keep = i != j
        i, j = i[keep], j[keep]
        cross = c[i] * s[j] - s[i] * c[j]
        good = np.abs(cross) > MIN_SIN_INTERSECT
        i, j, cross = i[good], j[good], cross[good]
        if i.size:
            ex = sx[j] - sx[i]
            ey = sy[j] - sy[i]
            ti = (ex * s[j] - ey * c[j]) / cross
            tj = (ex * s[i] - ey * c[i]) / cross
            fwd = ((ti > 0.0) & (tj > 0.0)) | amb[i] | amb[j]
            if np.any(fwd):
                px = sx[i][fwd] + ti[fwd] * c[i][fwd]
                py = sy[i][fwd] + ti[fwd] * s[i][fwd]
                out.append((float(np.median(px)), float(np.median(py))))
    return out


def _degenerate_start(z, sx, sy, amb) -> tuple[float, float]:
    """A finite start when no two bearing lines cross: a point on the mean bearing ray
    beyond the farthest sensor (by the sensors' spread, at least 1 m)."""
    cx, cy = float(np.mean(sx)), float(np.mean(sy))
    spread = max(float(np.max(np.hypot(sx - cx, sy - cy))), 1.0)
    if bool(amb.all()):
        ang = 0.5 * math.atan2(float(np.sum(np.sin(2 * z))), float(np.sum(np.cos(2 * z))))
        R = math.hypot(float(np.mean(np.sin(2 * z))), float(np.mean(np.cos(2 * z))))
    else:
        ang = math.atan2(float(np.sum(np.sin(z))), float(np.sum(np.cos(z))))
        R = math.hypot(float(np.mean(np.sin(z))), float(np.mean(np.cos(z))))
    if R < 1e-6:  # opposite bearings cancel: the sensors face each other
        return cx, cy
    dx, dy = math.cos(ang), math.sin(ang)
    far = float(np.max((sx - cx) * dx + (sy - cy) * dy))
    return cx + (far + spread) * dx, cy + (far + spread) * dy


def per_bearing(v, n: int, dtype) -> np.ndarray:
    """``v`` (a scalar or (n,)) as an (n,) array of ``dtype``; ValueError for another shape."""
    a = np.asarray(v, dtype=dtype)
    if a.shape == (n,):  # already one a bearing (broadcast_to costs 3 us)
        return a
    return np.full(n, a) if a.ndim == 0 else np.broadcast_to(a, (n,))


@dataclass(slots=True)
class Converged:
    """Where ``BatchProblem.converge`` stopped: the point (m), its cost J, status and rank, the
    information F (and the rank's tolerance), the weights and problem of the last pass, the iterations."""

    xa: float
    xb: float
    cost: float
    status: str
    rank: int
    F00: float
    F01: float
    F11: float
    rank_rtol: float
    w: object  # (N,) array, or a list of N floats for a few bearings
    prob: _Problem
    iterations: int
    max_iter: int


class BatchProblem:
    """The bearings and prior of ``solve_batch``, checked once, to solve from several
    starts (``solve``): ``consistent_fix`` follows each mode of an ambiguous set from
    its own start.  Arguments and errors as in ``solve_batch``."""

    def __init__(self, z_rad, sensors_xy_m, sigma_rad=DEFAULT_SIGMA_RAD, *, ambiguous=False, prior_mean=None,
                 prior_cov=None, position_sigma_m=0.0):
        z = np.asarray(z_rad, dtype=float).reshape(-1)
        S = np.asarray(sensors_xy_m, dtype=float)
        if z.size == 0 and S.size == 0:
            S = S.reshape(0, 2)
        if S.ndim != 2 or S.shape[1] != 2 or S.shape[0] != z.size:
            raise ValueError("sensors_xy_m must have shape (N, 2) matching z_rad (N,)")
        n = z.size
        sig = per_bearing(sigma_rad, n, float)
        amb = per_bearing(ambiguous, n, bool)
        if not (np.isfinite(z).all() and np.isfinite(S).all()):
            raise ValueError("bearings and sensor positions must be finite")
        if n and not ((sig > 0.0).all() and np.isfinite(sig).all()):
            raise ValueError("sigma_rad must be positive and finite")
        self.prior = check_prior(prior_mean, prior_cov)
        self.n, self.z, self.amb = n, z, amb
        if n == 0:
            return
        self.sx = np.ascontiguousarray(S[:, 0])
        self.sy = np.ascontiguousarray(S[:, 1])
        sp = per_bearing(position_sigma_m, n, float)
        if not ((sp >= 0.0).all() and np.isfinite(sp).all()):
            raise ValueError("position_sigma_m must be >= 0 and finite")
        self.var0 = sig * sig
        self.with_pos = bool((sp > 0.0).any())
        self.sp2 = sp * sp
        self.w0 = 1.0 / self.var0
        self.cx, self.cy = float(self.sx.mean()), float(self.sy.mean())
        self.spread = max(float(np.hypot(self.sx - self.cx, self.sy - self.cy).max()), 1.0)
        if self.prior is not None:  # the prior mean's distance from the sensors' centroid (``converge``'s range)
            self._prior_off = math.hypot(self.prior[0][0] - self.cx, self.prior[0][1] - self.cy)
        self._problem = (_FewProblem if n <= FEW_BEARINGS else _Problem)(z, self.sx, self.sy, self.w0, amb,
                                                                          self.prior)
        self._cands: list[tuple[float, float]] | None = None
        self._sandwich_terms = None  # diag(sigma^2), the prior's information, (corr, sp sp' corr)
        if n <= FEW_BEARINGS:
            self._sxy = list(zip(self.sx.tolist(), self.sy.tolist()))
            self._w0_list = self.w0.tolist()
            self._rows = list(zip(self.sx.tolist(), self.sy.tolist(), self.var0.tolist(), self.sp2.tolist()))

    def weights_at(self, xa: float, xb: float) -> np.ndarray:
        """1 / (sigma_i^2 + sigma_pos_i^2 / r_i^2), r_i the range from sensor i to (xa, xb)."""
        if not self.with_pos:
            return self.w0
        w = self._weights(xa, xb)
        return np.array(w) if type(w) is list else w

    def _weights(self, xa: float, xb: float):
        """``weights_at``; for a few bearings a list of floats (the same arithmetic)."""
        if self.n > FEW_BEARINGS:
            if not self.with_pos:
                return self.w0
            r2 = np.maximum((xa - self.sx) ** 2 + (xb - self.sy) ** 2, MIN_RANGE2_M2)
            return 1.0 / (self.var0 + self.sp2 / r2)
        if not self.with_pos:
            return self._w0_list
        out = []
        for sx, sy, v0, s2 in self._rows:
            dx, dy = xa - sx, xb - sy
            r2 = dx * dx + dy * dy
            out.append(1.0 / (v0 + s2 / (r2 if r2 >= MIN_RANGE2_M2 else MIN_RANGE2_M2)))
        return out

    def problem(self, w) -> _Problem:
        """Residuals, cost and linearization under the weights ``w``."""
        return self._problem.with_weights(w)

    def solve(self, x0=None, *, start_at_x0: bool = False, max_iter: int = 50, tol_sigma: float = 1e-6,
              rank_rtol: float = 1e-9, max_range_factor: float = 1e4, position_corr=None,
              common_sigma_rad: float = 0.0) -> BatchResult:
        """``solve_batch`` of these bearings from ``x0`` (see there)."""
        n, prior = self.n, self.prior
        if n == 0:
            if prior is not None:
                m0, P0 = prior
                info = np.linalg.inv(P0)
                return BatchResult(m0, P0, info, STATUS_CONVERGED, 2, 0, 0.0, 0,
                                   "no bearings: the prior is the estimate")
            return BatchResult(np.zeros(2), UNOBSERVED_VAR_M2 * np.eye(2), np.zeros((2, 2)),
                               STATUS_NO_MEASUREMENTS, 0, 0, 0.0, 0, "no bearings")
        return self.result(self.converge(x0, start_at_x0=start_at_x0, max_iter=max_iter, tol_sigma=tol_sigma,
                                         rank_rtol=rank_rtol, max_range_factor=max_range_factor),
                           position_corr=position_corr, common_sigma_rad=common_sigma_rad)

    def converge(self, x0=None, *, start_at_x0: bool = False, max_iter: int = 50, tol_sigma: float = 1e-6,
                 rank_rtol: float = 1e-9, max_range_factor: float = 1e4) -> "Converged":
        """The iteration of ``solve`` (N >= 1 bearings), stopped before its result is built: the
        point, cost, rank and status decide whether a start found a new mode (``consistent_fix``),
        ``result`` builds the ``BatchResult`` (the sandwich covariance, residuals) of those kept."""
        n, prior = self.n, self.prior
        z, amb, sx, sy = self.z, self.amb, self.sx, self.sy
        cx, cy, spread = self.cx, self.cy, self.spread
        max_range = max_range_factor * spread
        if prior is not None:
            max_range += self._prior_off
        weights = self._weights  # for a few bearings, lists of floats
        problem = self._problem.with_weights

        cands: list[tuple[float, float]] = []
        if x0 is not None:
            if type(x0) is np.ndarray and x0.shape == (2,) and x0.dtype == float:  # a start of consistent_fix
                p0, p1 = x0.tolist()
            else:
                p = np.asarray(x0, dtype=float).reshape(-1)
                if p.shape != (2,):
                    raise ValueError("x0 must be a finite point (x_m, y_m)")
                p0, p1 = float(p[0]), float(p[1])
            if not (math.isfinite(p0) and math.isfinite(p1)):
                raise ValueError("x0 must be a finite point (x_m, y_m)")
            cands.append((p0, p1))
        elif start_at_x0:
            raise ValueError("start_at_x0 needs x0")
        if not start_at_x0:
            if prior is not None:
                cands.append((float(prior[0][0]), float(prior[0][1])))
            if self._cands is None:
                self._cands = _start_candidates(z, sx, sy, self.w0, amb)
            cands.extend(self._cands)
        # keep starts within range and off the sensors (a bearing is undefined on its
        # own sensor: all rays from one spot "intersect" there)
        off = 1e-6 * spread
        few = n <= FEW_BEARINGS
        if few:
            sxy = self._sxy
            cands = [c for c in cands if math.hypot(c[0] - cx, c[1] - cy) <= max_range
                     and min([math.hypot(c[0] - x, c[1] - y) for x, y in sxy]) > off]
        else:
            cands = [c for c in cands if math.hypot(c[0] - cx, c[1] - cy) <= max_range
                     and float(np.min(np.hypot(c[0] - sx, c[1] - sy))) > off]
        if not cands:
            cands.append(_degenerate_start(z, sx, sy, amb))
        best = None
        if len(cands) == 1:  # nothing to choose from
            best = (None, cands[0])
        for c in cands if best is None else ():
            J = problem(weights(*c)).cost(*c)
            if best is None or J < best[0]:
                best = (J, c)
        xa, xb = best[1]

        it = 0
        w_new = None  # the weights at (xa, xb), once known
        for _ in range(_REWEIGHT_PASSES if self.with_pos else 1):
            w = weights(xa, xb) if w_new is None else w_new
            prob = problem(w)
            xa0, xb0 = xa, xb
            xa, xb, status, k = _gauss_newton(prob, xa, xb, max_iter, tol_sigma, cx, cy, max_range)
            it += k
            w_new = None
            if status != STATUS_CONVERGED or not self.with_pos:
                break
            w_new = weights(xa, xb)
            if few:
                change = max([abs(a - b) / b for a, b in zip(w_new, w)])
            else:
                change = float(np.max(np.abs(w_new - w) / w))
            if change < _REWEIGHT_RTOL and math.hypot(xa - xa0, xb - xb0) < 1e-2:
                break
        # information and cost with the weights at the solution
        w = weights(xa, xb) if w_new is None else w_new
        prob = problem(w)
        J, F00, F01, F11 = prob.information(xa, xb)
        rank = _rank(F00, F01, F11, rank_rtol)
        if n > 1 and (not few or self._near_sensor(xa, xb)):
            ranges = np.hypot(xa - sx, xb - sy)
            near = int(np.argmin(ranges))
            r_near, r_far = ranges[near], ranges.max()
            # (the median only when the nearest is that close to the farthest)
            if r_near < AT_SENSOR_RTOL * r_far and r_near < AT_SENSOR_RTOL * float(np.median(ranges)):
                status = STATUS_AT_SENSOR
        if status != STATUS_AT_SENSOR and rank < 2 and status != STATUS_DIVERGED:
            status = STATUS_DEGENERATE
        return Converged(xa, xb, J, status, rank, F00, F01, F11, rank_rtol, w, prob, it, max_iter)

    def _near_sensor(self, xa: float, xb: float) -> bool:
        """False when (xa, xb) is certainly not within ``AT_SENSOR_RTOL`` of the farthest sensor's
        range from the nearest sensor (squared ranges, with a 4x margin for their rounding)."""
        r2 = [(xa - x) * (xa - x) + (xb - y) * (xb - y) for x, y in self._sxy]
        return min(r2) < 4.0 * AT_SENSOR_RTOL ** 2 * max(r2)

    def _ranges(self, xa: float, xb: float) -> tuple[int, float]:
        """The nearest sensor's index and range (m) from (xa, xb)."""
        ranges = np.hypot(xa - self.sx, xb - self.sy)
        near = int(np.argmin(ranges))
        return near, float(ranges[near])

    def result(self, c: "Converged", *, position_corr=None, common_sigma_rad: float = 0.0) -> BatchResult:
        """The ``BatchResult`` of a ``converge``d solve (with the sandwich covariance under
        ``position_corr`` / ``common_sigma_rad``, as ``solve``)."""
        xa, xb, w = c.xa, c.xb, c.w
        if type(w) is list:
            w = np.array(w)
        cov = _rank_and_covariance(c.F00, c.F01, c.F11, c.rank_rtol)[1]
        near, min_range_m = self._ranges(xa, xb)
        if c.rank == 2 and (position_corr is not None or common_sigma_rad > 0.0):
            cov = self._sandwich(cov, w, xa, xb, position_corr, float(common_sigma_rad))
        return BatchResult(
            estimate_xy_m=np.array([xa, xb]),
            cov_m2=cov,
            information=np.array([[c.F00, c.F01], [c.F01, c.F11]]),
            status=c.status,
            rank=c.rank,
            iterations=c.iterations,
            cost=c.cost,
            n=self.n,
            message=_message(c.status, c.iterations, c.max_iter, c.rank, near),
            residuals_rad=c.prob.residuals(xa, xb),
            sigma_used_rad=np.sqrt(1.0 / w),
            min_range_m=min_range_m,
        )

    def _sandwich(self, cov, w, xa: float, xb: float, corr, common_sigma_rad: float) -> np.ndarray:
        """Covariance of the diagonally weighted estimate under the full residual covariance
        R = diag(sigma_i^2) + sigma_pos_i sigma_pos_j corr_ij (H_i . H_j) + sigma_c^2:
        F^-1 (H' W R W H + prior information) F^-1, m^2.  ``w`` (N,) the weights; the terms
        that do not depend on the solution are kept for the next solve (same ``corr``)."""
        n = self.n
        terms = self._sandwich_terms
        if terms is None or terms[2] is not corr:
            C = np.eye(n) if corr is None else np.asarray(corr, dtype=float)
            if C.shape != (n, n):
                raise ValueError("position_corr must be (N, N)")
            sp = np.sqrt(self.sp2)
            prior = None
            if self.prior is not None:
                l00, l01, l11 = self._problem.L
                prior = np.array([[l00, l01], [l01, l11]])
            D = np.diag(self.var0) if terms is None else terms[0]
            terms = self._sandwich_terms = (D, prior, corr, np.outer(sp, sp) * C)
        D, prior, _, SC = terms
        if n <= FEW_BEARINGS:
            rows = []
            for sx, sy in self._sxy:
                dx, dy = xa - sx, xb - sy
                r2 = dx * dx + dy * dy
                if r2 < MIN_RANGE2_M2:
                    r2 = MIN_RANGE2_M2
                rows.append((-dy / r2, dx / r2))
            H = np.array(rows)
        else:
            dx = xa - self.sx
            dy = xb - self.sy
            r2 = np.maximum(dx * dx + dy * dy, MIN_RANGE2_M2)
            H = np.stack([-dy / r2, dx / r2], axis=1)
        R = D + SC * (H @ H.T) + common_sigma_rad ** 2
        WH = w[:, None] * H
        M = WH.T @ R @ WH
        if prior is not None:
            M = M + prior
        out = cov @ M @ cov
        return 0.5 * (out + out.T)


def _message(status: str, it: int, max_iter: int, rank: int, near: int) -> str:
    """The one-line explanation of a ``BatchResult``'s status."""
    if status == STATUS_CONVERGED:
        return f"converged after {it} iterations"
    if status == STATUS_MAX_ITER:
        return f"not converged after {max_iter} iterations"
    if status == STATUS_DEGENERATE:
        return ("degenerate geometry: the bearings do not fix a point (rank-"
                f"{rank} information; one bearing, parallel bearings or sensors collinear "
                "with the target); the position along the bearing line is arbitrary")
    if status == STATUS_AT_SENSOR:
        return (f"the likelihood peaks on the sensor position of bearing {near} "
                "where its own bearing is undefined; the fix is not usable")
    return "diverged: the likelihood keeps increasing away from the sensors (nearly parallel bearings)"


def solve_batch(
    z_rad,
    sensors_xy_m,
    sigma_rad=DEFAULT_SIGMA_RAD,
    *,
    ambiguous=False,
    x0=None,
    prior_mean=None,
    prior_cov=None,
    max_iter: int = 50,
    tol_sigma: float = 1e-6,
    rank_rtol: float = 1e-9,
    max_range_factor: float = 1e4,
    position_sigma_m=0.0,
    position_corr=None,
    common_sigma_rad: float = 0.0,
    start_at_x0: bool = False,
) -> BatchResult:
    """Maximum-likelihood target position from N bearings (Eq 3.13-3.14).

    ``z_rad`` (N,) world-frame bearings, radians; ``sensors_xy_m`` (N, 2) metres;
    ``sigma_rad`` scalar or (N,); ``ambiguous`` bool or (N,) bool; ``x0`` an optional
    start point; ``prior_mean``/``prior_cov`` an optional Gaussian prior (MAP).
    Iterates Gauss-Newton with Levenberg-Marquardt damping until the step is shorter
    than ``tol_sigma`` standard deviations (Mahalanobis length under the information)
    or ``max_iter`` is reached.  An iterate farther than ``max_range_factor`` times the
    sensors' spread (at least 1 m) from their centroid stops the solve as
    ``diverged``.  Never raises for geometry; raises ValueError for malformed input.

    Sensor position error: ``position_sigma_m`` (scalar or (N,), m per axis, e.g. the
    GPS's 2.5 m) adds sigma_pos^2 / r_i^2 to bearing i's variance, r_i the range from
    its sensor to the current iterate.  The weights are re-evaluated at each solution
    and the solve repeated (iteratively reweighted, at most ``_REWEIGHT_PASSES``
    passes), so a bearing taken next to the fix carries at most 1 / sigma_pos^2 of
    information, never the 1/r^2 growth of a perfectly placed sensor.
    ``position_corr`` (N, N): the correlation of the sensor position errors between
    bearings (e.g. exp(-|t_i - t_j| / tau) of a Gauss-Markov GPS) and
    ``common_sigma_rad`` a bearing error common to all (a compass bias); with either,
    the covariance is the sandwich F^-1 H' W R W H F^-1 of the diagonally weighted
    solution under the full residual covariance R (the errors do not average away).
    ``start_at_x0``: start only at ``x0`` (to follow one mode of an ambiguous set).
    """
    return BatchProblem(z_rad, sensors_xy_m, sigma_rad, ambiguous=ambiguous, prior_mean=prior_mean,
                        prior_cov=prior_cov, position_sigma_m=position_sigma_m).solve(
        x0, start_at_x0=start_at_x0, max_iter=max_iter, tol_sigma=tol_sigma, rank_rtol=rank_rtol,
        max_range_factor=max_range_factor, position_corr=position_corr, common_sigma_rad=common_sigma_rad)


#: Iteratively reweighted passes of ``solve_batch`` with a sensor position error.
_REWEIGHT_PASSES = 3
_REWEIGHT_RTOL = 1e-2


def _gauss_newton(prob: _Problem, xa: float, xb: float, max_iter: int, tol_sigma: float, cx: float, cy: float,
                  max_range: float):
    """Levenberg-Marquardt-damped Gauss-Newton/Newton iteration (Eq 3.13) from (xa, xb).
    Returns (xa, xb, status, iterations).  A step shorter than ``tol_sigma`` ends the
    iteration if it is taken, so its trial point's cost alone is evaluated (``cost``: the
    same float as ``linearize``'s J), not its linearization; so is a trial point's after a
    rejected one (mostly rejected too, with the larger damping), linearized once taken."""
    linearize, cost, hypot = prob.linearize, prob.cost, math.hypot
    J, F00, F01, F11, g0, g1, T00, T01 = linearize(xa, xb)
    mu = 1e-3
    status = STATUS_MAX_ITER
    it = 0
    tol2 = tol_sigma * tol_sigma
    ra = rb = math.nan  # the last rejected trial point (never 0.0, whose sign the comparison ignores)
    rejected = None  # its linearization, or (J,) when only its cost was evaluated
    after_rejected = False  # the last trial point was rejected
    while it < max_iter:
        it += 1
        tr = F00 + F11
        if not tr > 0.0:
            status = STATUS_DEGENERATE
            break
        # Newton step matrix F - T when positive definite (fast near large residuals,
        # where plain Gauss-Newton zig-zags), else the Gauss-Newton matrix F (Eq 3.13)
        a, b, c = F00 - T00, F01 - T01, F11 + T00
        if not (a > 0.0 and a * c - b * b > 1e-12 * tr * tr):
            a, b, c = F00, F01, F11
        damp = mu * 0.5 * tr
        a += damp
        c += damp
        det = a * c - b * b
        d0 = (c * g0 - b * g1) / det
        d1 = (a * g1 - b * g0) / det
        step2 = F00 * d0 * d0 + 2.0 * F01 * d0 * d1 + F11 * d1 * d1
        na, nb = xa + d0, xb + d1
        last = step2 <= tol2  # taken, this step ends the iteration: its point's cost is all that is needed
        if na == ra and nb == rb and na != 0.0 and nb != 0.0 and (last or len(rejected) > 1):
            lin = rejected  # the larger damping moved the step by less than rounding: that point again
        elif last or after_rejected:
            lin = (cost(na, nb),)
        else:
            lin = linearize(na, nb)
        Jn = lin[0]
        if Jn <= J:
            xa, xb = na, nb
            decrease = J - Jn
            J = Jn
            mu *= 0.1
            if mu < 1e-12:
                mu = 1e-12
            if hypot(xa - cx, xb - cy) > max_range:
                status = STATUS_DIVERGED
                break
            if last or decrease <= 1e-15 * max(J, 1e-300):
                status = STATUS_CONVERGED
                break
            J, F00, F01, F11, g0, g1, T00, T01 = lin if len(lin) > 1 else linearize(xa, xb)
            after_rejected = False
        else:
            ra, rb, rejected = na, nb, lin
            after_rejected = True
            mu *= 10.0
            if mu > 1e12:
                # no descent step exists: a stationary point (or numerically flat)
                status = STATUS_CONVERGED
                break
    return xa, xb, status, it


class BatchEstimator:
    """Batch MLE behind the uniform interface (``make_estimator("batch")``).

    ``update`` keeps the bearing (no filtering); ``estimate``/``covariance`` solve the
    whole set (Eq 3.13-3.14) lazily, warm-started from the previous solution, and cache
    the result until the next update.  ``gate_nis`` (default None: no gate) rejects a
    bearing whose squared innovation against the current fix, over S = H P H^T +
    sigma^2, exceeds it; gating is only applied once the fix is ``ready``.
    """

    name = "batch"

    def __init__(
        self,
        prior_mean=None,
        prior_cov=None,
        sigma_rad: float = DEFAULT_SIGMA_RAD,
        gate_nis: float | None = None,
        max_iter: int = 50,
        tol_sigma: float = 1e-6,
        position_sigma_m: float = 0.0,
    ):
        self._prior = check_prior(prior_mean, prior_cov)
        self.position_sigma_m = float(position_sigma_m)
        if not (self.position_sigma_m >= 0.0 and math.isfinite(self.position_sigma_m)):
            raise ValueError("position_sigma_m must be >= 0 and finite")
        self.sigma_rad = float(sigma_rad)
        if not self.sigma_rad > 0.0:
            raise ValueError("sigma_rad must be positive")
        self.gate_nis = gate_nis
        self.max_iter = int(max_iter)
        self.tol_sigma = float(tol_sigma)
        self.measurements: list[Bearing] = []
        self.rejected: list[tuple[Bearing, str]] = []
        self._result: BatchResult | None = None
        self._last: BatchResult | None = None

    def update(self, z_rad, sensor_xy_m, sigma_rad=None, ambiguous=False) -> UpdateResult:
        """Keep one bearing (radians, world frame) taken at ``sensor_xy_m`` (m)."""
        b = make_bearing(z_rad, sensor_xy_m,
                         self.sigma_rad if sigma_rad is None else sigma_rad, ambiguous)
        if self.gate_nis is not None and self.ready:
            res = self.result()
            x = res.estimate_xy_m
            dx, dy = x[0] - b.x_m, x[1] - b.y_m
            r2 = max(dx * dx + dy * dy, MIN_RANGE2_M2)
            h = np.array([-dy / r2, dx / r2])
            S = float(h @ res.cov_m2 @ h) + b.sigma_rad ** 2
            y = b.z_rad - math.atan2(dy, dx)
            y -= TWO_PI * math.floor((y + math.pi) / TWO_PI)
            if b.ambiguous and abs(y) > 0.5 * math.pi:
                y -= math.copysign(math.pi, y)
            nis = y * y / S
            if nis > self.gate_nis:
                reason = (f"gated: innovation {math.degrees(y):.1f} deg, NIS {nis:.1f} "
                          f"> {self.gate_nis:.1f}")
                self.rejected.append((b, reason))
                return UpdateResult(False, reason, b.z_rad, y, nis)
        self.measurements.append(b)
        self._result = None
        return UpdateResult(True, "kept", b.z_rad)

    def result(self) -> BatchResult:
        """The (cached) batch solution of all kept bearings."""
        if self._result is None:
            ms = self.measurements
            n = len(ms)
            z = np.fromiter((m.z_rad for m in ms), float, n)
            S = np.fromiter((v for m in ms for v in (m.x_m, m.y_m)), float, 2 * n)
            sig = np.fromiter((m.sigma_rad for m in ms), float, n)
            amb = np.fromiter((m.ambiguous for m in ms), bool, n)
            x0 = None
            if self._last is not None and self._last.rank == 2:
                x0 = self._last.estimate_xy_m
            prior = self._prior
            self._result = solve_batch(
                z, S.reshape(n, 2), sig, ambiguous=amb, x0=x0,
                prior_mean=None if prior is None else prior[0],
                prior_cov=None if prior is None else prior[1],
                max_iter=self.max_iter, tol_sigma=self.tol_sigma, position_sigma_m=self.position_sigma_m,
            )
            self._last = self._result
        return self._result

    @property
    def ready(self) -> bool:
        return self.result().ok

    def estimate(self) -> np.ndarray:
        return self.result().estimate_xy_m.copy()

    def covariance(self) -> np.ndarray:
        return self.result().cov_m2.copy()

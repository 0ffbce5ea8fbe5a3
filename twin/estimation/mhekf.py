"""Multi-hypothesis EKF and Gaussian sum filter for ambiguous bearings (sec 5.1, 5.5).

An ambiguous bearing {z, z + pi} splits every hypothesis in two (Eq 5.1): one child
takes the forward ray (the half within pi/2 of that hypothesis' expected bearing), the
other the backward ray.  After k ambiguous bearings, with no pruning, the filter holds
all 2^k forward/backward combinations, as in section 5.5.  An unambiguous bearing
updates every hypothesis and re-weights it without splitting.

Each child is the Gaussian approximation of p(x | x_i, s_i, ray) p(ray | x_i, s_i) of
Eq 5.1.  A plain EKF update cannot represent "the target is behind the sensor": for
either half it only sees the bearing *line*, so a linearized backward update would
just add pi to the innovation.  The ray's likelihood is therefore split into the
half-plane in front of the sensor along the ray and the Gaussian bearing likelihood:
the prior is truncated to the half-plane (closed-form truncated-normal moments, weight
= the prior mass in it), then updated by the EKF equations (Eq 3.6-3.8) linearized at
the truncated mean, weight x N(y; 0, S).  When the prior lies wholly in front of the
sensor the truncation is the identity, the child is the EKF update, and the backward
child gets weight ~0; the all-forward hypothesis then is the EKF of section 5.1.

Both filters keep the same mixture; they differ in their output:

* ``MultiHypothesisEKF`` (``mhekf``): the highest-weight hypothesis' mean and covariance.
* ``GaussianSumFilter`` (``gsf``): the mixture mean sum w_j m_j and the mixture
  covariance sum w_j (P_j + (m_j - m)(m_j - m)^T).

Optional reduction, applied after every update: drop hypotheses with normalized weight
below ``prune_weight``; merge (moment matching) hypotheses within squared Mahalanobis
distance ``merge_nis`` of a heavier one; keep at most ``max_hypotheses`` (the heaviest).
The default ``max_hypotheses = 4096`` keeps every combination up to k = 12 ambiguous
bearings, the largest k of section 5.5; pass None for no limit (memory grows as 2^k).

The hypotheses are held as numpy arrays and updated all at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import log_ndtr

from .base import (
    DEFAULT_GATE_NIS,
    DEFAULT_SIGMA_RAD,
    UNOBSERVED_VAR_M2,
    UpdateResult,
    check_prior,
    make_bearing,
)
from .measurement import MIN_RANGE2_M2, TWO_PI, Bearing

_LOG_2PI = math.log(2.0 * math.pi)
_HALF_LOG_2PI = 0.5 * _LOG_2PI


@dataclass(frozen=True)
class Hypothesis:
    """One mixture component: normalized ``weight``, ``mean_xy_m`` (2,), ``cov_m2``
    (2, 2) and the bearing half it used for each kept measurement (``z_used_rad``)."""

    weight: float
    mean_xy_m: np.ndarray
    cov_m2: np.ndarray
    z_used_rad: tuple[float, ...]


#: Passes of an update with a sensor position error (variance re-evaluated at the result).
_POSITION_PASSES = 3


def _wrap(a: np.ndarray) -> np.ndarray:
    return a - TWO_PI * np.floor((a + math.pi) / TWO_PI)


def _ray_update(m, p00, p01, p11, zc, s0, s1, var):
    """Bayesian update of Gaussians N(m, P) (vectorized) with the bearing *ray* zc from
    sensor (s0, s1): the ray likelihood is the half-plane "in front of the sensor along
    zc" times the Gaussian bearing likelihood (Eq 3.1).  Each prior is first truncated
    to the half-plane u = d^T (x - s) > 0 (closed-form truncated-normal moments), then
    updated by the EKF equations (Eq 3.6-3.8) linearized at the truncated mean.

    Returns (mean (n, 2), P00, P01, P11, log-likelihood, innovation, S), the
    log-likelihood being log P(u > 0) + log N(y; 0, S): the p(z | x_i, s_i) of Eq 5.1.
    When the prior lies wholly in front of the sensor the truncation is the identity
    and this is exactly the EKF update.
    """
    d0 = np.cos(zc)
    d1 = np.sin(zc)
    pd0 = p00 * d0 + p01 * d1
    pd1 = p01 * d0 + p11 * d1
    var_u = np.maximum(d0 * pd0 + d1 * pd1, MIN_RANGE2_M2)
    sd_u = np.sqrt(var_u)
    a = (d0 * (m[:, 0] - s0) + d1 * (m[:, 1] - s1)) / sd_u
    log_z = log_ndtr(a)
    # inverse Mills ratio phi(a)/Phi(a); its asymptotic series where the prior lies
    # far behind the half-plane (a < -8), where the exp form loses all precision
    a_hi = np.maximum(a, -8.0)
    lam = np.where(a < -8.0, -a - 1.0 / a + 2.0 / (a * a * a),
                   np.exp(-0.5 * a_hi * a_hi - _HALF_LOG_2PI - log_ndtr(a_hi)))
    delta = np.clip(lam * (lam + a), 0.0, 1.0 - 1e-9)
    x0 = m[:, 0] + pd0 * (lam / sd_u)
    x1 = m[:, 1] + pd1 * (lam / sd_u)
    shrink = delta / var_u
    q00 = p00 - pd0 * pd0 * shrink
    q01 = p01 - pd0 * pd1 * shrink
    q11 = p11 - pd1 * pd1 * shrink
    dx = x0 - s0
    dy = x1 - s1
    r2 = np.maximum(dx * dx + dy * dy, MIN_RANGE2_M2)
    y = _wrap(zc - np.arctan2(dy, dx))
    h0 = -dy / r2
    h1 = dx / r2
    ph0 = q00 * h0 + q01 * h1
    ph1 = q01 * h0 + q11 * h1
    S = h0 * ph0 + h1 * ph1 + var
    k0 = ph0 / S
    k1 = ph1 / S
    mean = np.empty_like(m)
    mean[:, 0] = x0 + k0 * y
    mean[:, 1] = x1 + k1 * y
    logl = log_z - 0.5 * (y * y / S + np.log(S) + _LOG_2PI)
    return mean, q00 - k0 * ph0, q01 - k0 * ph1, q11 - k1 * ph1, logl, y, S


class MultiHypothesisEKF:
    """MH-EKF over forward/backward halves of ambiguous bearings (``mhekf``).

    ``prior_mean``/``prior_cov`` give the single starting hypothesis (without them the
    filter starts from the batch MLE of its first bearings, like ``EKF``).
    ``gate_nis`` rejects a bearing only if it is implausible for every child
    hypothesis (smallest NIS above the gate).  ``max_hypotheses``, ``prune_weight``
    and ``merge_nis`` control reduction (see the module docstring).
    ``position_sigma_m`` (m per axis): the sensor position error, sigma_pos^2 / r^2 added
    to each child's bearing variance at its range, re-evaluated at the updated mean
    (``_POSITION_PASSES`` passes).
    """

    name = "mhekf"

    def __init__(
        self,
        prior_mean=None,
        prior_cov=None,
        sigma_rad: float = DEFAULT_SIGMA_RAD,
        gate_nis: float | None = DEFAULT_GATE_NIS,
        max_hypotheses: int | None = 4096,
        prune_weight: float = 0.0,
        merge_nis: float | None = None,
        position_sigma_m: float = 0.0,
    ):
        prior = check_prior(prior_mean, prior_cov)
        self.position_sigma_m = float(position_sigma_m)
        if not (self.position_sigma_m >= 0.0 and math.isfinite(self.position_sigma_m)):
            raise ValueError("position_sigma_m must be >= 0 and finite")
        self.sigma_rad = float(sigma_rad)
        if not (self.sigma_rad > 0.0 and math.isfinite(self.sigma_rad)):
            raise ValueError("sigma_rad must be positive and finite")
        if max_hypotheses is not None and int(max_hypotheses) < 1:
            raise ValueError("max_hypotheses must be >= 1 or None")
        if not 0.0 <= float(prune_weight) < 1.0:
            raise ValueError("prune_weight must be in [0, 1)")
        self.gate_nis = None if gate_nis is None else float(gate_nis)
        self.max_hypotheses = None if max_hypotheses is None else int(max_hypotheses)
        self.prune_weight = float(prune_weight)
        self.merge_nis = None if merge_nis is None else float(merge_nis)
        self.measurements: list[Bearing] = []
        self.rejected: list[tuple[Bearing, str]] = []
        self._guess = np.zeros(2)
        self._initialized = False
        if prior is not None:
            self._init(prior[0], prior[1], np.zeros((1, 0)))

    # -- state ---------------------------------------------------------------------
    def _init(self, mean, cov, hist) -> None:
        self._m = np.asarray(mean, dtype=float).reshape(1, 2).copy()
        self._p00 = np.array([cov[0, 0]], dtype=float)
        self._p01 = np.array([cov[0, 1]], dtype=float)
        self._p11 = np.array([cov[1, 1]], dtype=float)
        self._logw = np.zeros(1)
        self._hist = np.asarray(hist, dtype=float).reshape(1, -1)
        self._initialized = True

    @property
    def ready(self) -> bool:
        return self._initialized

    @property
    def n_hypotheses(self) -> int:
        return int(self._logw.size) if self._initialized else 0

    @property
    def weights(self) -> np.ndarray:
        """Normalized hypothesis weights, heaviest first."""
        if not self._initialized:
            return np.zeros(0)
        return np.exp(self._logw)

    def hypotheses(self) -> list[Hypothesis]:
        """All hypotheses, heaviest first."""
        if not self._initialized:
            return []
        w = self.weights
        return [
            Hypothesis(float(w[j]), self._m[j].copy(),
                       np.array([[self._p00[j], self._p01[j]], [self._p01[j], self._p11[j]]]),
                       tuple(float(v) for v in self._hist[j]))
            for j in range(w.size)
        ]

    # -- update --------------------------------------------------------------------
    def update(self, z_rad, sensor_xy_m, sigma_rad=None, ambiguous=False) -> UpdateResult:
        """Apply one bearing (radians, world frame) from ``sensor_xy_m`` (m); an
        ``ambiguous`` bearing splits every hypothesis into forward and backward."""
        b = make_bearing(z_rad, sensor_xy_m,
                         self.sigma_rad if sigma_rad is None else sigma_rad, ambiguous)
        if not self._initialized:
            return self._buffer(b)
        m = self._m
        M = m.shape[0]
        dx = m[:, 0] - b.x_m
        dy = m[:, 1] - b.y_m
        if np.all(dx * dx + dy * dy < MIN_RANGE2_M2):
            reason = "rejected: sensor at the estimate, bearing undefined"
            self.rejected.append((b, reason))
            return UpdateResult(False, reason, n_hypotheses=self.n_hypotheses)
        zhat = np.arctan2(dy, dx)
        if b.ambiguous:
            # forward half: within pi/2 of the hypothesis' expected bearing (sec 5.1)
            zf = b.z_rad + np.where(np.abs(_wrap(b.z_rad - zhat)) <= 0.5 * math.pi,
                                    0.0, math.pi)
            zc = _wrap(np.concatenate([zf, zf + math.pi]))
            parent = np.concatenate([np.arange(M), np.arange(M)])
        else:
            zc = np.full(M, _wrap(np.array(b.z_rad)))
            parent = np.arange(M)
        var = b.sigma_rad ** 2
        mp, q00, q01, q11 = m[parent], self._p00[parent], self._p01[parent], self._p11[parent]
        for _ in range(_POSITION_PASSES if self.position_sigma_m > 0.0 else 1):
            mean, c00, c01, c11, logl, y, S = _ray_update(mp, q00, q01, q11, zc, b.x_m, b.y_m, var)
            if self.position_sigma_m > 0.0:  # sensor position error at each child's updated range
                r2 = np.maximum((mean[:, 0] - b.x_m) ** 2 + (mean[:, 1] - b.y_m) ** 2, MIN_RANGE2_M2)
                var = b.sigma_rad ** 2 + self.position_sigma_m ** 2 / r2
        nis = y * y / S
        if self.gate_nis is not None and float(nis.min()) > self.gate_nis:
            j = int(np.argmin(nis))
            reason = (f"gated: smallest NIS over hypotheses {nis[j]:.1f} > "
                      f"{self.gate_nis:.1f}")
            self.rejected.append((b, reason))
            return UpdateResult(False, reason, None, float(y[j]), float(nis[j]),
                                self.n_hypotheses)
        self._m = mean
        self._p00, self._p01, self._p11 = c00, c01, c11
        self._logw = self._logw[parent] + logl
        z_used = zc
        self._hist = np.concatenate([self._hist[parent], z_used[:, None]], axis=1)
        self.measurements.append(b)
        pruned, merged = self._reduce()
        reason = f"ok: {self.n_hypotheses} hypotheses"
        if pruned or merged:
            reason += f" (pruned {pruned}, merged {merged})"
        # z_used_rad: the half the now-heaviest hypothesis took
        return UpdateResult(True, reason, float(self._hist[0, -1]), None, None,
                            self.n_hypotheses)

    def _normalize(self) -> None:
        lw = self._logw
        mx = float(lw.max())
        lw = lw - (mx + math.log(float(np.sum(np.exp(lw - mx)))))
        order = np.argsort(-lw, kind="stable")
        self._logw = lw[order]
        self._m = self._m[order]
        self._p00, self._p01, self._p11 = self._p00[order], self._p01[order], self._p11[order]
        self._hist = self._hist[order]

    def _keep(self, idx: np.ndarray) -> None:
        self._logw = self._logw[idx]
        self._m = self._m[idx]
        self._p00, self._p01, self._p11 = self._p00[idx], self._p01[idx], self._p11[idx]
        self._hist = self._hist[idx]

    def _reduce(self) -> tuple[int, int]:
        """Normalize, sort heaviest first, prune, merge, cap.  Returns (pruned, merged)."""
        self._normalize()
        n0 = self._logw.size
        pruned = 0
        if self.prune_weight > 0.0 and n0 > 1:
            keep = np.flatnonzero(np.exp(self._logw) >= self.prune_weight)
            if keep.size == 0:
                keep = np.array([0])
            pruned += n0 - keep.size
            self._keep(keep)
        merged = 0
        if self.merge_nis is not None and self._logw.size > 1:
            merged = self._merge()
        if self.max_hypotheses is not None and self._logw.size > self.max_hypotheses:
            pruned += self._logw.size - self.max_hypotheses
            self._keep(np.arange(self.max_hypotheses))
        if pruned or merged:
            self._normalize()
        return pruned, merged

    def _merge(self) -> int:
        """Greedy moment-matching merge: each heaviest remaining hypothesis absorbs all
        others within squared Mahalanobis distance ``merge_nis`` under its covariance."""
        w = np.exp(self._logw)
        m, p00, p01, p11 = self._m, self._p00, self._p01, self._p11
        alive = np.ones(w.size, dtype=bool)
        out_w, out_m, out_p, out_h = [], [], [], []
        for i in range(w.size):
            if not alive[i]:
                continue
            det = p00[i] * p11[i] - p01[i] ** 2
            ex = m[:, 0] - m[i, 0]
            ey = m[:, 1] - m[i, 1]
            d2 = (p11[i] * ex * ex - 2.0 * p01[i] * ex * ey + p00[i] * ey * ey) / det
            grp = np.flatnonzero(alive & (d2 <= self.merge_nis))
            alive[grp] = False
            wg = w[grp]
            W = float(wg.sum())
            mu = (wg[:, None] * m[grp]).sum(axis=0) / W
            ddx = m[grp, 0] - mu[0]
            ddy = m[grp, 1] - mu[1]
            out_w.append(W)
            out_m.append(mu)
            out_p.append((float(np.dot(wg, p00[grp] + ddx * ddx)) / W,
                          float(np.dot(wg, p01[grp] + ddx * ddy)) / W,
                          float(np.dot(wg, p11[grp] + ddy * ddy)) / W))
            out_h.append(self._hist[i])
        merged = w.size - len(out_w)
        P = np.array(out_p)
        self._logw = np.log(np.array(out_w))
        self._m = np.array(out_m)
        self._p00, self._p01, self._p11 = P[:, 0].copy(), P[:, 1].copy(), P[:, 2].copy()
        self._hist = np.array(out_h)
        return merged

    def _buffer(self, b: Bearing) -> UpdateResult:
        from .batch import solve_batch

        self.measurements.append(b)
        ms = self.measurements
        res = solve_batch([m.z_rad for m in ms], [(m.x_m, m.y_m) for m in ms],
                          [m.sigma_rad for m in ms], ambiguous=[m.ambiguous for m in ms],
                          position_sigma_m=self.position_sigma_m)
        self._guess = res.estimate_xy_m.copy()
        if not res.ok:
            return UpdateResult(True, f"buffered: {len(ms)} bearing(s), waiting for a "
                                      f"full-rank fix ({res.status})", b.z_rad,
                                n_hypotheses=0)
        # the half each buffered bearing used is the one nearest the batch fix
        zh = np.arctan2(res.estimate_xy_m[1] - np.array([m.y_m for m in ms]),
                        res.estimate_xy_m[0] - np.array([m.x_m for m in ms]))
        z_used = _wrap(zh + res.residuals_rad)
        self._init(res.estimate_xy_m, res.cov_m2, z_used.reshape(1, -1))
        return UpdateResult(True, f"initialized from the batch MLE of {len(ms)} bearings",
                            b.z_rad, n_hypotheses=1)

    # -- output ----------------------------------------------------------------------
    def estimate(self) -> np.ndarray:
        """Mean of the heaviest hypothesis (2,), metres."""
        if not self._initialized:
            return self._guess.copy()
        return self._m[0].copy()

    def covariance(self) -> np.ndarray:
        """Covariance of the heaviest hypothesis (2, 2), m^2."""
        if not self._initialized:
            return UNOBSERVED_VAR_M2 * np.eye(2)
        return np.array([[self._p00[0], self._p01[0]], [self._p01[0], self._p11[0]]])


class GaussianSumFilter(MultiHypothesisEKF):
    """Gaussian sum filter (``gsf``): the same mixture as ``MultiHypothesisEKF``, output
    as its weighted mean and moment-matched covariance (section 5.5)."""

    name = "gsf"

    def estimate(self) -> np.ndarray:
        """Mixture mean sum_j w_j m_j (2,), metres."""
        if not self._initialized:
            return self._guess.copy()
        w = np.exp(self._logw)
        return (w[:, None] * self._m).sum(axis=0) / float(w.sum())

    def covariance(self) -> np.ndarray:
        """Mixture covariance sum_j w_j (P_j + (m_j - m)(m_j - m)^T) (2, 2), m^2."""
        if not self._initialized:
            return UNOBSERVED_VAR_M2 * np.eye(2)
        w = np.exp(self._logw)
        w = w / float(w.sum())
        mu = (w[:, None] * self._m).sum(axis=0)
        dx = self._m[:, 0] - mu[0]
        dy = self._m[:, 1] - mu[1]
        c00 = float(np.dot(w, self._p00 + dx * dx))
        c01 = float(np.dot(w, self._p01 + dx * dy))
        c11 = float(np.dot(w, self._p11 + dy * dy))
        return np.array([[c00, c01], [c01, c11]])

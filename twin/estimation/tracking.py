"""Tracking a swimming tag from bearings: a particle filter with the fish's motion model.

The estimators beside this one assume a fixed tag (thesis Eq 3.6-3.8 with no predict
step). A swimming carp needs the predict step of a Bayes filter: between bearings the
state diffuses as the fish model says, then each bearing reweights it (Eq 5.1 with the
prior replaced by the prediction).

State per particle: position p (m) and a drift velocity u (m/s), the fish's steady
swim (towards an aggregation site, away from a boat). ``predict(t_s)`` over dt:

    u <- a u + sqrt(1 - a^2) sigma_u w1,           a = exp(-dt / tau_u)
    p <- p + u dt + sqrt(q dt) w2,                 q = ``twin.physics.fish.random_walk_q``

w1, w2 standard normal per axis: the drift is Ornstein-Uhlenbeck (stationary sd
``drift_sigma_mps``, correlation time ``drift_tau_s``), the walk around it a diffusion
with the random walk's q (its velocity sigma, redraw step and speed cap); a drift
above the speed cap is clipped to it, and particles where ``in_water(x, y)`` is false
are dropped (weight 0: the fish stays in the water; e.g. ``shapely.contains_xy`` of the
lake, kept out of this package, which needs numpy only).

``update`` weights each particle by the bearing likelihood of ``twin.estimation.grid``:
a normal residual of variance sigma^2 + sigma_pos^2 / r^2 and, for an ambiguous bearing,
the sum of both halves z and z + pi (so the filter holds both hypotheses until motion
and geometry tell them apart), mixed with a uniform ``outlier_prob`` (a multipath
bearing cannot collapse the cloud). Systematic resampling when the effective sample
size falls below half, with a small Gaussian jitter (a regularized filter) so repeated
bearings of a still fish do not collapse it. ``estimate``/``covariance`` are the
particles' weighted moments (the posterior's, with both halves in them).

Why particles and not the Gaussian sum of ``mhekf``: with an unknown drift the state is
4-D, and the posterior of a few bearings on a moving tag is the banana of
``twin.estimation.grid`` stretched along the track; 4000 particles cost ~1 ms a bearing.
No library: the filter is the predict, weight and resample lines below (filterpy's
helpers are unmaintained since 2018; ``particles`` is a framework around the same
lines).
"""

from __future__ import annotations

import math

import numpy as np

from .base import UpdateResult, check_prior, make_bearing
from .measurement import DEFAULT_SIGMA_RAD, Bearing


class TrackingFilter:
    """A moving tag's position (and drift) from bearings over time (module docstring).

    Times are seconds on the mission clock; ``update(..., t_s=...)`` predicts to the
    bearing's time first. The interface is ``BearingEstimator``'s plus ``predict``,
    ``forecast``, ``drift`` and ``t_s``."""

    name = "tracking"

    def __init__(self, prior_mean, prior_cov, *, t_s: float = 0.0, q_m2_s: float = 0.0,
                 drift_sigma_mps: float = 0.0, drift_tau_s: float = 1800.0, max_speed_mps: float | None = None,
                 sigma_rad: float = DEFAULT_SIGMA_RAD, position_sigma_m: float = 0.0, outlier_prob: float = 0.02,
                 n_particles: int = 4000, in_water=None, rng: np.random.Generator | None = None) -> None:
        prior = check_prior(prior_mean, prior_cov)
        if prior is None:
            raise ValueError("the tracker needs a prior (where the tag was last known)")
        if not (q_m2_s >= 0 and drift_sigma_mps >= 0 and drift_tau_s > 0 and 0 <= outlier_prob < 1
                and n_particles >= 100 and position_sigma_m >= 0):
            raise ValueError("q_m2_s, drift_sigma_mps, position_sigma_m >= 0, drift_tau_s > 0, "
                             "outlier_prob in [0, 1), n_particles >= 100")
        if max_speed_mps is not None and not max_speed_mps > 0:
            raise ValueError("max_speed_mps must be positive or None")
        self.q = float(q_m2_s)
        self.drift_sigma = float(drift_sigma_mps)
        self.drift_tau = float(drift_tau_s)
        self.max_speed = max_speed_mps
        self.sigma_rad = float(sigma_rad)
        self.position_sigma = float(position_sigma_m)
        self.outlier = float(outlier_prob)
        self.in_water = in_water  # (x, y) arrays -> bool array, or None: everywhere is water
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.t_s = float(t_s)
        m, P = prior
        n = int(n_particles)
        self.x = np.empty((n, 4))
        self.x[:, :2] = self.rng.multivariate_normal(m, P, n)
        self.x[:, 2:] = self.rng.normal(0.0, self.drift_sigma, (n, 2)) if self.drift_sigma > 0 else 0.0
        self._cap()
        self.w = np.full(n, 1.0 / n)
        self._drop_dry()
        self.measurements: list[Bearing] = []
        self.rejected: list[tuple[Bearing, str]] = []
        self.resamples = 0

    @property
    def ready(self) -> bool:
        return True  # a prior is required

    # -- motion --------------------------------------------------------------------
    def _cap(self) -> None:
        if self.max_speed is None:
            return
        s = np.hypot(self.x[:, 2], self.x[:, 3])
        over = s > self.max_speed
        self.x[over, 2:] *= (self.max_speed / s[over])[:, None]

    def _drop_dry(self) -> None:
        if self.in_water is None:
            return
        wet = np.asarray(self.in_water(self.x[:, 0], self.x[:, 1]), dtype=bool)
        if wet.any():
            self.w = np.where(wet, self.w, 0.0)
            self.w /= self.w.sum()

    def predict(self, t_s: float) -> None:
        """Advance the particles to ``t_s`` (s); an earlier time is an error."""
        dt = float(t_s) - self.t_s
        if dt < -1e-9:
            raise ValueError(f"cannot predict back in time ({t_s} s < {self.t_s} s)")
        if dt <= 0.0:
            return
        n = len(self.w)
        if self.drift_sigma > 0:
            a = math.exp(-dt / self.drift_tau)
            u0 = self.x[:, 2:].copy()
            self.x[:, 2:] = a * u0 + math.sqrt(1.0 - a * a) * self.drift_sigma * self.rng.normal(size=(n, 2))
            self._cap()
            self.x[:, :2] += 0.5 * (u0 + self.x[:, 2:]) * dt  # the drift's mean over dt
        if self.q > 0:
            self.x[:, :2] += math.sqrt(self.q * dt) * self.rng.normal(size=(n, 2))
        self.t_s = float(t_s)
        self._drop_dry()

    # -- measurement ---------------------------------------------------------------
    def update(self, z_rad: float, sensor_xy_m, sigma_rad: float | None = None, ambiguous: bool = False,
               t_s: float | None = None) -> UpdateResult:
        """Predict to ``t_s`` (if given), then weight by the bearing (module docstring)."""
        b = make_bearing(z_rad, sensor_xy_m, self.sigma_rad if sigma_rad is None else sigma_rad, ambiguous)
        if t_s is not None:
            self.predict(t_s)
        mean = self.estimate()
        ex, ey = self.x[:, 0] - b.x_m, self.x[:, 1] - b.y_m
        r2 = np.maximum(ex * ex + ey * ey, 1e-12)
        var = b.sigma_rad**2 + self.position_sigma**2 / r2
        d = np.remainder(b.z_rad - np.arctan2(ey, ex) + math.pi, 2.0 * math.pi) - math.pi
        if b.ambiguous:
            a = np.abs(d)
            near = np.minimum(a, math.pi - a)
            far = math.pi - near
            lik = (np.exp(-0.5 * near * near / var) + np.exp(-0.5 * far * far / var)) / np.sqrt(2 * math.pi * var)
        else:
            lik = np.exp(-0.5 * d * d / var) / np.sqrt(2 * math.pi * var)
        lik = (1.0 - self.outlier) * lik + self.outlier / (2.0 * math.pi)
        w = self.w * lik
        total = float(w.sum())
        if not total > 0.0 or not math.isfinite(total):
            self.rejected.append((b, "no particle explains the bearing"))
            return UpdateResult(False, "no particle explains the bearing")
        self.w = w / total
        self.measurements.append(b)
        zhat = math.atan2(mean[1] - b.y_m, mean[0] - b.x_m)
        y = math.remainder(b.z_rad - zhat, 2.0 * math.pi)
        z_used = b.z_rad
        if b.ambiguous and abs(y) > 0.5 * math.pi:
            z_used = math.remainder(b.z_rad + math.pi, 2.0 * math.pi)
            y = math.remainder(z_used - zhat, 2.0 * math.pi)
        ess = 1.0 / float(np.sum(self.w**2))
        if ess < 0.5 * len(self.w):
            self._resample()
        return UpdateResult(True, "", z_used_rad=z_used, innovation_rad=y, n_hypotheses=len(self.w))

    def no_bearing(self, sensor_xy_m, hearing_range_m: float, hearing_limit_m: float, p_fail_near: float,
                   t_s: float | None = None) -> None:
        """A failed bearing (nothing heard, weak or flat peak) from ``sensor_xy_m``:
        negative information. A bearing fails with probability ``p_fail_near`` within
        ``hearing_range_m`` (m) of the tag, always beyond ``hearing_limit_m``, linearly
        in between; each particle is weighted by that probability at its range."""
        if t_s is not None:
            self.predict(t_s)
        r = np.hypot(self.x[:, 0] - float(sensor_xy_m[0]), self.x[:, 1] - float(sensor_xy_m[1]))
        ramp = np.clip((r - hearing_range_m) / max(hearing_limit_m - hearing_range_m, 1e-9), 0.0, 1.0)
        w = self.w * (p_fail_near + (1.0 - p_fail_near) * ramp)
        if w.sum() > 0.0:
            self.w = w / w.sum()
            if 1.0 / float(np.sum(self.w**2)) < 0.5 * len(self.w):
                self._resample()

    def heaviest_sector(self, from_xy_m, sectors: int = 12) -> np.ndarray:
        """The weighted mean position (m) of the particles in the heaviest of ``sectors``
        equal angular sectors around ``from_xy_m``: where to look after failed bearings,
        when the cloud is a ring around the sensor and its mean is no guide."""
        dx, dy = self.x[:, 0] - float(from_xy_m[0]), self.x[:, 1] - float(from_xy_m[1])
        k = np.floor((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * sectors).astype(int) % sectors
        best = int(np.argmax(np.bincount(k, weights=self.w, minlength=sectors)))
        sel = k == best
        return (self.w[sel] @ self.x[sel, :2]) / self.w[sel].sum()

    def _resample(self) -> None:
        """Systematic resampling, then a jitter of 0.1^2 of the cloud's covariance."""
        n = len(self.w)
        cum = np.cumsum(self.w)
        cum[-1] = 1.0
        idx = np.searchsorted(cum, (self.rng.random() + np.arange(n)) / n)
        self.x = self.x[idx]
        cov = np.cov(self.x.T) + 1e-9 * np.eye(4)
        self.x += 0.1 * self.rng.multivariate_normal(np.zeros(4), cov, n)
        self._cap()
        self.w = np.full(n, 1.0 / n)
        self._drop_dry()
        self.resamples += 1

    # -- moments -------------------------------------------------------------------
    def _moments(self) -> tuple[np.ndarray, np.ndarray]:
        m = self.w @ self.x
        d = self.x - m
        P = (d * self.w[:, None]).T @ d
        return m, 0.5 * (P + P.T)

    def estimate(self) -> np.ndarray:
        """Posterior mean position at ``t_s``, m."""
        return self.w @ self.x[:, :2]

    def covariance(self) -> np.ndarray:
        """Posterior position covariance at ``t_s``, m^2."""
        return self._moments()[1][:2, :2]

    def drift(self) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean drift velocity (m/s) and its covariance (m^2/s^2)."""
        m, P = self._moments()
        return m[2:], P[2:, 2:]

    def forecast(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance of the position at ``t_s`` >= ``t_s`` now, without moving
        the particles (linear in the moments: p + u dt, q dt added), m and m^2."""
        dt = max(float(t_s) - self.t_s, 0.0)
        m, P = self._moments()
        F = np.hstack([np.eye(2), dt * np.eye(2)])
        cov = F @ P @ F.T + self.q * dt * np.eye(2)
        return F @ m, 0.5 * (cov + cov.T)

"""Extended Kalman filter for a stationary target from bearings (Eq 3.6-3.8, 3.12).

Update with bearing z (radians, world frame) from sensor s (metres)::

    y = wrap(z - h(s, x_hat))            innovation, wrapped to [-pi, pi)  (Eq 3.8)
    S = H P H^T + sigma^2                innovation variance              (Eq 3.8)
    K = P H^T / S                        gain                             (Eq 3.8)
    x_hat <- x_hat + K y                 (Eq 3.6)
    P <- P - P H^T H P / S               (Eq 3.7; the same as the information
                                          form P^-1 <- P^-1 + H^T H / sigma^2, Eq 3.12)

An ambiguous bearing {z, z + pi} is reduced to its forward half relative to the current
estimate (section 5.1): the half with |y| <= pi/2.  A gate rejects a bearing whose
normalized innovation squared y^2 / S exceeds ``gate_nis``; the rejection is returned
in the ``UpdateResult`` and kept in ``rejected``.

The 2x2 algebra is written out in Python floats: no numpy call on the update path.
Without a prior the filter buffers bearings until the batch MLE of them is a full-rank
fix, then starts from that fix and its covariance (Eq 3.14).
"""

from __future__ import annotations

import math

import numpy as np

from .base import (
    DEFAULT_GATE_NIS,
    DEFAULT_SIGMA_RAD,
    UNOBSERVED_VAR_M2,
    UpdateResult,
    check_prior,
    make_bearing,
    sensor_xy,
)
from .measurement import MIN_RANGE2_M2, TWO_PI, Bearing

_PI = math.pi
#: Passes of an update with a sensor position error (variance re-evaluated at the result).
_POSITION_PASSES = 3
_HALF_PI = 0.5 * math.pi
_atan2 = math.atan2
_floor = math.floor


def ekf_update(mean_xy_m, cov_m2, z_rad, sensor_xy_m, sigma_rad, ambiguous=False):
    """One EKF update (Eq 3.6-3.8) as a pure function.

    Returns ``(mean (2,), cov (2, 2), innovation_rad, S_rad2)`` where the innovation is
    the wrapped (and, if ``ambiguous``, forward-half) residual and S its variance.
    Raises ValueError if the sensor sits on the estimate (bearing undefined).
    """
    m = np.asarray(mean_xy_m, dtype=float)
    P = np.asarray(cov_m2, dtype=float)
    out = _update_floats(float(m[0]), float(m[1]), float(P[0, 0]), float(P[0, 1]),
                         float(P[1, 1]), float(z_rad), float(sensor_xy_m[0]),
                         float(sensor_xy_m[1]), float(sigma_rad) ** 2, bool(ambiguous))
    if out is None:
        raise ValueError("sensor position coincides with the estimate")
    x0, x1, p00, p01, p11, y, S = out
    return np.array([x0, x1]), np.array([[p00, p01], [p01, p11]]), y, S


def _update_floats(x0, x1, p00, p01, p11, z, s0, s1, var, ambiguous):
    """Float core of the EKF update; None when the sensor sits on the estimate."""
    dx = x0 - s0
    dy = x1 - s1
    r2 = dx * dx + dy * dy
    if r2 < MIN_RANGE2_M2:
        return None
    y = z - _atan2(dy, dx)
    y -= TWO_PI * _floor((y + _PI) / TWO_PI)
    if ambiguous:
        if y >= _HALF_PI:
            y -= _PI
        elif y < -_HALF_PI:
            y += _PI
    h0 = -dy / r2
    h1 = dx / r2
    ph0 = p00 * h0 + p01 * h1
    ph1 = p01 * h0 + p11 * h1
    S = h0 * ph0 + h1 * ph1 + var
    k0 = ph0 / S
    k1 = ph1 / S
    return (x0 + k0 * y, x1 + k1 * y, p00 - k0 * ph0, p01 - k0 * ph1, p11 - k1 * ph1,
            y, S)


class EKF:
    """Bearing-only EKF behind the uniform interface (``make_estimator("ekf")``).

    ``prior_mean`` (2,) m and ``prior_cov`` (2, 2) m^2 (or a scalar variance); without
    them the filter initializes from the batch MLE of its first bearings.
    ``sigma_rad`` is the default bearing noise; ``gate_nis`` the NIS gate (None: off).
    ``position_sigma_m`` (m per axis): the sensor position error, sigma_pos^2 / r^2 added
    to the bearing variance with r the range from the sensor to the *updated* estimate
    (the update is repeated ``_POSITION_PASSES`` times), so a bearing taken next to the
    tag does not claim the 1/r^2 information of a perfectly placed sensor.

    The gate and ambiguous bearings: the forward half's innovation is at most pi/2, so
    the gate can only fire when sqrt(S) < pi / (2 sqrt(gate_nis)) (0.48 rad at the
    default gate); at the Eq 5.7 range S = sigma_beta^2 and no bearing is ever gated.
    Wrong halves and gross errors are caught by ``consistent_fix`` instead.
    """

    name = "ekf"

    def __init__(
        self,
        prior_mean=None,
        prior_cov=None,
        sigma_rad: float = DEFAULT_SIGMA_RAD,
        gate_nis: float | None = DEFAULT_GATE_NIS,
        position_sigma_m: float = 0.0,
    ):
        prior = check_prior(prior_mean, prior_cov)
        self.position_sigma_m = float(position_sigma_m)
        if not (self.position_sigma_m >= 0.0 and math.isfinite(self.position_sigma_m)):
            raise ValueError("position_sigma_m must be >= 0 and finite")
        self.sigma_rad = float(sigma_rad)
        if not (self.sigma_rad > 0.0 and math.isfinite(self.sigma_rad)):
            raise ValueError("sigma_rad must be positive and finite")
        self.gate_nis = None if gate_nis is None else float(gate_nis)
        self.measurements: list[Bearing] = []
        self.rejected: list[tuple[Bearing, str]] = []
        self._initialized = prior is not None
        self._guess = (0.0, 0.0)
        if prior is not None:
            m, P = prior
            self._x0, self._x1 = float(m[0]), float(m[1])
            self._p00, self._p01, self._p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        else:
            self._x0 = self._x1 = 0.0
            self._p00 = self._p11 = UNOBSERVED_VAR_M2
            self._p01 = 0.0

    @property
    def ready(self) -> bool:
        """True once the filter holds a proper Gaussian estimate."""
        return self._initialized

    def update(self, z_rad, sensor_xy_m, sigma_rad=None, ambiguous=False) -> UpdateResult:
        """Apply one bearing ``z_rad`` (radians, world frame) taken at ``sensor_xy_m``."""
        if not self._initialized:
            return self._buffer(z_rad, sensor_xy_m, sigma_rad, ambiguous)
        sig = self.sigma_rad if sigma_rad is None else float(sigma_rad)
        z = float(z_rad)
        try:  # fast path: a 2-tuple/list/array; Pose-like objects and errors below
            s0, s1 = sensor_xy_m
            s0 = float(s0)
            s1 = float(s1)
        except (TypeError, ValueError):
            s0, s1 = sensor_xy(sensor_xy_m)
        if not (z - z == 0.0 and s0 - s0 == 0.0 and s1 - s1 == 0.0 and sig > 0.0):
            raise ValueError("bearing, sensor position and sigma must be finite, sigma > 0")
        var = sig * sig
        out = _update_floats(self._x0, self._x1, self._p00, self._p01, self._p11, z, s0, s1, var, ambiguous)
        if self.position_sigma_m > 0.0 and out is not None:
            # the sensor position error at the range of the updated estimate, not the prior's
            for _ in range(_POSITION_PASSES - 1):
                r2 = max((out[0] - s0) ** 2 + (out[1] - s1) ** 2, MIN_RANGE2_M2)
                var = sig * sig + self.position_sigma_m ** 2 / r2
                out = _update_floats(self._x0, self._x1, self._p00, self._p01, self._p11, z, s0, s1, var,
                                     ambiguous)
            sig = math.sqrt(var)
        if out is None:
            b = Bearing(z, s0, s1, sig, bool(ambiguous))
            reason = "rejected: sensor at the estimate, bearing undefined"
            self.rejected.append((b, reason))
            return UpdateResult(False, reason)
        x0, x1, p00, p01, p11, y, S = out
        z_used = self._x_bearing(s0, s1) + y
        z_used -= TWO_PI * _floor((z_used + _PI) / TWO_PI)
        nis = y * y / S
        b = Bearing(z_used if ambiguous else z, s0, s1, sig, bool(ambiguous))
        if self.gate_nis is not None and nis > self.gate_nis:
            reason = (f"gated: innovation {math.degrees(y):.1f} deg, NIS {nis:.1f} "
                      f"> {self.gate_nis:.1f}")
            self.rejected.append((b, reason))
            return UpdateResult(False, reason, z_used, y, nis)
        self._x0, self._x1, self._p00, self._p01, self._p11 = x0, x1, p00, p01, p11
        self.measurements.append(b)
        return UpdateResult(True, "ok", z_used, y, nis)

    def _x_bearing(self, s0: float, s1: float) -> float:
        return _atan2(self._x1 - s1, self._x0 - s0)

    def _buffer(self, z_rad, sensor_xy_m, sigma_rad, ambiguous) -> UpdateResult:
        """No prior yet: keep the bearing and try to start from the batch MLE."""
        from .batch import solve_batch

        b = make_bearing(z_rad, sensor_xy_m,
                         self.sigma_rad if sigma_rad is None else sigma_rad, ambiguous)
        self.measurements.append(b)
        ms = self.measurements
        res = solve_batch([m.z_rad for m in ms], [(m.x_m, m.y_m) for m in ms],
                          [m.sigma_rad for m in ms], ambiguous=[m.ambiguous for m in ms],
                          position_sigma_m=self.position_sigma_m)
        self._guess = (float(res.estimate_xy_m[0]), float(res.estimate_xy_m[1]))
        if not res.ok:
            return UpdateResult(True, f"buffered: {len(ms)} bearing(s), waiting for a "
                                      f"full-rank fix ({res.status})", b.z_rad)
        self._x0, self._x1 = self._guess
        P = res.cov_m2
        self._p00, self._p01, self._p11 = float(P[0, 0]), float(P[0, 1]), float(P[1, 1])
        self._initialized = True
        return UpdateResult(True, f"initialized from the batch MLE of {len(ms)} bearings",
                            b.z_rad)

    def estimate(self) -> np.ndarray:
        """Target position estimate (2,), metres."""
        if not self._initialized:
            return np.array(self._guess)
        return np.array([self._x0, self._x1])

    def covariance(self) -> np.ndarray:
        """Estimate covariance (2, 2), m^2."""
        return np.array([[self._p00, self._p01], [self._p01, self._p11]])

    def information(self) -> np.ndarray:
        """Information matrix P^-1 (2, 2), 1/m^2 (Eq 3.12)."""
        det = self._p00 * self._p11 - self._p01 * self._p01
        return np.array([[self._p11 / det, -self._p01 / det],
                         [-self._p01 / det, self._p00 / det]])

    def innovation_variance(self, sensor_xy_m, sigma_rad=None) -> float:
        """S = H P H^T + sigma^2 (rad^2, Eq 3.8) a bearing from ``sensor_xy_m`` would
        have: the quantity the beta-cautious range constraint bounds (Eq 5.4)."""
        sig = self.sigma_rad if sigma_rad is None else float(sigma_rad)
        s0, s1 = sensor_xy(sensor_xy_m)
        dx = self._x0 - s0
        dy = self._x1 - s1
        r2 = max(dx * dx + dy * dy, MIN_RANGE2_M2)
        h0, h1 = -dy / r2, dx / r2
        return (h0 * (self._p00 * h0 + self._p01 * h1) + h1 * (self._p01 * h0 + self._p11 * h1)
                + sig * sig)

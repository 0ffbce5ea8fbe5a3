"""The uniform estimator interface and the factory a scenario file names estimators by.

Every estimator (``ekf``, ``batch``, ``mhekf``, ``gsf``) has the same small surface::

    est = make_estimator("ekf", prior_mean=[0, 0], prior_cov=100.0**2 * np.eye(2))
    res = est.update(z_rad, sensor_xy_m, sigma_rad=None, ambiguous=False)
    res.accepted, res.reason           # gated bearings are reported, never silent
    est.estimate()                     # np.ndarray (2,), metres
    est.covariance()                   # np.ndarray (2, 2), m^2
    est.measurements                   # list[Bearing] kept (accepted) so far
    est.rejected                       # list[(Bearing, reason)] gated away
    est.ready                          # estimate/covariance are a real 2-D fix

``z_rad`` is a world-frame bearing (radians, CCW from east) taken from the sensor
position ``sensor_xy_m`` (x east, y north, metres): an (x, y) pair or any object with
``x_m``/``y_m`` attributes such as ``twin.devices.Pose``.  The bearing must already be
rotated into the world frame (antenna angle + heading).  ``ambiguous=True`` says the reading is
the symmetric-antenna pair {z, z + pi} (thesis section 5.1).

Before an estimator is ``ready`` (no prior and not yet two usable bearings, or
degenerate geometry) ``estimate()`` returns its best finite guess and ``covariance()``
a finite matrix with variance ``UNOBSERVED_VAR_M2`` along every unobservable
direction; nothing returns NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .measurement import DEFAULT_SIGMA_RAD, Bearing

#: Variance (m^2) reported along directions the measurements do not observe: a
#: (1000 km)^2 stand-in for "unbounded" that keeps downstream arithmetic finite.
UNOBSERVED_VAR_M2 = 1e12

#: Default innovation gate for the recursive filters: reject a bearing whose normalized
#: innovation squared y^2 / S exceeds the chi-square(1) 99.9 % quantile (3.29 sigma).
DEFAULT_GATE_NIS = 10.827566170662733

ESTIMATOR_NAMES = ("ekf", "batch", "mhekf", "gsf")


@dataclass(slots=True)
class UpdateResult:
    """Outcome of one ``update``.

    ``accepted`` is False only when the bearing was gated (or is unusable); ``reason``
    says why in words.  ``z_used_rad`` is the bearing actually applied (the forward
    half of an ambiguous pair for the EKF), ``innovation_rad`` the wrapped innovation
    y = z - h(s, x_hat) and ``nis`` = y^2 / S (Eq 3.8), both None where not defined
    (batch, buffering before initialization).
    """

    accepted: bool
    reason: str
    z_used_rad: float | None = None
    innovation_rad: float | None = None
    nis: float | None = None
    n_hypotheses: int = 1


@runtime_checkable
class BearingEstimator(Protocol):
    """What a controller may call on any estimator (see the module docstring)."""

    name: str
    measurements: list[Bearing]
    rejected: list[tuple[Bearing, str]]

    @property
    def ready(self) -> bool: ...

    def update(
        self,
        z_rad: float,
        sensor_xy_m,
        sigma_rad: float | None = None,
        ambiguous: bool = False,
    ) -> UpdateResult: ...

    def estimate(self) -> np.ndarray: ...

    def covariance(self) -> np.ndarray: ...


def check_prior(prior_mean, prior_cov) -> tuple[np.ndarray, np.ndarray] | None:
    """Validate a Gaussian prior (mean (2,) m, covariance (2, 2) m^2, symmetric
    positive definite).  Returns None when both are None; raises ValueError otherwise
    if they are inconsistent."""
    if prior_mean is None and prior_cov is None:
        return None
    if prior_mean is None or prior_cov is None:
        raise ValueError("prior_mean and prior_cov must be given together")
    m = np.asarray(prior_mean, dtype=float).reshape(-1)
    P = np.asarray(prior_cov, dtype=float)
    if P.shape == ():
        P = float(P) * np.eye(2)
    if m.shape != (2,) or P.shape != (2, 2):
        raise ValueError("prior_mean must have 2 elements and prior_cov shape (2, 2)")
    if not (np.all(np.isfinite(m)) and np.all(np.isfinite(P))):
        raise ValueError("prior must be finite")
    P = 0.5 * (P + P.T)
    if P[0, 0] <= 0.0 or P[0, 0] * P[1, 1] - P[0, 1] ** 2 <= 0.0:
        raise ValueError("prior_cov must be positive definite")
    return m.copy(), P


def sensor_xy(sensor_xy_m) -> tuple[float, float]:
    """(x_m, y_m) floats from a 2-sequence or an object with ``x_m``/``y_m``
    attributes (e.g. ``twin.devices.Pose``).  A 3-element pose array is refused so a
    heading is never silently dropped: pass ``pose[:2]`` and a world-frame bearing."""
    x = getattr(sensor_xy_m, "x_m", None)
    if x is not None:
        return float(x), float(sensor_xy_m.y_m)
    try:
        if len(sensor_xy_m) != 2:
            raise ValueError
        return float(sensor_xy_m[0]), float(sensor_xy_m[1])
    except (TypeError, ValueError):
        raise ValueError(
            "sensor_xy_m must be (x_m, y_m) or have x_m/y_m attributes; "
            "pass pose[:2] and a world-frame bearing"
        ) from None


def make_bearing(z_rad, sensor_xy_m, sigma_rad, ambiguous) -> Bearing:
    """Validate one bearing's inputs and build the record (raises ValueError)."""
    z = float(z_rad)
    sx, sy = sensor_xy(sensor_xy_m)
    sig = float(sigma_rad)
    if not (math.isfinite(z) and math.isfinite(sx) and math.isfinite(sy)):
        raise ValueError("bearing and sensor position must be finite")
    if not (sig > 0.0 and math.isfinite(sig)):
        raise ValueError("sigma_rad must be positive and finite")
    return Bearing(z, sx, sy, sig, bool(ambiguous))


def make_estimator(
    name: str,
    prior_mean=None,
    prior_cov=None,
    sigma_rad: float = DEFAULT_SIGMA_RAD,
    **params,
) -> BearingEstimator:
    """Build an estimator by name: ``ekf``, ``batch``, ``mhekf`` or ``gsf``.

    ``sigma_rad`` is the default bearing noise (per-update values override it);
    ``params`` go to the estimator's constructor (e.g. ``gate_nis``, ``max_hypotheses``,
    ``prune_weight``, ``merge_nis``, ``max_iter``).  Raises ValueError for an unknown
    name or parameter.
    """
    from .batch import BatchEstimator
    from .ekf import EKF
    from .mhekf import GaussianSumFilter, MultiHypothesisEKF

    classes = {
        "ekf": EKF,
        "batch": BatchEstimator,
        "mhekf": MultiHypothesisEKF,
        "gsf": GaussianSumFilter,
    }
    key = str(name).strip().lower()
    if key not in classes:
        raise ValueError(
            f"unknown estimator {name!r}; choose one of {', '.join(ESTIMATOR_NAMES)}"
        )
    try:
        return classes[key](
            prior_mean=prior_mean, prior_cov=prior_cov, sigma_rad=sigma_rad, **params
        )
    except TypeError as exc:  # unknown keyword: say which estimator refused it
        raise ValueError(f"estimator {key!r}: {exc}") from None

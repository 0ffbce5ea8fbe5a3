"""Bearing measurement model, angle arithmetic and the ambiguous bearing.

Conventions: angles in radians, mathematical convention (counter-clockwise from +x =
east); positions in local metres, x east, y north.  Wrapped angles lie in [-pi, pi).

Thesis references: the measurement model z = h(s, x) + eta (Eq 3.1) with
h(s, x) = atan2(x(2) - s(2), x(1) - s(1)) (Eq 3.2), its Jacobian (Eq 3.9-3.11), and the
ambiguous measurement {z, z + pi} split into a forward and a backward ray (section 5.1).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

TWO_PI = 2.0 * math.pi

#: Default bearing noise of the thesis' calibrated sensor: sigma = pi/12 = 15 deg (ch 3).
DEFAULT_SIGMA_RAD = math.pi / 12.0

#: Squared range below which a sensor is taken to coincide with the point (m^2).  The
#: bearing is undefined there; functions clamp r^2 to this value instead of dividing by 0.
MIN_RANGE2_M2 = 1e-18


class Bearing(NamedTuple):
    """One bearing measurement as an estimator keeps it (immutable).

    ``z_rad`` is the world-frame bearing (math convention) from the sensor at
    (``x_m``, ``y_m``) towards the target; ``sigma_rad`` its standard deviation;
    ``ambiguous`` marks a symmetric-antenna bearing where z + pi is equally valid.
    """

    z_rad: float
    x_m: float
    y_m: float
    sigma_rad: float
    ambiguous: bool = False

    @property
    def sensor_xy_m(self) -> np.ndarray:
        """Sensor position as an array of shape (2,), metres."""
        return np.array([self.x_m, self.y_m])


def wrap_angle(a):
    """Wrap angle(s) in radians to [-pi, pi).  Scalars give a float, arrays an array."""
    if isinstance(a, (float, int)):
        return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)
    a = np.asarray(a, dtype=float)
    return a - TWO_PI * np.floor((a + math.pi) / TWO_PI)


def angle_diff(a, b):
    """Residual a - b of two angles (radians), wrapped to [-pi, pi).

    This is the only correct innovation for bearings: z = pi - 0.01 and z_hat =
    -pi + 0.01 differ by -0.02 rad, not by 2*pi - 0.02.
    """
    if isinstance(a, (float, int)) and isinstance(b, (float, int)):
        return wrap_angle(float(a) - float(b))
    return wrap_angle(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))


def axial_diff(a, b):
    """Residual of a - b modulo pi, in [-pi/2, pi/2): the residual of an ambiguous
    bearing {a, a + pi} against b, i.e. the residual of its nearer half (section 5.1)."""
    d = angle_diff(a, b)
    return 0.5 * wrap_angle(2.0 * d)


def circular_mean(angles, weights=None) -> float:
    """Weighted mean direction of angles (radians): atan2(sum w sin, sum w cos).

    Raises ValueError when the mean direction is undefined (empty input, or the
    weighted unit vectors cancel, e.g. two opposite angles).
    """
    a = np.asarray(angles, dtype=float).ravel()
    if a.size == 0:
        raise ValueError("circular_mean of no angles")
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float).ravel()
    if w.shape != a.shape:
        raise ValueError("weights must have the same length as angles")
    c = float(np.dot(w, np.cos(a)))
    s = float(np.dot(w, np.sin(a)))
    scale = float(np.sum(np.abs(w)))
    if scale == 0.0 or math.hypot(c, s) <= 1e-12 * scale:
        raise ValueError("circular mean undefined: resultant vector is zero")
    return wrap_angle(math.atan2(s, c))


def circular_resultant_length(angles, weights=None) -> float:
    """Mean resultant length R in [0, 1] of angles (radians); 1 = all equal, 0 = spread."""
    a = np.asarray(angles, dtype=float).ravel()
    if a.size == 0:
        return 0.0
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float).ravel()
    total = float(np.sum(w))
    if total == 0.0:
        return 0.0
    return math.hypot(float(np.dot(w, np.cos(a))), float(np.dot(w, np.sin(a)))) / total


def bearing(sensor_xy_m, target_xy_m):
    """Measurement function h(s, x) = atan2(x2 - s2, x1 - s1), radians (Eq 3.2).

    Broadcasts: ``sensor_xy_m`` of shape (..., 2) against ``target_xy_m`` of shape
    (..., 2).  Returns a float for single points, otherwise an array.
    """
    s = np.asarray(sensor_xy_m, dtype=float)
    x = np.asarray(target_xy_m, dtype=float)
    if s.shape == (2,) and x.shape == (2,):
        return math.atan2(x[1] - s[1], x[0] - s[0])
    return np.arctan2(x[..., 1] - s[..., 1], x[..., 0] - s[..., 0])


def jacobian(sensor_xy_m, target_xy_m) -> np.ndarray:
    """Jacobian dh/dx of the bearing wrt the target position (Eq 3.9-3.10), 1/m.

    H = [(s2 - x2)/r^2, (x1 - s1)/r^2].  In the polar frame of Eq 3.11 (target at the
    origin, sensor at range r and angle alpha as seen from the target) this is
    (1/r) [sin alpha, -cos alpha]; the thesis writes the opposite sign, which is the
    same row for alpha measured from the sensor to the target and gives the same
    H^T H.  Returns shape (2,) for one sensor or (N, 2) for N sensors.  Coincident
    sensor and target are clamped to r^2 = MIN_RANGE2_M2 (finite, not NaN).
    """
    s = np.asarray(sensor_xy_m, dtype=float)
    x = np.asarray(target_xy_m, dtype=float)
    dx = x[..., 0] - s[..., 0]
    dy = x[..., 1] - s[..., 1]
    r2 = np.maximum(dx * dx + dy * dy, MIN_RANGE2_M2)
    return np.stack([-dy / r2, dx / r2], axis=-1)


def ambiguous_pair(z_rad: float) -> tuple[float, float]:
    """The two bearings {z, z + pi} an ambiguous (symmetric antenna) reading allows."""
    z = wrap_angle(float(z_rad))
    return z, wrap_angle(z + math.pi)


def split_ambiguous(z_rad: float, sensor_xy_m, reference_xy_m) -> tuple[float, float]:
    """Split the ambiguous bearing {z, z + pi} into (forward, backward) rays (sec 5.1).

    The forward ray is the half that deviates less from the expected bearing
    h(s, x_hat) towards ``reference_xy_m`` (the current estimate), i.e. the ray whose
    line passes closer to the estimate: |forward - h| <= pi/2 <= |backward - h|.
    Both are returned wrapped to [-pi, pi).
    """
    s = np.asarray(sensor_xy_m, dtype=float)
    ref = np.asarray(reference_xy_m, dtype=float)
    zhat = math.atan2(ref[1] - s[1], ref[0] - s[0])
    z = wrap_angle(float(z_rad))
    d = angle_diff(z, zhat)
    if abs(d) <= 0.5 * math.pi:
        return z, wrap_angle(z + math.pi)
    return wrap_angle(z + math.pi), z


def compass_deg_to_math_rad(bearing_deg):
    """Field bearing (degrees clockwise from true north) to math angle (radians, CCW
    from east), wrapped to [-pi, pi).  Used only at the CSV/user boundary."""
    if isinstance(bearing_deg, (float, int)):
        return wrap_angle(0.5 * math.pi - math.radians(bearing_deg))
    return wrap_angle(0.5 * math.pi - np.radians(np.asarray(bearing_deg, dtype=float)))


def math_rad_to_compass_deg(angle_rad):
    """Math angle (radians, CCW from east) to a field bearing in degrees clockwise from
    true north, in [0, 360)."""
    if isinstance(angle_rad, (float, int)):
        return (90.0 - math.degrees(angle_rad)) % 360.0
    return np.mod(90.0 - np.degrees(angle_rad), 360.0)

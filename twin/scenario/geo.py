"""Geodetic (WGS84 lat/lon) to local ENU metres about an origin, and back.

Exact: geodetic -> ECEF -> ENU on the WGS84 ellipsoid (heights taken as 0), so lake-sized
areas carry no projection error worth the name.
"""

from __future__ import annotations

import math

import numpy as np

_A = 6378137.0  # WGS84 semi-major axis, m
_F = 1 / 298.257223563
_E2 = _F * (2 - _F)


def _ecef(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = _A / np.sqrt(1 - _E2 * np.sin(lat) ** 2)
    return np.stack([n * np.cos(lat) * np.cos(lon), n * np.cos(lat) * np.sin(lon), n * (1 - _E2) * np.sin(lat)], -1)


def _rotation(lat0_deg: float, lon0_deg: float) -> np.ndarray:
    lat, lon = math.radians(lat0_deg), math.radians(lon0_deg)
    return np.array(
        [
            [-math.sin(lon), math.cos(lon), 0.0],
            [-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon), math.cos(lat)],
            [math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)],
        ]
    )


def latlon_to_enu(latlon_deg, origin_deg) -> np.ndarray:
    """(N, 2) [lat, lon] degrees -> (N, 2) [east, north] metres about ``origin_deg``."""
    ll = np.atleast_2d(np.asarray(latlon_deg, dtype=float))
    lat0, lon0 = origin_deg
    d = _ecef(ll[:, 0], ll[:, 1]) - _ecef(np.array([lat0]), np.array([lon0]))[0]
    return (d @ _rotation(lat0, lon0).T)[:, :2]


def enu_to_latlon(xy_m, origin_deg, iterations: int = 3) -> np.ndarray:
    """(N, 2) [east, north] metres -> (N, 2) [lat, lon] degrees (inverse of the above)."""
    xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
    lat0, lon0 = origin_deg
    m_per_deg_lat = 111132.954 - 559.822 * math.cos(2 * math.radians(lat0))
    m_per_deg_lon = 111412.84 * math.cos(math.radians(lat0))
    guess = np.column_stack([lat0 + xy[:, 1] / m_per_deg_lat, lon0 + xy[:, 0] / m_per_deg_lon])
    for _ in range(iterations):  # Newton-like refinement with the local scale
        err = latlon_to_enu(guess, origin_deg) - xy
        guess = guess - np.column_stack([err[:, 1] / m_per_deg_lat, err[:, 0] / m_per_deg_lon])
    return guess

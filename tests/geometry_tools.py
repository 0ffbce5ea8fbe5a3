"""Sensor geometries for the estimation tests."""

from __future__ import annotations

import math

import numpy as np


def ring(rng, center, n, r_lo=50.0, r_hi=200.0) -> np.ndarray:
    """``n`` sensor positions (n, 2) at random bearings and ranges in [r_lo, r_hi] m."""
    ang = rng.uniform(-math.pi, math.pi, n)
    r = rng.uniform(r_lo, r_hi, n)
    return np.asarray(center) + np.c_[r * np.cos(ang), r * np.sin(ang)]

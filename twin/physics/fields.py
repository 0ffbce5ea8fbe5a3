"""Spatially smooth Gaussian random fields over the lake plane (random Fourier features).

Used for what stays the same when a robot measures twice from the same spot but changes
when it moves: log-normal shadowing (``propagation``) and the multipath paths that bend
the antenna pattern (``antenna``). This is the "spatial consistency" device of stochastic
channel models (3GPP TR 38.901 section 7.6.3): correlated random variables over position.

A field is ``f(p) = sqrt(2/M) * sum_i cos(w_i . p + phi_i)`` with ``w_i ~ N(0, I / L^2)``
and ``phi_i ~ U(0, 2 pi)``: zero mean, unit variance, covariance ``exp(-r^2 / (2 L^2))``
for a correlation length ``L`` (m) (Rahimi & Recht 2007). Deterministic in its seed,
defined everywhere, evaluated elementwise for many fields and points: a point's value
does not depend on which other points are asked with it (a matrix product would: BLAS
kernels round differently for different batch sizes), so a pulse's shadowing and
multipath are the same however a robot's listening is cut into dwells.
"""

from __future__ import annotations

import math

import numpy as np


class GaussianFieldBank:
    """``n_fields`` independent unit-variance fields with correlation length ``corr_length_m``.

    ``seed`` is an int or a sequence of ints (``np.random.default_rng`` entropy).
    """

    def __init__(self, n_fields: int, corr_length_m: float, seed, n_features: int = 48) -> None:
        if corr_length_m <= 0:
            raise ValueError("corr_length_m must be positive")
        self.n_fields = int(n_fields)
        self.n_features = int(n_features)
        self.corr_length_m = float(corr_length_m)
        rng = np.random.default_rng(seed)
        m = self.n_fields * self.n_features
        self._w = rng.normal(0.0, 1.0 / self.corr_length_m, size=(m, 2))  # rad/m
        self._phi = rng.uniform(0.0, 2.0 * math.pi, size=m)
        self._scale = math.sqrt(2.0 / self.n_features)
        self._w0, self._w1 = self._w[:, 0].copy(), self._w[:, 1].copy()
        self._last_xy: tuple[float, float] | None = None
        self._last_value: np.ndarray | None = None

    def at(self, x_m: float, y_m: float) -> np.ndarray:
        """Values of all fields at one point: shape (n_fields,). The last point is cached
        (a robot dwelling in place asks the same point 24 times per bearing)."""
        key = (float(x_m), float(y_m))
        if key == self._last_xy:
            return self._last_value  # type: ignore[return-value]
        arg = self._w0 * key[0] + self._w1 * key[1] + self._phi
        val = np.cos(arg).reshape(self.n_fields, self.n_features).sum(axis=1) * self._scale
        self._last_xy, self._last_value = key, val
        return val

    def at_many(self, xy_m) -> np.ndarray:
        """Values at N points ``xy_m`` of shape (N, 2): shape (N, n_fields), each row
        bit for bit ``at`` of its point."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        arg = xy[:, :1] * self._w0 + xy[:, 1:] * self._w1 + self._phi
        return np.cos(arg).reshape(len(xy), self.n_fields, self.n_features).sum(axis=2) * self._scale


class FieldStack:
    """Several ``GaussianFieldBank``s evaluated in one product (same values as each alone)."""

    def __init__(self, banks: list[GaussianFieldBank]) -> None:
        self._banks = banks
        self._w = np.concatenate([b._w for b in banks])
        self._phi = np.concatenate([b._phi for b in banks])
        self._scale = np.concatenate([np.full(b.n_fields, b._scale) for b in banks])
        self._shape = [(b.n_fields, b.n_features) for b in banks]
        self._w0, self._w1 = self._w[:, 0].copy(), self._w[:, 1].copy()
        self._last_xy: tuple[float, float] | None = None
        self._last_value: list[np.ndarray] | None = None

    def _split(self, c: np.ndarray) -> list[np.ndarray]:
        out, i = [], 0
        for nf, nfeat in self._shape:
            m = nf * nfeat
            out.append(c[..., i:i + m].reshape(c.shape[:-1] + (nf, nfeat)).sum(axis=-1) * (2.0 / nfeat) ** 0.5)
            i += m
        return out

    def at(self, x_m: float, y_m: float) -> list[np.ndarray]:
        """Each bank's values at one point (cached for the last point)."""
        key = (float(x_m), float(y_m))
        if key != self._last_xy:
            c = np.cos(self._w0 * key[0] + self._w1 * key[1] + self._phi)
            self._last_xy, self._last_value = key, self._split(c)
        return self._last_value  # type: ignore[return-value]

    def at_many(self, xy_m) -> list[np.ndarray]:
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        return self._split(np.cos(xy[:, :1] * self._w0 + xy[:, 1:] * self._w1 + self._phi))

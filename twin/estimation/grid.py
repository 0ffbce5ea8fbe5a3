"""The exact posterior of a tag position from a Gaussian prior and bearings, on a grid
(thesis Eq 5.1, without the Gaussian approximation of the EKF or the Laplace
approximation of the batch fix).

Why: with a few ambiguous bearings the posterior is not Gaussian.  Two bearings from
nearby spots, each 1.5-2 sigma off, cross a few metres from the sensors; the batch
covariance there (linearized at the crossing, information 1/r^2) claims 3-4 m while
the likelihood along the two lines barely falls for tens of metres.  Measured on the
default scenario, such "bananas" were most of the fixes above NEES 13.8; the bearings
themselves follow the noise model (normalized sd 0.98, no |t| > 3 in 258).

``grid_posterior`` evaluates prior x likelihood on a square grid over the prior
(``extent_sigma`` prior standard deviations each side of its mean), then again on a
finer grid over the cells that hold the mass, and returns the posterior mean and
covariance (moments, m and m^2).  Each bearing's likelihood is the normal density of
the residual with variance sigma_s^2 + sigma_pos^2 / r^2 + sigma_c^2 at each cell (the
sensor position error at that cell's range, Lemma 5.1's sigma_s and a compass error);
an ambiguous bearing sums the densities of its two halves z and z + pi (Eq 5.1).  A
``support`` (a mask ``inside(X, Y) -> bool array``: the regions known to hold the tag,
e.g. ``lambda X, Y: shapely.contains_xy(regions, X, Y)``, or the disc of a simulation's
targets) restricts the prior to it: the Gaussian truncated there, or, without
``prior_cov``, uniform over it (the first grid then spans ``support_bounds``).  Cost:
O(cells x bearings), about 15 000 cells per pass, each bearing's terms evaluated with at most
three transcendental calls a cell (atan2 or atan, the log of the variance, an exp if ambiguous).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .batch import per_bearing


@dataclass
class GridPosterior:
    """Moments of the gridded posterior (m, m^2) and the grid's cell size (m)."""

    mean_xy_m: np.ndarray
    cov_m2: np.ndarray
    cell_m: float

    def second_moment_about(self, xy) -> np.ndarray:
        """E[(x - xy)(x - xy)^T]: the covariance a point estimate ``xy`` must report, m^2."""
        d = self.mean_xy_m - np.asarray(xy, dtype=float)
        return self.cov_m2 + np.outer(d, d)


def _on_cell(v: float, axis: np.ndarray) -> int:
    """Index of the grid coordinate exactly equal to ``v``, or -1."""
    k = int(np.searchsorted(axis, v))
    return k if k < len(axis) and axis[k] == v else -1


class _Prefixes:
    """The log posterior of a first grid after its prior and after each of its bearings,
    as evaluations on that grid left it, keyed by the grid and the bearings (in order),
    the least recently used dropped.

    A controller asks for the posterior again after every bearing, with the same prior
    (so the same first grid) and the bearings so far: the sum of the prior and the
    bearings it had already evaluated there, in the same order, is the same array, so
    only the new bearings are evaluated (bit for bit the same result).  An entry is used
    only for exactly its own grid and bearings, so callers in several threads at once
    can only drop each other's entries, never get a wrong one."""

    SIZE = 128  # arrays kept: 15 MB at most at the default 121 x 121 cells

    def __init__(self) -> None:
        self._held: dict[tuple[bytes, ...], np.ndarray] = {}

    def start(self, grid: bytes, keys: list[bytes]) -> tuple[int, np.ndarray | None]:
        """(k, lp): the log posterior after the prior and the first k of these bearings (the
        held array, read-only: copy it to add bearings), the largest k held, or (0, None)
        when not even the prior is held."""
        for k in range(len(keys), -1, -1):
            lp = self._held.pop((grid, *keys[:k]), None)
            if lp is not None:
                self._held[(grid, *keys[:k])] = lp  # most recently used last
                return k, lp
        return 0, None

    def keep(self, grid: bytes, keys: list[bytes], lp: np.ndarray, copy: bool = True) -> None:
        """Hold ``lp``, the log posterior after the prior and these bearings (itself, made
        read-only, with ``copy=False``: the caller adds nothing more to it)."""
        held = self._held
        if copy:
            lp = lp.copy()
        lp.flags.writeable = False
        held[(grid, *keys)] = lp
        try:
            while len(held) > self.SIZE:
                del held[next(iter(held))]
        except (RuntimeError, KeyError, StopIteration):  # another thread changed it meanwhile
            pass


_PREFIXES = _Prefixes()


def _log_post(xs, ys, z, S, var0, sp2, amb, m0, L0, support=None, grid_key=None) -> np.ndarray:
    """log prior + log likelihood (Eq 5.1) at every cell, up to a constant, bearing by
    bearing (arrays of one grid stay in cache).  The residual z_i - atan2(ey, ex),
    wrapped to (-pi, pi], is atan2 of the cross and dot products of the bearing's
    direction with the cell's offset; an ambiguous bearing's nearer half is
    atan(|cross| / |dot|) in [0, pi/2], its far half's residual pi - near.  On a cell
    that is the sensor itself the bearing's angle is atan2(0, 0) = 0 (the residual z).
    A bearing's offsets, like the prior's, are a row (x) and a column (y) of the grid,
    combined once per cell.  With ``grid_key`` (the grid and prior, no support) the prior and the bearings
    evaluated on that grid before, the same in the same order, are taken from
    ``_PREFIXES`` and what is evaluated here is kept there."""
    n = len(z)
    keys = [np.array([z[i], S[i, 0], S[i, 1], var0[i], sp2[i], amb[i]], dtype=float).tobytes() for i in range(n)] \
        if grid_key is not None else []
    start, lp = _PREFIXES.start(grid_key, keys) if grid_key is not None else (0, None)
    if lp is not None and start < n:
        lp = lp.copy()  # the held prefix stays as it is
    if lp is None:
        if L0 is None:  # a uniform prior on the support
            lp = np.zeros((len(ys), len(xs)))
        else:
            dx, dy = xs[None, :] - m0[0], ys[:, None] - m0[1]
            lp = -0.5 * (L0[0, 0] * dx * dx + 2.0 * L0[0, 1] * dx * dy + L0[1, 1] * dy * dy)
        if support is not None:
            lp = np.where(support(*np.meshgrid(xs, ys)), lp, -np.inf)
        if grid_key is not None:
            _PREFIXES.keep(grid_key, [], lp, copy=n > 0)
    cz, sz = np.cos(z), np.sin(z)
    for i in range(start, n):
        ex, ey = xs - S[i, 0], ys - S[i, 1]  # a row and a column of the cells' offsets
        cross = np.subtract.outer(cz[i] * ey, sz[i] * ex)  # -(r sin(z - theta))
        dot = np.add.outer(sz[i] * ey, cz[i] * ex)  # r cos(z - theta)
        if amb[i]:
            np.abs(cross, out=cross)
            np.abs(dot, out=dot)
            dot += 1e-300  # on the sensor itself: 0 / 1e-300 = 0, as atan2(0, 0)
            with np.errstate(over="ignore"):  # |dot| ~ 0 off the sensor: atan(inf) = pi / 2
                d = np.arctan(np.divide(cross, dot, out=cross), out=cross)
        else:
            np.negative(cross, out=cross)
            d = np.arctan2(cross, dot, out=cross)
        j, k = _on_cell(S[i, 1], ys), _on_cell(S[i, 0], xs)
        if j >= 0 and k >= 0:
            w = math.remainder(float(z[i]), 2.0 * math.pi)
            d[j, k] = min(abs(w), math.pi - abs(w)) if amb[i] else w
        if sp2[i] > 0.0:
            ex *= ex
            ey *= ey
            r2 = np.add.outer(ey, ex)
            np.maximum(r2, 1e-12, out=r2)
            var = np.divide(sp2[i], r2, out=r2)
            var += var0[i]
            lp -= 0.5 * np.log(var)
            iv = np.divide(1.0, var, out=var)
        else:  # a constant variance: its log is a constant, which the moments ignore
            iv = 1.0 / var0[i]
        if amb[i]:  # log(1 + exp(-(far^2 - near^2) / 2 var)), far^2 - near^2 = pi (pi - 2 near)
            e = (-0.5 * math.pi) * (math.pi - 2.0 * d)
            e *= iv
            np.exp(e, out=e)
            lp += e  # log1p(e) - e > -5e-19 for e <= 1e-9 (most cells: e underflows to 0)
            big = e > 1e-9
            if big.any():
                eb = e[big]
                lp[big] += np.log1p(eb) - eb
        d *= d
        d *= iv
        d *= 0.5
        lp -= d
        if grid_key is not None:
            _PREFIXES.keep(grid_key, keys[: i + 1], lp, copy=i + 1 < n)
    return lp


def _moments(xs, ys, lp, lp_max):
    """The normalized weights of the log posterior ``lp`` (its maximum ``lp_max``) on the
    grid ``xs`` x ``ys``, its mean and covariance (the coordinates a row and a column: the
    same values cell by cell as full grids)."""
    w = np.subtract(lp, lp_max)
    np.exp(w, out=w)
    w /= w.sum()
    X, Y = xs[None, :], ys[:, None]
    t = np.multiply(w, X)  # one scratch array for the products summed (the same values)
    mx = float(t.sum())
    my = float(np.multiply(w, Y, out=t).sum())
    dx, dy = X - mx, Y - my
    wx = w * dx
    cxy = np.multiply(wx, dy, out=t).sum()
    cxx = np.multiply(wx, dx, out=t).sum()
    np.multiply(w, dy, out=t)
    cyy = np.multiply(t, dy, out=t).sum()
    cov = np.array([[cxx, cxy], [cxy, cyy]])
    return w, np.array([mx, my]), cov


_PRIOR_GRIDS: dict[bytes, tuple] = {}  # _prior_grid's, by prior and grid
_PRIOR_GRIDS_SIZE = 64


def _prior_grid(m0: np.ndarray, P0: np.ndarray, extent_sigma: float, cells: int) -> tuple:
    """(L0, lo, hi, xs, ys, key) of a Gaussian prior (mean ``m0``, covariance ``P0``, m, m^2):
    its information, the first grid's corners (``extent_sigma`` of its major sd each side of
    the mean), coordinates and ``_PREFIXES`` key; kept (read-only) for the next call with
    the same prior, which a controller makes after each bearing."""
    k = m0.tobytes() + P0.tobytes() + np.array([extent_sigma, cells], dtype=float).tobytes()
    out = _PRIOR_GRIDS.get(k)
    if out is None:
        L0 = np.linalg.inv(0.5 * (P0 + P0.T))
        half = extent_sigma * math.sqrt(max(float(np.linalg.eigvalsh(P0)[-1]), 1e-12))
        lo, hi = m0 - half, m0 + half
        xs, ys = np.linspace(lo[0], hi[0], cells), np.linspace(lo[1], hi[1], cells)
        key = np.concatenate([lo, hi, m0, L0.reshape(-1), [cells]]).tobytes()
        for a in (L0, lo, hi, xs, ys):
            a.flags.writeable = False
        out = (L0, lo, hi, xs, ys, key)
        try:
            while len(_PRIOR_GRIDS) >= _PRIOR_GRIDS_SIZE:
                del _PRIOR_GRIDS[next(iter(_PRIOR_GRIDS))]
        except (RuntimeError, KeyError, StopIteration):  # another thread changed it meanwhile
            pass
        _PRIOR_GRIDS[k] = out
    return out


def grid_posterior(z_rad, sensors_xy_m, sigma_rad, *, prior_mean=None, prior_cov=None, ambiguous=True,
                   position_sigma_m=0.0, common_sigma_rad: float = 0.0, extent_sigma: float = 4.5, cells: int = 121,
                   passes: int = 3, support=None, support_bounds=None) -> GridPosterior:
    """Posterior mean and covariance of the position given bearings ``z_rad`` (N,) from
    ``sensors_xy_m`` (N, 2) and a Gaussian prior (``prior_mean``, ``prior_cov``), that
    prior truncated to ``support`` (a mask ``inside(X, Y)`` of arrays of m), or a uniform
    prior on ``support`` within ``support_bounds`` (xmin, ymin, xmax, ymax; no
    ``prior_cov``; module docstring).  ``sigma_rad``,
    ``ambiguous`` and ``position_sigma_m`` are scalars or (N,).  Each refining pass
    zooms onto the cells holding all but 1e-9 of the mass (plus a cell each side) while
    that window is less than half the previous one.  Raises ValueError for malformed input."""
    z = np.asarray(z_rad, dtype=float).reshape(-1)
    n = len(z)
    S = np.asarray(sensors_xy_m, dtype=float).reshape(n, 2)
    sig = per_bearing(sigma_rad, n, float)
    var0 = sig * sig + float(common_sigma_rad) ** 2
    sp = per_bearing(position_sigma_m, n, float)
    sp2 = sp * sp
    amb = per_bearing(ambiguous, n, bool)
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(S)) and np.all(sig > 0)):
        raise ValueError("bearings, sensors and sigma_rad must be finite (sigma > 0)")
    if prior_cov is None:
        if support is None or support_bounds is None:
            raise ValueError("grid_posterior needs prior_mean and prior_cov, or a support and its support_bounds")
        m0 = L0 = None
        b = np.asarray(support_bounds, dtype=float).reshape(4)
        if not (np.all(np.isfinite(b)) and b[2] > b[0] and b[3] > b[1]):
            raise ValueError("support_bounds must be finite (xmin, ymin, xmax, ymax) with xmax > xmin, ymax > ymin")
        pad = 0.5 * max(b[2] - b[0], b[3] - b[1]) / (cells - 1)  # half a cell beyond the support
        lo, hi = b[:2] - pad, b[2:] + pad
    else:
        m0 = np.asarray(prior_mean, dtype=float).reshape(2)
        P0 = np.asarray(prior_cov, dtype=float).reshape(2, 2)
        L0, lo, hi, xs0, ys0, key0 = _prior_grid(m0, P0, float(extent_sigma), int(cells))
    for k in range(passes):
        key = None
        if k == 0 and L0 is not None:  # the prior's grid: the same for the same prior
            xs, ys = xs0, ys0
            if support is None:
                key = key0
        else:
            xs, ys = np.linspace(lo[0], hi[0], cells), np.linspace(lo[1], hi[1], cells)
        lp = _log_post(xs, ys, z, S, var0, sp2, amb, m0, L0, support, key)
        lp_max = lp.max()
        if not np.isfinite(lp_max):
            raise ValueError("no grid cell lies inside the support")
        w, mean, cov = _moments(xs, ys, lp, lp_max)
        cell = max(xs[1] - xs[0], ys[1] - ys[0])
        held = w > 1e-9 * w.max()
        cols, rows = xs[held.any(axis=0)], ys[held.any(axis=1)]  # the held cells' x and y values
        nlo = np.array([cols.min(), rows.min()]) - cell
        nhi = np.array([cols.max(), rows.max()]) + cell
        if k + 1 == passes or np.max(nhi - nlo) > 0.5 * np.max(hi - lo):
            break
        lo, hi = nlo, nhi
    # the grid's own quantization: a cell-wide uniform adds cell^2 / 12 per axis
    cov = 0.5 * (cov + cov.T) + (cell * cell / 12.0) * np.eye(2)
    return GridPosterior(mean, cov, float(cell))

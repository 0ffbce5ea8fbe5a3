"""Loop antenna on the servo: gain against the angle to the tag, and the multipath that
bends the pattern where the robot stands.

Thesis ch 2, 5.1 and Fig 9.5b: the signal is strongest when the plane of the loop points
at the tag; the antenna is symmetric, so a sweep cannot tell bearing z from z + pi.

Pattern. A small loop's voltage for a plane wave arriving at angle ``phi`` from the loop
plane is ``cos(phi)`` (power cos^2: maximum in the plane, nulls along the axis, half
power at +-45 deg). Here ``s(phi) = sign(cos phi) |cos phi|^(q/2)`` with ``q`` set by
``beamwidth_deg`` (90 deg: q = 2, the small loop), mixed with an in-phase omnidirectional
"antenna effect" term ``b`` (feed imbalance) that gives the ``front_back_db`` ratio (0 dB
default: perfectly symmetric), and an incoherent floor ``null_depth_db`` below the peak
(25 dB default: imperfect balance and mechanics fill the nulls).

Multipath (``SiteMultipath``). What the loop sees is the direct wave plus K weaker waves
scattered by the surroundings (shore, reeds, ice ridges, the robot's own hull and mast),
each with a complex amplitude ``a_k`` and arrival direction ``theta_k``; the voltages
add coherently: ``V(alpha) = s(alpha - theta_0) + sum_k a_k s(alpha - theta_k)``. With a
symmetric loop this stays a figure-eight with period pi, but its maximum is pulled off the
true bearing and its nulls fill: the classic site error of loop direction finders. Each
path has the same amplitude ``|a_k| = sqrt(10^(power_ratio_db/10) / K)`` (total scattered
power ``power_ratio_db`` = -7.5 dB below the direct wave: Rician K = 7.5 dB, an assumption for
a low antenna over open water) and a phase uniform on the circle that turns over
``corr_length_m`` (3 m, half a wavelength at 49 MHz: the path difference changes as the
robot moves); directions are uniform on the circle and change over
``direction_corr_length_m`` (15 m, the distance to the scatterers). Both come from
spatially smooth random fields per tag, so repeated bearings from one spot share their
bias and bearings from places a few metres apart do not. For small scattering the peak
moves by about ``sum_k |a_k| cos(psi_k) sin(theta_k - theta_0)`` rad: a sum of K = 6
independent bounded terms, hence a near-Gaussian site error of std
``sqrt(10^(power_ratio_db/10)) / 2`` rad (12 deg at -7.5 dB), to which the RSSI noise of the
sweep adds (per-pulse fading, receiver noise: ``twin.bearing`` fits through it). This is
how sigma ~ 15 deg
(thesis ch 2, Fig 3.3) emerges here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .fields import FieldStack, GaussianFieldBank

FRONT_BACK_DB = 0.0
NULL_DEPTH_DB = 25.0
BEAMWIDTH_DEG = 90.0
MULTIPATH_PATHS = 6
MULTIPATH_POWER_RATIO_DB = -7.5
MULTIPATH_CORR_M = 3.0
MULTIPATH_DIRECTION_CORR_M = 15.0


@dataclass(frozen=True)
class LoopAntenna:
    """Directional loop: gain (dB) against ``phi`` = angle from the loop plane to the wave.

    ``peak_gain_dbi`` is the gain on the loop plane (the link budget's EIRP absorbs the
    loop's inefficiency, so 0 by default). ``multipath``: None keeps the site's scattered
    waves as they are (``SiteMultipath``, -7.5 dB); a number rescales them for this robot to
    that rms amplitude relative to the direct wave (scenario ``antenna.multipath``: its hull,
    mast and mount), 0 removes them.
    """

    front_back_db: float = FRONT_BACK_DB
    null_depth_db: float = NULL_DEPTH_DB
    beamwidth_deg: float = BEAMWIDTH_DEG
    peak_gain_dbi: float = 0.0
    multipath: float | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.beamwidth_deg < 180.0:
            raise ValueError("beamwidth_deg must be within (0, 180)")
        if self.front_back_db < 0 or self.null_depth_db <= 0:
            raise ValueError("front_back_db must be >= 0 and null_depth_db > 0")
        if self.front_back_db >= self.null_depth_db:
            raise ValueError("front_back_db must be below null_depth_db")
        if self.multipath is not None and self.multipath < 0:
            raise ValueError("multipath must be >= 0")
        q = math.log(0.5) / math.log(math.cos(math.radians(self.beamwidth_deg) / 2.0))
        fl = 10.0 ** (-self.null_depth_db / 10.0)
        b = 0.0
        if self.front_back_db > 0:  # omni term making gain(0) - gain(pi) = front_back_db, floor included
            vb = math.sqrt((10.0 ** (-self.front_back_db / 10.0) - fl) / (1.0 - fl))
            b = (1.0 - vb) / (1.0 + vb)
        object.__setattr__(self, "_q", q)
        object.__setattr__(self, "_cos_law", abs(q - 2.0) < 1e-12)
        object.__setattr__(self, "_floor", fl)
        object.__setattr__(self, "_b", b)

    def voltage(self, phi_rad) -> np.ndarray:
        """Relative voltage (real, 1 on the loop plane) for a wave at ``phi_rad`` from the plane."""
        c = np.cos(phi_rad)
        s = c if self._cos_law else np.sign(c) * np.abs(c) ** (self._q / 2.0)
        b = self._b
        return (s + b) / (1.0 + b) if b else s

    def gain_db(self, phi_rad) -> np.ndarray:
        """Free-field power gain (dBi) for a single wave at ``phi_rad`` from the loop plane."""
        v = self.voltage(phi_rad)
        fl = self._floor
        return 10.0 * np.log10((1.0 - fl) * v * v + fl) + self.peak_gain_dbi

    def gain_multipath_db(self, alpha_rad, theta_direct_rad: float, amps=None, thetas_rad=None) -> np.ndarray:
        """Power gain (dB, relative to the direct wave's power) of a loop whose plane points at
        world angle(s) ``alpha_rad``, with the direct wave from ``theta_direct_rad`` and
        scattered waves of complex relative amplitude ``amps`` from ``thetas_rad``, each of
        shape (K,), or (N, K) for one set per angle (a moving robot)."""
        alpha = np.asarray(alpha_rad, dtype=float)
        v0 = self.voltage(alpha - theta_direct_rad)
        fl = self._floor
        if amps is None or len(amps) == 0:
            return 10.0 * np.log10((1.0 - fl) * v0 * v0 + fl) + self.peak_gain_dbi
        amps = np.asarray(amps)
        vk = self.voltage(alpha[..., None] - np.asarray(thetas_rad))  # (N, K)
        v = v0 + np.sum(vk * amps, axis=-1)
        total = 1.0 + np.sum(amps.real**2 + amps.imag**2, axis=-1)
        p = (1.0 - fl) * (v.real**2 + v.imag**2) + fl * total
        return 10.0 * np.log10(p) + self.peak_gain_dbi


    def gain_bound_db(self, alpha_rad, theta_direct_rad, amp_sum: float, amp_power: float):
        """An upper bound (dB) of ``gain_multipath_db`` at loop angle(s) ``alpha_rad`` with
        ``amp_sum`` a bound of |sum_k a_k v(alpha - theta_k)| (sum_k |a_k| whatever the
        directions, since |v| <= 1) and ``amp_power`` = sum_k |a_k|^2:
        |V| <= |v(alpha - theta_0)| + amp_sum (plus 1e-9 dB for round-off)."""
        v0 = np.abs(self.voltage(np.asarray(alpha_rad, dtype=float) - theta_direct_rad)) + amp_sum
        fl = self._floor
        return 10.0 * np.log10((1.0 - fl) * v0 * v0 + fl * (1.0 + amp_power)) + (self.peak_gain_dbi + 1e-9)

    def gain_range_near_db(self, alpha_rad, theta_direct_rad, amp, near, err, amp_power):
        """Bounds ``(lo, hi)`` (dB) of ``gain_multipath_db`` at loop angles ``alpha_rad`` (N,)
        with the scattered waves (amplitude ``amp``, (N,)) known only approximately: ``near``
        (N, 4K) holds vectors p_k (real parts, then imaginary) whose angles are the waves'
        phases, then vectors q_k (the same) whose angles are their directions, every
        component within ``err`` (N,) of the exact one: a vector within d = sqrt(2) err of
        its approximation p', so its angle within asin(d / |p'|) of p''s (any when d >= |p'|)
        and its unit vector within the chord 2 sin(asin(d / |p'|) / 2) (2 at most), and so
        is the cosine of its angle from the loop plane: ||V| - |V'|| <= amp sum_k (dp_k +
        dq_k), V' the voltage of the approximate waves. Only for the cosine law (``beamwidth_deg`` 90, any omni term: a voltage
        1-Lipschitz in that cosine); 1e-9 dB either side for round-off."""
        if not self._cos_law:
            raise ValueError("gain_range_near_db needs the cosine law (beamwidth_deg 90)")
        alpha = np.asarray(alpha_rad, dtype=float)
        v = near.reshape(len(alpha), 2, 2, -1)  # (pulse, phases/directions, re/im, wave)
        r = np.maximum(np.hypot(v[:, :, 0], v[:, :, 1]), 1e-300)  # (N, 2, K); a vector at 0: no wave, slack 2
        x = np.minimum((math.sqrt(2.0) * err)[:, None, None] / r, 1.0)  # sin of the largest angle moved (1: any)
        chord = np.where(x < 1.0, x * np.sqrt(2.0 / (1.0 + np.sqrt(1.0 - x * x))), 2.0)  # 2 sin(asin(x) / 2)
        slack = amp * chord.sum(axis=(1, 2)) * (1.0 + 1e-9)
        c = (np.cos(alpha)[:, None] * v[:, 1, 0] + np.sin(alpha)[:, None] * v[:, 1, 1]) / r[:, 1]  # cos(alpha - th_k)
        b = self._b
        w = ((c + b) / (1.0 + b) if b else c) / r[:, 0]
        s = np.sum(w[:, None, :] * v[:, 0], axis=-1)  # amp (re, im) of sum_k e_k v_k, over amp
        mid = np.hypot(self.voltage(alpha - theta_direct_rad) + amp * s[:, 0], amp * s[:, 1])
        fl = self._floor
        floor = fl * (1.0 + amp_power)
        top, bottom = mid + slack, np.maximum(mid - slack, 0.0)
        return (10.0 * np.log10((1.0 - fl) * bottom * bottom + floor) + (self.peak_gain_dbi - 1e-9),
                10.0 * np.log10((1.0 - fl) * top * top + floor) + (self.peak_gain_dbi + 1e-9))

    def gain_at_db(self, alpha_rad: float, theta_direct_rad: float, amps=(), thetas_rad=()) -> float:
        """``gain_multipath_db`` for one loop angle, in plain floats (a dwell at rest: every
        pulse sees the same pattern point)."""
        return self.gains_at_db((alpha_rad,), (theta_direct_rad,), amps, thetas_rad)[0]

    def gains_at_db(self, alphas_rad, thetas_direct_rad, amps=(), thetas_rad=()) -> list[float]:
        """``gain_at_db`` at each of several loop angles ``alphas_rad`` with its own direct
        wave's direction ``thetas_direct_rad`` (rad, iterables of floats of one length) and
        the same scattered waves (a sweep at rest), in plain floats: each the same float as
        alone (the waves' power ``total`` is summed once, in the same order)."""
        b, fl = self._b, self._floor
        if self._cos_law and b == 0.0:  # the small loop, no omni term: the voltage is the cosine
            volt = math.cos
        else:
            half_q = self._q / 2.0

            def volt(phi: float) -> float:
                c = math.cos(phi)
                sv = c if self._cos_law else math.copysign(abs(c) ** half_q, c)
                return (sv + b) / (1.0 + b)

        waves, total = [], 1.0
        for a, th in zip(amps, thetas_rad):
            ar, ai = a.real, a.imag
            waves.append((ar, ai, th))
            total += ar * ar + ai * ai
        out, direct, floor, peak = [], 1.0 - fl, fl * total, self.peak_gain_dbi
        for alpha, theta in zip(alphas_rad, thetas_direct_rad):
            vr, vi = volt(alpha - theta), 0.0
            for ar, ai, th in waves:
                c = volt(alpha - th)
                vr += ar * c
                vi += ai * c
            out.append(10.0 * math.log10(direct * (vr * vr + vi * vi) + floor) + peak)
        return out


class SiteMultipath:
    """Scattered waves seen at each receiver position, for one tag (see module docstring).

    ``at(x, y)`` returns ``(amps, thetas)``: complex relative amplitudes (K,) and world
    arrival directions (K,) rad, deterministic in ``seed`` and smooth over position.
    """

    def __init__(self, n_paths: int = MULTIPATH_PATHS, power_ratio_db: float = MULTIPATH_POWER_RATIO_DB,
                 corr_length_m: float = MULTIPATH_CORR_M,
                 direction_corr_length_m: float = MULTIPATH_DIRECTION_CORR_M, seed=0) -> None:
        self.n_paths = int(n_paths)
        self.power_ratio_db = float(power_ratio_db)
        seed = list(seed) if isinstance(seed, (list, tuple)) else [int(seed)]
        self._amp = GaussianFieldBank(2 * self.n_paths, corr_length_m, seed + [1])
        self._dir = GaussianFieldBank(2 * self.n_paths, direction_corr_length_m, seed + [2])
        self._both = FieldStack([self._amp, self._dir])
        self._rho = math.sqrt(10.0 ** (self.power_ratio_db / 10.0) / max(self.n_paths, 1))
        self._last_key = self._last_list_key = None
        self._last = self._last_list = None

    @property
    def max_amplitude_sum(self) -> float:
        """Upper bound of sum_k |a_k| (every path the same amplitude)."""
        return self.n_paths * self._rho

    @property
    def rms_amplitude(self) -> float:
        """rms amplitude of all scattered waves together, relative to the direct wave."""
        return math.sqrt(10.0 ** (self.power_ratio_db / 10.0)) if self.n_paths else 0.0

    def at(self, x_m: float, y_m: float) -> tuple[np.ndarray, np.ndarray]:
        key = (float(x_m), float(y_m))
        if key == self._last_key:
            return self._last
        if self.n_paths == 0:
            out = (np.empty(0, complex), np.empty(0))
        else:
            g, d = self._both.at(x_m, y_m)
            phase = np.arctan2(g[self.n_paths:], g[: self.n_paths])
            out = (self._rho * np.exp(1j * phase), np.arctan2(d[self.n_paths:], d[: self.n_paths]))
        self._last_key, self._last = key, out
        return out

    def at_list(self, x_m: float, y_m: float) -> tuple[list, list]:
        """``at`` as Python lists (complex, float), cached: for ``LoopAntenna.gain_at_db``."""
        key = (float(x_m), float(y_m))
        if key != self._last_list_key:
            amps, th = self.at(x_m, y_m)
            self._last_list_key, self._last_list = key, (amps.tolist(), th.tolist())
        return self._last_list

    def at_many(self, xy_m) -> tuple[np.ndarray, np.ndarray]:
        """``at`` for N points (N, 2): amplitudes and directions of shape (N, K)."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        if self.n_paths == 0:
            return np.empty((len(xy), 0), complex), np.empty((len(xy), 0))
        g, d = self._both.at_many(xy)
        phase = np.arctan2(g[:, self.n_paths:], g[:, : self.n_paths])
        return self._rho * np.exp(1j * phase), np.arctan2(d[:, self.n_paths:], d[:, : self.n_paths])

    @classmethod
    def from_amplitude(cls, multipath: float, **kw) -> "SiteMultipath":
        """From the scenario's ``antenna.multipath``: rms relative amplitude of all the
        scattered waves together (0.42 = -7.5 dB, the default); 0 turns multipath off."""
        if multipath <= 0:
            return cls(n_paths=0, **kw)
        return cls(power_ratio_db=20.0 * math.log10(multipath), **kw)

"""GPS position error and compass heading error, sampled lazily at query times.

Position error (per axis, metres): first-order Gauss-Markov process, exactly discretized
for any step dt: ``e' = phi e + sigma sqrt(1 - phi^2) w``, ``phi = exp(-dt / tau)``, so its
statistics do not depend on how often it is queried. Default ``sigma_m = 2.5`` per axis:
2-D RMS 3.5 m and 86 % of fixes within 5 m, matching "accurate to within 5 meters due to
GPS error" (thesis 7.2.2). ``tau_s = 60``: correlation time of consumer L1 GPS error
(multipath, atmosphere), engineering assumption.

Dropouts: two-state continuous-time Markov chain (fix / no fix), fix lost at
``dropout_rate_per_h``, regained after exponential outages of mean ``dropout_mean_s``;
long-run no-fix fraction ``r m / (1 + r m)`` (r per second). Default 1 per hour, 20 s:
open water with a clear sky, occasionally degraded by cloud cover (thesis 9.x), assumption.
During an outage the pose dead-reckons (compass + speed on the boat, encoders on the
rover): the error starts from its value at loss of fix and drifts at a velocity drawn per
outage from N(0, drift_mps^2) per axis, so its spread grows linearly, ``drift_mps`` per
second (wind, current, wheel slip). A random walk in position would grow only as sqrt(t)
and has no m/s scale; a constant unknown velocity error is the dominant dead-reckoning
term over outages of seconds to minutes (engineering assumption). Default 0.1 m/s.

Heading error (radians): white Gaussian noise ``heading_sigma_rad`` (3 deg default, a
digital compass near motors) plus a slowly varying bias, Gauss-Markov with
``heading_bias_sigma_rad`` (2 deg) and ``heading_bias_tau_s`` (600 s): residual hard/soft
iron error that changes with electrical load and attitude (assumptions).

Query times of ``sample`` must be non-decreasing, and so must those of ``heading_error``
(each keeps its own state); repeating a time is allowed (same position error; a fresh
white heading noise). One ``numpy.random.Generator`` drives the model; same generator
state and same query times give the same outputs bit for bit. Its normal draws are taken
``NORMAL_BLOCK`` at a time (``_Normals``: the same numbers as one call each, in order);
before an exponential draw the generator is put back where single draws would have left it.
"""

from __future__ import annotations

import math

import numpy as np


#: Normal draws taken from the generator at once (a six-hour run takes about 30,000).
NORMAL_BLOCK = 256


class _Normals:
    """Standard normal draws of ``rng`` in order, drawn a block at a time (a numpy
    Generator's block of k normals is its next k single draws). ``sync()`` rewinds the
    generator to just after the draws handed out, so another kind of draw comes next in
    the same order as with single draws."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._buf: list[float] = []
        self._i = 0
        self._state = None  # the generator's state before the block in ``_buf``

    def __call__(self) -> float:
        if self._i >= len(self._buf):
            self._state = self.rng.bit_generator.state
            self._buf = self.rng.standard_normal(NORMAL_BLOCK).tolist()
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]

    def sync(self) -> None:
        if self._state is not None:
            self.rng.bit_generator.state = self._state
            if self._i:
                self.rng.standard_normal(self._i)
        self._buf, self._i, self._state = [], 0, None


class GpsErrorModel:
    """Stateful GPS + compass error of one robot; see the module docstring for the model."""

    def __init__(self, rng: np.random.Generator, sigma_m: float = 2.5, tau_s: float = 60.0,
                 dropout_rate_per_h: float = 1.0, dropout_mean_s: float = 20.0,
                 drift_mps: float = 0.1, heading_sigma_rad: float = math.radians(3.0),
                 heading_bias_sigma_rad: float = math.radians(2.0),
                 heading_bias_tau_s: float = 600.0, t0_s: float = 0.0,
                 start_with_fix: bool = True):
        if sigma_m < 0 or tau_s <= 0 or dropout_rate_per_h < 0 or dropout_mean_s <= 0:
            raise ValueError("sigma_m >= 0, tau_s > 0, dropout_rate_per_h >= 0, "
                             "dropout_mean_s > 0 required")
        self.rng = rng
        self._normal = _Normals(rng)
        self.sigma_m, self.tau_s = float(sigma_m), float(tau_s)
        self.dropout_rate_per_h, self.dropout_mean_s = float(dropout_rate_per_h), float(dropout_mean_s)
        self.drift_mps = float(drift_mps)
        self.heading_sigma_rad = float(heading_sigma_rad)
        self.heading_bias_sigma_rad = float(heading_bias_sigma_rad)
        self.heading_bias_tau_s = float(heading_bias_tau_s)
        n = self._normal
        self._t = float(t0_s)
        self._ex, self._ey = self.sigma_m * n(), self.sigma_m * n()  # stationary start
        self._fix = bool(start_with_fix)
        self._loss_t, self._loss_ex, self._loss_ey = self._t, self._ex, self._ey
        self._vx = self._vy = 0.0
        if not self._fix:
            self._vx, self._vy = self.drift_mps * n(), self.drift_mps * n()
        self._next_switch = self._t + self._holding()
        self._th = float(t0_s)
        self._bias = self.heading_bias_sigma_rad * n()

    # ------------------------------------------------------------------ internals
    def _holding(self) -> float:
        """Time to the next fix/no-fix switch from the current state, seconds."""
        self._normal.sync()
        if self._fix:
            rate = self.dropout_rate_per_h / 3600.0
            return self.rng.exponential(1.0 / rate) if rate > 0 else math.inf
        return self.rng.exponential(self.dropout_mean_s)

    def _advance(self, t: float) -> None:
        dt = t - self._t
        if dt > 0.0:
            phi = math.exp(-dt / self.tau_s)
            q = self.sigma_m * math.sqrt(-math.expm1(-2.0 * dt / self.tau_s))
            n = self._normal
            self._ex = phi * self._ex + q * n()
            self._ey = phi * self._ey + q * n()
            self._t = t

    # ------------------------------------------------------------------ API
    def sample(self, t_s: float) -> tuple[float, float, bool]:
        """Position error (ex_m, ey_m) of the robot's estimate at ``t_s``, and whether
        the receiver has a fix. ``t_s`` must not decrease between calls."""
        t = float(t_s)
        if t < self._t:
            raise ValueError(f"GPS query times must not decrease: {t} < {self._t}")
        while self._next_switch <= t:
            ts = self._next_switch
            self._advance(ts)
            if self._fix:  # fix lost: dead-reckon from here
                self._fix = False
                self._loss_t, self._loss_ex, self._loss_ey = ts, self._ex, self._ey
                n = self._normal
                self._vx, self._vy = self.drift_mps * n(), self.drift_mps * n()
            else:
                self._fix = True
            self._next_switch = ts + self._holding()
        self._advance(t)
        if self._fix:
            return self._ex, self._ey, True
        el = t - self._loss_t
        return self._loss_ex + self._vx * el, self._loss_ey + self._vy * el, False

    def sample_many(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``sample`` at each of the non-decreasing times ``t_s``: (ex, ey, fix) arrays."""
        out = [self.sample(t) for t in np.asarray(t_s, dtype=float).ravel()]
        if not out:
            return np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool)
        ex, ey, fix = zip(*out)
        return np.array(ex), np.array(ey), np.array(fix, dtype=bool)

    def heading_error(self, t_s: float) -> float:
        """Compass heading error, radians (bias + white noise), at ``t_s`` (non-decreasing)."""
        t = float(t_s)
        if t < self._th:
            raise ValueError(f"heading query times must not decrease: {t} < {self._th}")
        dt = t - self._th
        n = self._normal
        if dt > 0.0:
            phi = math.exp(-dt / self.heading_bias_tau_s)
            q = self.heading_bias_sigma_rad * math.sqrt(-math.expm1(-2.0 * dt / self.heading_bias_tau_s))
            self._bias = phi * self._bias + q * n()
            self._th = t
        return self._bias + self.heading_sigma_rad * n()

    def sample_headings(self, times_s) -> list[tuple[float, float, bool, float]]:
        """``(*sample(t), heading_error(t))`` at each of the non-decreasing ``times_s``, in
        that order (a grid of knots, ``twin.sim.gps``): the same draws and floats as the
        calls one by one, in one loop (the exponentials of a repeated step are reused)."""
        out = []
        n = self._normal
        tau, sig = self.tau_s, self.sigma_m
        htau, hsig, wsig = self.heading_bias_tau_s, self.heading_bias_sigma_rad, self.heading_sigma_rad
        dt_p = dt_h = None
        phi = q = hphi = hq = 0.0
        times = [float(t) for t in times_s]
        j, m = 0, len(times)
        while j < m:
            if self._fix and self._t == self._th:
                # a run of common knots (a fix, a step > 0 shared by both clocks, before the next
                # switch, four normals each left in the block): the same arithmetic and draws in
                # the same order as below, the state in locals until the run ends
                buf, i = n._buf, n._i
                k = min((len(buf) - i) // 4, m - j)
                if k:
                    tp, nxt = self._t, self._next_switch
                    ex, ey, bias = self._ex, self._ey, self._bias
                    c0 = len(out)
                    w = iter(buf[i:i + 4 * k])
                    for t, w0, w1, w2, w3 in zip(times[j:j + k], w, w, w, w):
                        if not tp < t < nxt:
                            break
                        dt = t - tp
                        if dt != dt_p or dt != dt_h:
                            dt_p = dt_h = dt
                            phi, q = math.exp(-dt / tau), sig * math.sqrt(-math.expm1(-2.0 * dt / tau))
                            hphi, hq = math.exp(-dt / htau), hsig * math.sqrt(-math.expm1(-2.0 * dt / htau))
                        ex = phi * ex + q * w0
                        ey = phi * ey + q * w1
                        bias = hphi * bias + hq * w2
                        out.append((ex, ey, True, bias + wsig * w3))
                        tp = t
                    c = len(out) - c0
                    if c:
                        self._ex, self._ey, self._bias, self._t, self._th = ex, ey, bias, tp, tp
                        n._i = i + 4 * c
                        j += c
                        continue
            t = times[j]
            j += 1
            if t < self._t or t < self._th or self._next_switch <= t:
                ex, ey, fix = self.sample(t)  # a fix lost or regained (or a bad time): the general path
            else:
                dt = t - self._t
                if dt > 0.0:
                    if dt != dt_p:
                        dt_p, phi = dt, math.exp(-dt / tau)
                        q = sig * math.sqrt(-math.expm1(-2.0 * dt / tau))
                    self._ex = phi * self._ex + q * n()
                    self._ey = phi * self._ey + q * n()
                    self._t = t
                if self._fix:
                    ex, ey, fix = self._ex, self._ey, True
                else:
                    el = t - self._loss_t
                    ex, ey, fix = self._loss_ex + self._vx * el, self._loss_ey + self._vy * el, False
            if t < self._th:
                raise ValueError(f"heading query times must not decrease: {t} < {self._th}")
            dt = t - self._th
            if dt > 0.0:
                if dt != dt_h:
                    dt_h, hphi = dt, math.exp(-dt / htau)
                    hq = hsig * math.sqrt(-math.expm1(-2.0 * dt / htau))
                self._bias = hphi * self._bias + hq * n()
                self._th = t
            out.append((float(ex), float(ey), bool(fix), float(self._bias + wsig * n())))
        return out

    @property
    def no_fix_fraction(self) -> float:
        """Long-run fraction of time without a fix, ``r m / (1 + r m)``."""
        rm = self.dropout_rate_per_h / 3600.0 * self.dropout_mean_s
        return rm / (1.0 + rm)

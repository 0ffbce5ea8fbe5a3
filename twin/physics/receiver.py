"""Receiver: from the true received power of each pulse to the RSSI the laptop sees.

Thesis ch 2: a SignalHound BB60A real-time spectrum analyser on the antenna, a known
frequency list per lake (10-20 tags), a detection is a non-zero RSSI; 8.3: about 0.03 s
to sample a frequency. Defaults (engineering assumptions, BB60A-class):

* ``noise_floor_dbm`` -125 dBm: the noise in the ~1 kHz resolution bandwidth that a
  20 ms pulse with some kHz of tag drift is measured in. The BB60A's displayed average
  noise level is about -155 dBm/Hz (-125 dBm in 1 kHz), and at 49 MHz the rural man-made
  and galactic noise the antenna picks up (ITU-R P.372, ~20 dB above kTB = -144 dBm in
  1 kHz) lands at the same -125 dBm.
* ``threshold_db`` 6 dB: a pulse counts when its measured power exceeds the floor by this.
* ``rssi_noise_db`` 1.5 dB: std of the measured level of a short pulse (analyser sweep
  timing, bin straddling), applied in dB to the pulse's power before the floor is added.
* ``miss_prob`` 0.05: pulses lost to interference, the analyser's own gaps, drive noise.
* ``quantization_db`` 0.1 dB: RSSI resolution reported.
* ``tune_s`` 0.03 s: retune and settle before each dwell (thesis 8.3).
* ``bandwidth_khz`` 5 kHz: a tag is heard when its frequency is within +-2.5 kHz of the
  tuned one (tags on a 10 kHz raster never overlap).
* ``false_alarm_rate_hz`` 0.002: spurious pulses just above the threshold while dwelling
  (interference; thesis 8.4 saw a whole false "tag" at 48999 kHz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NOISE_FLOOR_DBM = -125.0
THRESHOLD_DB = 6.0
RSSI_NOISE_DB = 1.5
MISS_PROB = 0.05
QUANTIZATION_DB = 0.1
TUNE_S = 0.03
BANDWIDTH_KHZ = 5.0
FALSE_ALARM_RATE_HZ = 0.002


def receive(rssi_true_dbm, rng: np.random.Generator, noise_floor_dbm: float = NOISE_FLOOR_DBM,
            threshold_db: float = THRESHOLD_DB, miss_prob: float = MISS_PROB,
            rssi_noise_db: float = RSSI_NOISE_DB, quantization_db: float = QUANTIZATION_DB):
    """Measure pulses of true power ``rssi_true_dbm`` (array, dBm at the antenna port).

    Returns ``(rssi_dbm, kept)``: the measured RSSI of the detected pulses only (misses
    removed), and the boolean mask over the input saying which were detected.
    measured = 10 log10(S 10^(e/10) + N), e ~ N(0, rssi_noise_db), quantised: the level
    error scales the pulse's power (sweep timing, bin straddling), the floor stays put, so
    noise alone never crosses the threshold (spurious pulses are ``false_alarms``'s job).
    Detected when measured >= noise floor + threshold and the pulse is not lost
    (probability ``miss_prob``).
    """
    s = np.asarray(rssi_true_dbm, dtype=float)
    n = s.size
    if n == 0:
        return np.empty(0), np.zeros(0, dtype=bool)
    e, u = receiver_draws(rng, n, rssi_noise_db, miss_prob)
    return receive_drawn(s, e, u, noise_floor_dbm, threshold_db, miss_prob, quantization_db)


def receiver_draws(rng: np.random.Generator, n: int, rssi_noise_db: float = RSSI_NOISE_DB,
                   miss_prob: float = MISS_PROB):
    """The draws ``receive`` takes for ``n`` pulses, in its order: the level errors (dB,
    N(0, ``rssi_noise_db``)) and the uniforms of the misses, each None when its
    parameter is 0 (no draw)."""
    e = rng.normal(0.0, rssi_noise_db, n) if rssi_noise_db > 0 else None
    u = rng.random(n) if miss_prob > 0 else None
    return e, u


def receive_drawn(s: np.ndarray, e, u, noise_floor_dbm: float = NOISE_FLOOR_DBM, threshold_db: float = THRESHOLD_DB,
                  miss_prob: float = MISS_PROB, quantization_db: float = QUANTIZATION_DB):
    """``receive`` of true powers ``s`` (dBm, array) with its draws ``(e, u)`` already
    taken (``receiver_draws``): the same ``(rssi_dbm of detected, kept mask)``."""
    if e is not None:
        s = s + e
    meas = 10.0 * np.log10(10.0 ** (s * 0.1) + 10.0 ** (noise_floor_dbm * 0.1))
    kept = meas >= noise_floor_dbm + threshold_db
    if u is not None:
        kept &= u >= miss_prob
    out = meas[kept]
    if quantization_db > 0:
        out = np.round(out / quantization_db) * quantization_db
    return out, kept


@dataclass(frozen=True)
class ReceiverModel:
    """The receiver's parameters, with the dwell bookkeeping of a simulated listen."""

    noise_floor_dbm: float = NOISE_FLOOR_DBM
    threshold_db: float = THRESHOLD_DB
    miss_prob: float = MISS_PROB
    rssi_noise_db: float = RSSI_NOISE_DB
    quantization_db: float = QUANTIZATION_DB
    tune_s: float = TUNE_S
    bandwidth_khz: float = BANDWIDTH_KHZ
    false_alarm_rate_hz: float = FALSE_ALARM_RATE_HZ

    def measure(self, rssi_true_dbm, rng: np.random.Generator):
        """``receive`` with these parameters: ``(rssi_dbm of detected, kept mask)``."""
        return receive(rssi_true_dbm, rng, self.noise_floor_dbm, self.threshold_db, self.miss_prob,
                       self.rssi_noise_db, self.quantization_db)

    def draws(self, rng: np.random.Generator, n: int):
        """``receiver_draws`` with these parameters: ``(level errors dB or None, miss
        uniforms or None)``, the draws ``measure`` would take for ``n`` pulses."""
        return receiver_draws(rng, n, self.rssi_noise_db, self.miss_prob)

    def measure_drawn(self, rssi_true_dbm: np.ndarray, e, u):
        """``measure`` with its draws already taken (``draws``), bit for bit."""
        return receive_drawn(rssi_true_dbm, e, u, self.noise_floor_dbm, self.threshold_db, self.miss_prob,
                             self.quantization_db)

    def may_detect(self, bound_dbm: np.ndarray, e, u) -> np.ndarray:
        """Which pulses ``measure_drawn`` might keep, given an upper bound of each one's
        true power (dBm, array) and the draws ``(e, u)``: not missed, and the bound plus
        the level error at least the detectable power ``audible_above_dbm(0)`` less
        1e-6 dB (round-off of the measured level is about 1e-14 dB). A pulse left out is
        never kept, whatever its true power below the bound."""
        level = bound_dbm if e is None else bound_dbm + e
        need = self.audible_above_dbm(0.0)
        out = level >= need - 1e-6 if math.isfinite(need) else np.ones(level.shape, dtype=bool)
        if u is not None:
            out &= u >= self.miss_prob
        return out

    def settled(self, lo_dbm: np.ndarray, hi_dbm: np.ndarray, e, u) -> np.ndarray:
        """Which pulses ``measure_drawn`` (draws ``(e, u)``) measures the same, kept or not
        and at the same quantized RSSI, whatever their true power within ``[lo_dbm,
        hi_dbm]``: the measured level is monotone in the power, so its bounds (1e-9 dB
        wider, for round-off) on the same side of the threshold and in the same
        quantization step settle it; a missed pulse is never kept."""
        if e is not None:
            lo_dbm, hi_dbm = lo_dbm + e, hi_dbm + e
        floor = 10.0 ** (self.noise_floor_dbm * 0.1)
        m_lo = 10.0 * np.log10(10.0 ** (lo_dbm * 0.1) + floor) - 1e-9
        m_hi = 10.0 * np.log10(10.0 ** (hi_dbm * 0.1) + floor) + 1e-9
        need = self.noise_floor_dbm + self.threshold_db
        kept = m_lo >= need
        out = kept == (m_hi >= need)
        q = self.quantization_db
        out &= (~kept | (np.round(m_lo / q) == np.round(m_hi / q))) if q > 0 else ~kept
        if u is not None:
            out |= u < self.miss_prob
        return out

    def hears(self, tuned_mhz: float, tag_mhz: float) -> bool:
        """Is a tag on ``tag_mhz`` inside the passband when tuned to ``tuned_mhz``?"""
        return abs(tuned_mhz - tag_mhz) * 1000.0 <= self.bandwidth_khz / 2.0

    def window(self, t_s: float, dwell_s: float) -> tuple[float, float]:
        """The listening window ``[t0, t1)`` of a listen called at ``t_s``: tune, then dwell.
        The call takes ``tune_s + dwell_s``."""
        t0 = t_s + self.tune_s
        return t0, t0 + dwell_s

    def scan_windows(self, frequencies_mhz, dwell_s: float, t_s: float) -> list[tuple[float, float, float]]:
        """Scanning a frequency list from ``t_s``: ``[(frequency_mhz, t0, t1), ...]``."""
        out = []
        t = t_s
        for f in frequencies_mhz:
            t0, t1 = self.window(t, dwell_s)
            out.append((float(f), t0, t1))
            t = t1
        return out

    def false_alarms(self, t0: float, t1: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Spurious pulses in ``[t0, t1)``: Poisson times, RSSI just over the threshold
        (exponential excess, 2 dB mean). Returns ``(t_s, rssi_dbm)``."""
        if self.false_alarm_rate_hz <= 0 or t1 <= t0:
            return np.empty(0), np.empty(0)
        n = rng.poisson(self.false_alarm_rate_hz * (t1 - t0))
        if n == 0:
            return np.empty(0), np.empty(0)
        t = np.sort(rng.uniform(t0, t1, n))
        rssi = self.noise_floor_dbm + self.threshold_db + rng.exponential(2.0, n)
        if self.quantization_db > 0:
            rssi = np.round(rssi / self.quantization_db) * self.quantization_db
        return t, rssi

    def audible_above_dbm(self, sigmas: float = 7.0) -> float:
        """True pulse power (dBm) below which a pulse is never detected, but for a level
        error beyond ``sigmas`` standard deviations (probability < 1e-11 at 7): the
        shortcut that lets a dwell skip tags far out of range."""
        excess = 10.0 * math.log10(10.0 ** (self.threshold_db / 10.0) - 1.0) if self.threshold_db > 0 else -math.inf
        return self.noise_floor_dbm + excess - sigmas * self.rssi_noise_db

    def detection_probability(self, rssi_true_dbm, other_sigma_db: float = 0.0):
        """Probability a pulse of median true power ``rssi_true_dbm`` is detected, with
        extra Gaussian dB spread ``other_sigma_db`` (shadowing, fading) on the signal."""
        s = np.asarray(rssi_true_dbm, dtype=float)
        need = self.audible_above_dbm(0.0)
        sd = math.hypot(self.rssi_noise_db, other_sigma_db)
        x = (s - need) / max(sd, 1e-9)
        phi = 0.5 * (1.0 + np.vectorize(math.erf)(x / math.sqrt(2.0)))
        return (1.0 - self.miss_prob) * phi

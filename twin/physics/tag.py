"""Tag transmitter: when a tag pulses, and on which frequency.

Thesis ch 2 and Fig 9.5a: ATS tags in the 48-50 MHz band emit an uncoded pulse at about
1.1 Hz, each tag on its own frequency, 10-20 tags a lake. Pulse width (~20 ms) and a
small period jitter are engineering assumptions for ATS-like VHF fish tags.

Pulses are not simulated one event each: a receiver dwelling on a window asks
``TagSchedule.pulse_times(t0, t1)`` and gets every pulse of the window at once.
"""

from __future__ import annotations

import math

import numpy as np

from twin.physics import seedseq

PULSE_RATE_HZ = 1.1  # thesis ch 2
BAND_MHZ = (48.0, 50.0)  # thesis ch 2
_NONE = np.empty(0)
_NONE.flags.writeable = False


def _words(n: int) -> list[int]:
    """The uint32 words numpy's ``SeedSequence`` makes of a non-negative int (least
    significant first; 0 is one word): ``[seed, b]`` as entropy is ``_words(seed) + _words(b)``."""
    if n < 0:
        raise ValueError("a seed must be non-negative")
    out = [n & 0xFFFFFFFF]
    n >>= 32
    while n:
        out.append(n & 0xFFFFFFFF)
        n >>= 32
    return out


class TagSchedule:
    """Pulse start times of one tag: ``phase_s + k * period_s + jitter_k`` for k = 0, 1, ...

    ``jitter_k`` is uniform in ``[-jitter_s, +jitter_s]``, drawn in blocks of ``block``
    pulses from ``np.random.default_rng([seed, block_index])`` (counter-based), so the
    times do not depend on which windows were asked before, nor in which order. The tag
    is on from t = 0: no pulse index below 0.

    A pulse belongs to a window ``[t0, t1)`` when it overlaps it: ``start < t1`` and
    ``start + width_s > t0``; the time reported is the pulse's start (which may lie up to
    ``width_s`` before ``t0``).
    """

    def __init__(self, period_s: float = 1.0 / PULSE_RATE_HZ, jitter_s: float = 0.02,
                 width_s: float = 0.02, phase_s: float = 0.0, seed: int = 0,
                 block: int = 512) -> None:
        if period_s <= 0 or width_s <= 0:
            raise ValueError("period_s and width_s must be positive")
        if not 0 <= jitter_s < period_s / 2:
            raise ValueError("jitter_s must be within [0, period_s / 2)")
        self.period_s = float(period_s)
        self.jitter_s = float(jitter_s)
        self.width_s = float(width_s)
        self.phase_s = float(phase_s)
        self.seed = int(seed)
        self.block = int(block)
        self._cache: dict[int, np.ndarray] = {}

    def __repr__(self) -> str:
        return (f"TagSchedule(period_s={self.period_s:g}, jitter_s={self.jitter_s:g}, "
                f"width_s={self.width_s:g}, phase_s={self.phase_s:g}, seed={self.seed})")

    def _block(self, b: int) -> np.ndarray:
        """The start times (s, read-only) of pulses ``b * block`` to ``(b + 1) * block - 1`` (cached)."""
        starts = self._cache.get(b)
        if starts is None:
            if len(self._cache) > 64:  # a mission moves forward in time: keep it small
                self._cache.clear()
            starts = np.arange(b * self.block, (b + 1) * self.block, dtype=float)  # k, then in place:
            starts *= self.period_s
            starts += self.phase_s  # phase_s + k period_s
            starts += self._jitter(b)
            starts.flags.writeable = False  # pulse_times hands out views of it
            self._cache[b] = starts
        return starts

    def _jitter(self, b: int) -> np.ndarray:
        """Block ``b``'s jitters (s): ``np.random.default_rng([seed, b]).uniform(-jitter_s,
        jitter_s, block)``, by ``seedseq.generator`` (half the instructions) when this numpy
        seeds as it does."""
        words = np.array(_words(self.seed) + _words(b), dtype=np.uint32)  # the entropy of [seed, b]
        rng = seedseq.generator(words) if seedseq.seeding_is_numpys() else np.random.default_rng(words)
        return rng.uniform(-self.jitter_s, self.jitter_s, self.block)

    def pulse_times(self, t0: float, t1: float) -> np.ndarray:
        """Start times (s, sorted) of the pulses overlapping ``[t0, t1)`` (read-only: within one
        jitter block, a view of it). The starts increase (``jitter_s < period_s / 2``) and
        so do the ends: the window's pulses are a run of the few candidates."""
        if t1 <= t0:
            return _NONE
        p, w, j, ph = self.period_s, self.width_s, self.jitter_s, self.phase_s
        k_lo = math.floor((t0 - w - j - ph) / p)
        if k_lo < 0:
            k_lo = 0
        k_hi = math.ceil((t1 + j - ph) / p)
        if k_hi < k_lo:
            return _NONE
        n = self.block
        b_lo, b_hi = k_lo // n, k_hi // n
        if b_lo == b_hi:  # a few candidates, in plain floats (the same comparisons as the arrays')
            arr = self._cache.get(b_lo)
            if arr is None:
                arr = self._block(b_lo)
            lo = k_lo - b_lo * n
            cand = arr[lo: k_hi - b_lo * n + 1].tolist()
            i, m = 0, len(cand)
            while i < m and cand[i] + w <= t0:
                i += 1
            e = i
            while e < m and cand[e] < t1:
                e += 1
            return arr[lo + i: lo + e]
        starts = np.concatenate([self._block(b) for b in range(b_lo, b_hi + 1)])
        starts = starts[k_lo - b_lo * n: k_hi - b_lo * n + 1]
        return starts[(starts < t1) & (starts + self.width_s > t0)]

    def count(self, t0: float, t1: float) -> int:
        """Number of pulses overlapping ``[t0, t1)``."""
        return int(self.pulse_times(t0, t1).size)


def unique_frequencies(n: int, rng: np.random.Generator, band_mhz: tuple[float, float] = BAND_MHZ,
                       spacing_khz: float = 10.0) -> np.ndarray:
    """``n`` distinct tag frequencies (MHz) on a ``spacing_khz`` raster in ``band_mhz``,
    drawn without replacement (thesis: each tag has its own frequency, 48-50 MHz)."""
    lo, hi = band_mhz
    slots = int(math.floor((hi - lo) * 1000.0 / spacing_khz)) + 1
    if n > slots:
        raise ValueError(f"{n} tags do not fit in {slots} channels of {spacing_khz:g} kHz")
    idx = np.sort(rng.choice(slots, size=n, replace=False))
    return np.round(lo + idx * spacing_khz / 1000.0, 6)

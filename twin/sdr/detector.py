"""Tag pulses from complex baseband samples: channelize, adaptive floor, SNR and width tests.

One tuning of an SDR (2.4 MS/s: about 2 MHz usable) covers several tags of a 48-50 MHz
list. The band is cut into ``bin_hz`` wide bins by a short-time Fourier transform (Hann
window, frames of ``L = fs / bin_hz`` samples, no overlap: one frame per 1 ms at 1 kHz;
only the channels' bins are computed, as one matrix product, or by the FFT when many);
a tag's channel is the sum of the bins within ``bandwidth_khz / 2`` of its frequency
(tag drift and the SDR's own frequency error fit in it), normalised so that the channel
reads the power (full-scale units, FS^2) of what lies in it (Parseval):

    P_c[k] = sum_{b in c} |X_k[b]|^2 / (L sum_n w_n^2)

A CW tone of amplitude A in the channel reads A^2 wherever it sits; white noise of power
sigma^2 per sample reads sigma^2 B / fs (B: the channel's bins times ``bin_hz``).

Detection, per channel:

* ``S[k]``: the mean of ``P`` over the tag's pulse width (``w`` frames from frame k):
  the incoherent matched filter of a keyed carrier of that width;
* noise floor ``N``: medians of ``S`` over ``floor_block_s`` blocks, then the median of
  ``floor_blocks`` neighbouring block medians (a pulse at a 2 % duty cycle does not move
  a median; a carrier that stays on does: it becomes the floor);
* a pulse where ``S / N`` reaches ``threshold_db`` (the analytic receiver's rule,
  measured >= floor + threshold), at the frame of the run's maximum; kept only when its
  width (energy over level, ``sum(P - N) / median(P - N)`` over 4 w frames) lies
  within ``width_tolerance`` times the nominal width (the median over the pulse, not
  the mean, as the level: a short burst's median is the noise) and the run above the
  threshold is no longer than 3 w (a carrier switching on is neither);
* per pulse: start time, peak and mean power (S + N, the level a spectrum analyser shows,
  in dB with ``calibration_db`` added: dBm for a calibrated receiver), the floor, the SNR
  ``(mean - N) / N`` and the width. Periods are not assumed: jitter and missing pulses
  change nothing.

Frames are aligned to absolute sample indices and blocks to absolute frame indices, so a
recording cut into chunks at block boundaries (``detect_chunks``) gives the same pulses
as one call on the whole of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

BIN_HZ = 1000.0
BANDWIDTH_KHZ = 5.0  # twin.physics.receiver.BANDWIDTH_KHZ
PULSE_WIDTH_S = 0.02  # twin.physics.tag: TagSchedule width
THRESHOLD_DB = 6.0  # twin.physics.receiver.THRESHOLD_DB
USABLE_FRACTION = 0.8  # of the sample rate: the SDR's anti-alias filter rolls off beyond
DC_GUARD_HZ = 2000.0  # channels this close to the tuning centre sit on the DC spike
GEMM_MAX_BINS = 160  # up to this many channel bins a matrix product beats the full FFT (measured)
GEMM_ROWS = 256  # frames in each of those matrix products, at absolute multiples (``PulseDetector._dft_rows``)


@dataclass(frozen=True)
class DetectorConfig:
    """The detector's parameters (see the module docstring); ``ppm``: the SDR's oscillator
    error, parts per million (the tuned centre is really ``fc (1 + ppm 1e-6)``)."""

    bin_hz: float = BIN_HZ
    bandwidth_khz: float = BANDWIDTH_KHZ
    pulse_width_s: float = PULSE_WIDTH_S
    threshold_db: float = THRESHOLD_DB
    width_tolerance: tuple[float, float] = (0.5, 1.6)
    floor_block_s: float = 0.25
    floor_blocks: int = 9
    calibration_db: float = 0.0
    ppm: float = 0.0

    def __post_init__(self) -> None:
        if self.bin_hz <= 0 or self.pulse_width_s <= 0 or self.bandwidth_khz <= 0:
            raise ValueError("bin_hz, bandwidth_khz and pulse_width_s must be positive")
        if self.bandwidth_khz * 1000.0 < self.bin_hz:
            raise ValueError("bandwidth_khz must hold at least one bin")
        lo, hi = self.width_tolerance
        if not 0 < lo < 1 < hi:
            raise ValueError("width_tolerance must be (below 1, above 1)")
        if self.floor_block_s <= 0 or self.floor_blocks < 1:
            raise ValueError("floor_block_s must be positive and floor_blocks at least 1")


@dataclass(frozen=True)
class DetectedPulse:
    """One pulse: ``t_s`` its start (s, the samples' time base), levels in dB (dBm when
    calibrated), ``width_s`` its measured width."""

    frequency_mhz: float
    t_s: float
    peak_db: float
    mean_db: float
    noise_db: float
    snr_db: float
    width_s: float

    def as_dict(self) -> dict:
        return {"frequency_mhz": self.frequency_mhz, "t_s": round(self.t_s, 6), "peak_db": round(self.peak_db, 2),
                "mean_db": round(self.mean_db, 2), "noise_db": round(self.noise_db, 2),
                "snr_db": round(self.snr_db, 2), "width_s": round(self.width_s, 5)}


def _db(p) -> np.ndarray:
    return 10.0 * np.log10(np.maximum(p, 1e-30))


class PulseDetector:
    """Detects the pulses of tags on ``frequencies_mhz`` in samples tuned to ``center_mhz``
    at ``sample_rate_hz``. Raises ValueError for a frequency outside the usable band."""

    def __init__(self, sample_rate_hz: float, center_mhz: float, frequencies_mhz, config: DetectorConfig = DetectorConfig()) -> None:
        import scipy.fft  # noqa: F401  (imported here: scipy costs start-up time)

        self.fs = float(sample_rate_hz)
        self.center_mhz = float(center_mhz)
        self.config = c = config
        self.frequencies_mhz = tuple(float(f) for f in frequencies_mhz)
        if not self.frequencies_mhz:
            raise ValueError("no frequency to detect")
        self.L = L = max(8, int(round(self.fs / c.bin_hz)))
        self.dt = L / self.fs
        self.bin_hz = self.fs / L
        self.w = max(2, int(round(c.pulse_width_s / self.dt)))
        self.block = max(1, int(round(c.floor_block_s / self.dt)))
        win = np.hanning(L + 2)[1:-1].astype(np.float32)  # no zero end points
        self._win = win
        self._norm = 1.0 / (L * float(np.sum(win.astype(float) ** 2)))
        lo_off = -USABLE_FRACTION * self.fs / 2
        hi_off = USABLE_FRACTION * self.fs / 2
        real_center_hz = self.center_mhz * 1e6 * (1.0 + c.ppm * 1e-6)
        bins, starts = [], []
        half = c.bandwidth_khz * 500.0
        n_bins = max(1, int(round(2.0 * half / self.bin_hz)))  # the channel: this many bins about the tag's
        for f in self.frequencies_mhz:
            off = f * 1e6 - real_center_hz
            if not lo_off + half <= off <= hi_off - half:
                raise ValueError(f"{f:.6f} MHz is outside the usable band of {self.center_mhz:.6f} MHz "
                                 f"+- {hi_off / 1e6:.3f} MHz")
            first = int(round(off / self.bin_hz)) - (n_bins - 1) // 2
            starts.append(sum(len(b) for b in bins))
            bins.append(np.arange(first, first + n_bins) % L)
        self._bins = np.concatenate(bins)
        self._starts = np.array(starts)
        # Few bins: their DFT as one matrix product (BLAS), the window folded in; many: the FFT
        self._dft = None
        if len(self._bins) <= GEMM_MAX_BINS:
            n = np.arange(L)[:, None]
            self._dft = (win[:, None] * np.exp(-2j * np.pi * n * self._bins[None, :] / L)).astype(np.complex64)
        self.channel_bandwidth_hz = np.array([len(b) * self.bin_hz for b in bins])
        self.last_noise_db: list[float] = []  # the floor of each channel in the last ``detect``, dB

    # -- the stages -------------------------------------------------------------------
    def channel_power(self, x: np.ndarray, frame0: int = 0) -> np.ndarray:
        """Power per frame and channel, (M, C) in FS^2, of the whole frames of ``x``, whose
        first is frame number ``frame0`` of the stream. Each frame's the same bits wherever
        the buffer starts (``_dft_rows``; the FFT is per frame)."""
        import scipy.fft

        L = self.L
        m = len(x) // L
        frames = np.asarray(x[: m * L], dtype=np.complex64).reshape(m, L)
        if self._dft is not None:
            spec = self._dft_rows(frames, frame0)
        else:
            spec = scipy.fft.fft(frames * self._win, axis=1, workers=1)[:, self._bins]
        p = spec.real.astype(np.float64) ** 2 + spec.imag.astype(np.float64) ** 2
        return np.add.reduceat(p, self._starts, axis=1) * self._norm

    def _dft_rows(self, frames: np.ndarray, frame0: int) -> np.ndarray:
        """``frames @ self._dft`` in products of ``GEMM_ROWS`` rows each, at absolute frame
        multiples (zero frames pad the first and last): BLAS sums a row in an order that
        depends on the row's place in the product (its kernels' row tiles, e.g. OpenBLAS's
        AVX2 ones), so every frame is computed at the same place of the same product
        wherever the buffer starts, and a stream read in chunks gives one call's bits."""
        B, m = GEMM_ROWS, len(frames)
        head = frame0 % B
        rows = -(-(head + m) // B) * B
        padded = np.zeros((rows, frames.shape[1]), dtype=np.complex64)
        padded[head: head + m] = frames
        out = np.empty((rows, self._dft.shape[1]), dtype=np.complex64)
        for a in range(0, rows, B):
            np.matmul(padded[a: a + B], self._dft, out=out[a: a + B])
        return out[head: head + m]

    def _smooth(self, p: np.ndarray) -> np.ndarray:
        """Mean over ``w`` frames starting at each frame (the last ``w - 1`` frames: NaN).
        Each window summed on its own (not a running sum): the same bits wherever the
        buffer starts."""
        w = self.w
        s = np.full_like(p, np.nan)
        if len(p) >= w:
            s[: len(p) - w + 1] = np.lib.stride_tricks.sliding_window_view(p, w, axis=0).sum(axis=-1) / w
        return s

    def _floor(self, s: np.ndarray, frame0: int) -> np.ndarray:
        """Noise floor per frame: running median of block medians (blocks at absolute
        frame indices, so chunking at block boundaries changes nothing)."""
        m, nb = len(s), self.block
        b_lo = frame0 // nb
        b_hi = (frame0 + m - 1) // nb
        meds = np.full((b_hi - b_lo + 1, s.shape[1]), np.nan)
        for b in range(b_lo, b_hi + 1):
            a = max(0, b * nb - frame0)
            e = min(m, (b + 1) * nb - frame0)
            seg = s[a:e]
            seg = seg[~np.isnan(seg[:, 0])]
            if len(seg):
                meds[b - b_lo] = np.median(seg, axis=0)
        half = self.config.floor_blocks // 2
        nblk = len(meds)
        floor_b = np.empty_like(meds)
        for i in range(nblk):
            win = meds[max(0, i - half): i + half + 1]
            win = win[~np.isnan(win[:, 0])]
            floor_b[i] = np.median(win, axis=0) if len(win) else np.nan
        idx = (np.arange(m) + frame0) // nb - b_lo
        return floor_b[idx]

    def detect(self, x: np.ndarray, t0_s: float = 0.0, sample0: int = 0, keep=None) -> list[DetectedPulse]:
        """Pulses in the samples ``x`` (complex): ``x[0]`` is sample number ``sample0`` of
        a stream whose sample 0 is at time ``t0_s`` (frames start at multiples of L from
        the stream's start). ``keep(frame)``: only pulses found at absolute frames it accepts."""
        L = self.L
        skip = (-sample0) % L
        x = x[skip:]
        frame0 = (sample0 + skip) // L
        p = self.channel_power(x, frame0)
        if len(p) < 2 * self.w:
            return []
        s = self._smooth(p)
        floor = self._floor(s, frame0)
        with np.errstate(all="ignore"):
            self.last_noise_db = [float(_db(np.nanmedian(floor[:, c]))) + self.config.calibration_db
                                  for c in range(floor.shape[1])]
        thr = 10.0 ** (self.config.threshold_db / 10.0)
        out: list[DetectedPulse] = []
        for c, f in enumerate(self.frequencies_mhz):
            out.extend(self._pulses(p[:, c], s[:, c], floor[:, c], thr, f, t0_s, frame0, keep))
        out.sort(key=lambda q: (q.t_s, q.frequency_mhz))
        return out

    def _pulses(self, p, s, floor, thr, f, t0_s, frame0, keep):
        w, dt, cfg = self.w, self.dt, self.config
        with np.errstate(invalid="ignore"):
            above = s >= thr * floor
        above &= ~np.isnan(s)
        if not above.any():
            return []
        edges = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
        run_starts, run_ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        m = len(p)
        lo_w, hi_w = cfg.width_tolerance
        got = []
        for a, e in zip(run_starts.tolist(), run_ends.tolist()):
            if e - a > 3 * w or a == 0 or e >= m - w + 1:
                continue  # a carrier switching on, or cut by the buffer's edges
            k = a + int(np.nanargmax(s[a:e]))
            if keep is not None and not keep(frame0 + k):
                continue
            n = float(floor[k])
            lo, hi = max(0, k - w), min(m, k + 3 * w)
            excess = p[lo:hi] - n
            inner = p[k + 1: k + w - 1] if w >= 4 else p[k: k + w]
            level = float(np.mean(inner)) - n
            typical = float(np.median(inner)) - n  # a burst shorter than the width: the noise
            if level <= 0 or typical <= 0:
                continue
            width = float(np.sum(excess)) / typical * dt
            if not lo_w * cfg.pulse_width_s <= width <= hi_w * cfg.pulse_width_s:
                continue
            wts = np.clip(excess, 0.0, None)
            idx = np.arange(frame0 + lo, frame0 + hi) + 0.5  # absolute frame numbers
            centre = float(np.sum(wts * idx)) / float(np.sum(wts)) if wts.sum() > 0 else frame0 + k + w / 2
            t_start = t0_s + centre * dt - width / 2.0
            cal = cfg.calibration_db
            peak = float(np.max(p[k: k + w]))
            got.append(DetectedPulse(f, t_start, float(_db(peak)) + cal, float(_db(level + n)) + cal,
                                     float(_db(n)) + cal, float(_db(level / n)), width))
        return got


def detect_chunks(read, n_samples: int, detector: PulseDetector, t0_s: float = 0.0,
                  chunk_s: float = 10.0) -> list[DetectedPulse]:
    """``detector.detect`` over a long stream read in chunks: ``read(start, count)`` gives
    samples. Each chunk is read with a margin of ``floor_blocks`` blocks on both sides
    and keeps the pulses found in its own frames: the same pulses as one call."""
    L, nb = detector.L, detector.block
    blk = L * nb
    chunk = max(1, int(round(chunk_s * detector.fs / blk))) * blk
    margin = (detector.config.floor_blocks // 2 + 1) * blk + 4 * detector.w * L
    margin = int(math.ceil(margin / blk)) * blk
    out: list[DetectedPulse] = []
    for start in range(0, n_samples, chunk):
        a = max(0, start - margin)
        e = min(n_samples, start + chunk + margin)
        f_lo, f_hi = start // L, (start + chunk) // L
        x = read(a, e - a)
        out.extend(detector.detect(x, t0_s, a, keep=lambda k, lo=f_lo, hi=f_hi: lo <= k < hi))
    out.sort(key=lambda q: (q.t_s, q.frequency_mhz))
    return out

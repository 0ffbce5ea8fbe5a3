"""The samples an SDR would deliver: tag pulses, carriers and receiver noise at baseband.

Levels. The front end maps input power to full-scale units: 0 dBFS (|x|^2 = 1) is
``full_scale_dbm - gain_db`` dBm at the antenna port, so a recording's
``calibration_db = full_scale_dbm - gain_db`` turns dBFS back into dBm. The receiver's
noise is white, ``noise_floor_dbm`` in ``noise_bandwidth_hz`` (the detector's channel:
the twin's -125 dBm floor is what one tag channel reads, so the IQ chain detects where
the analytic receiver does, ``twin.physics.receiver``).

A tag pulse is a keyed carrier: amplitude ``sqrt(10^((P - calibration_db) / 10))`` for
its true power ``P`` (dBm, ``twin.physics.radio.pulse_power_dbm``: propagation, loop
gain at the servo angle, shadowing, fading), at baseband frequency
``f_tag + drift - fc (1 + ppm 1e-6)`` (the SDR's oscillator error), a random phase, a
rectangular envelope of the tag's pulse width. Then the ADC: I and Q clip at +-1 (too
much gain), and with ``bits`` they are quantised to that many bits (an RTL-SDR: 8).
The carrier phase runs on the absolute time, so windows synthesized one after another
join up; the noise of each window is drawn from ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .detector import BANDWIDTH_KHZ


@dataclass(frozen=True)
class FrontEnd:
    """The SDR as a sampler: rate, gain, level calibration, oscillator error, ADC."""

    sample_rate_hz: float = 2.4e6
    gain_db: float = 30.0
    full_scale_dbm: float = -30.0  # 0 dBFS at 0 dB gain: -60 dBm at the default 30 dB
    noise_floor_dbm: float = -125.0  # twin.physics.receiver.NOISE_FLOOR_DBM, in noise_bandwidth_hz
    noise_bandwidth_hz: float = BANDWIDTH_KHZ * 1000.0
    ppm: float = 0.0
    bits: int | None = None  # None: no quantisation (only clipping)
    dc_offset: float = 0.0  # |DC| in FS (an RTL-SDR's LO leakage), on the I axis

    def __post_init__(self) -> None:
        if self.sample_rate_hz <= 0 or self.noise_bandwidth_hz <= 0:
            raise ValueError("sample_rate_hz and noise_bandwidth_hz must be positive")
        if self.bits is not None and not 2 <= self.bits <= 16:
            raise ValueError("bits must be within 2-16")

    @property
    def calibration_db(self) -> float:
        """dBm = dBFS + calibration_db."""
        return self.full_scale_dbm - self.gain_db

    @property
    def noise_fs2(self) -> float:
        """Noise power per sample, FS^2 (over the whole sampled band)."""
        density = self.noise_floor_dbm - 10.0 * math.log10(self.noise_bandwidth_hz)
        return 10.0 ** ((density + 10.0 * math.log10(self.sample_rate_hz) - self.calibration_db) / 10.0)


@dataclass(frozen=True)
class TruePulse:
    """A pulse as transmitted and received before the SDR: tag, frequency, start, width,
    true power at the antenna port (dBm)."""

    tag: str
    frequency_mhz: float
    t_s: float
    width_s: float
    power_dbm: float


@dataclass(frozen=True)
class Carrier:
    """A CW interferer (dBm at the antenna port) on from ``t_on_s`` to ``t_off_s``."""

    frequency_mhz: float
    power_dbm: float
    t_on_s: float = -math.inf
    t_off_s: float = math.inf


@dataclass
class Scene:
    """What is on the air around one SDR tuning: pulses and carriers, with per-tag drift."""

    pulses: list[TruePulse] = field(default_factory=list)
    carriers: list[Carrier] = field(default_factory=list)
    drift_hz: dict[str, float] = field(default_factory=dict)  # tag -> its offset from its nominal frequency


def _phase(t_s: float, f_mhz: float) -> float:
    """A random-looking but fixed carrier phase per pulse (rad)."""
    h = math.sin(t_s * 12.9898e3 + f_mhz * 78.233) * 43758.5453
    return 2.0 * math.pi * (h - math.floor(h))


def synthesize(front: FrontEnd, center_mhz: float, t0_s: float, n: int, scene: Scene,
               rng: np.random.Generator) -> np.ndarray:
    """``n`` complex64 samples from ``t0_s`` (s) of an SDR tuned to ``center_mhz``."""
    fs = front.sample_rate_hz
    lo_hz = center_mhz * 1e6 * (1.0 + front.ppm * 1e-6)
    sigma = math.sqrt(front.noise_fs2 / 2.0)
    x = rng.standard_normal(2 * n, dtype=np.float32).view(np.complex64)  # I, Q interleaved
    x *= np.float32(sigma)
    t1_s = t0_s + n / fs
    cal = front.calibration_db
    for p in scene.pulses:
        if p.t_s >= t1_s or p.t_s + p.width_s <= t0_s:
            continue
        i0 = max(0, int(math.ceil((p.t_s - t0_s) * fs)))
        i1 = min(n, int(math.ceil((p.t_s + p.width_s - t0_s) * fs)))
        if i1 <= i0:
            continue
        off = p.frequency_mhz * 1e6 + scene.drift_hz.get(p.tag, 0.0) - lo_hz
        _add_tone(x, i0, i1, t0_s, fs, off, math.sqrt(10.0 ** ((p.power_dbm - cal) / 10.0)), _phase(p.t_s, p.frequency_mhz))
    for c in scene.carriers:
        i0 = max(0, int(math.ceil((c.t_on_s - t0_s) * fs))) if math.isfinite(c.t_on_s) else 0
        i1 = min(n, int(math.ceil((c.t_off_s - t0_s) * fs))) if math.isfinite(c.t_off_s) else n
        if i1 > i0:
            _add_tone(x, i0, i1, t0_s, fs, c.frequency_mhz * 1e6 - lo_hz,
                      math.sqrt(10.0 ** ((c.power_dbm - cal) / 10.0)), 0.3)
    if front.dc_offset:
        x += np.complex64(front.dc_offset)
    return adc(x, front.bits)


def _add_tone(x: np.ndarray, i0: int, i1: int, t0_s: float, fs: float, f_hz: float, amp: float, phase: float) -> None:
    """x[i0:i1] += amp exp(j (2 pi f t + phase)), t the absolute sample time (phase kept
    exact over long times: the start's phase is reduced modulo one cycle first)."""
    start_cycles = (f_hz * (t0_s + i0 / fs)) % 1.0
    k = np.arange(i1 - i0, dtype=np.float64)
    arg = 2.0 * math.pi * (start_cycles + (f_hz / fs) * k) + phase
    x[i0:i1] += (amp * np.exp(1j * arg)).astype(np.complex64)


def adc(x: np.ndarray, bits: int | None) -> np.ndarray:
    """Clip I and Q to +-1 and quantise to ``bits`` (None: clip only)."""
    re = np.clip(x.real, -1.0, 1.0)
    im = np.clip(x.imag, -1.0, 1.0)
    if bits is not None:
        q = float(2 ** (bits - 1))
        re = np.clip(np.round(re * q), -q, q - 1) / q
        im = np.clip(np.round(im * q), -q, q - 1) / q
    out = np.empty(x.shape, np.complex64)
    out.real, out.imag = re, im
    return out


def clipped_fraction(x: np.ndarray) -> float:
    """Share of samples with I or Q at full scale (the gain is too high when it is not ~0)."""
    if x.size == 0:
        return 0.0
    return float(np.mean((np.abs(x.real) >= 0.999) | (np.abs(x.imag) >= 0.999)))

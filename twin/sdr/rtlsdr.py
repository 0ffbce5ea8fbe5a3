"""An RTL-SDR dongle as an IQ source (``twin.sdr.source``), through pyrtlsdr.

Which combination works (checked 2026-12-16, Debian 12, Python 3.11, x86_64; no dongle
attached, so only as far as opening the device):

* pyrtlsdr 0.5.1 + pyrtlsdrlib 0.0.7 (a wheel that bundles librtlsdr, which pyrtlsdr
  loads before any system library): imports; opening gives LibUSBError "Could not open
  SDR" without a dongle. This is the ``sdr`` extra: ``pip install -e '.[sdr]'``.
* pyrtlsdr 0.5.1 + Debian's librtlsdr0 0.6.0-4 alone: import fails, "undefined symbol:
  rtlsdr_set_dithering" (pyrtlsdr binds a function that library does not have).
* pyrtlsdr 0.2.93 (< 0.3) + Debian's librtlsdr0: imports and reaches the device open too.

A reader thread reads blocks (``read_samples``) into a ring buffer of ``buffer_s``; the
samples are timed by counting them from the first block (the dongle's crystal is the
clock), with the mission clock's time of that block's end (``clock()``: env seconds) as
the origin. A retune empties the buffer: samples from before it are not the asked
frequency's.
"""

from __future__ import annotations

import math
import threading
from collections import deque

import numpy as np

from .source import SourceError

INSTALL_HINT = "pip install 'twin[sdr]' (pyrtlsdr with pyrtlsdrlib's bundled librtlsdr)"


def open_rtlsdr(device_index: int = 0, serial: str | None = None):
    """``rtlsdr.RtlSdr`` for the dongle, or SourceError saying what is missing (the module,
    a working librtlsdr, or the device)."""
    try:
        from rtlsdr import RtlSdr
    except ImportError as exc:
        raise SourceError(f"RTL-SDR: pyrtlsdr cannot be loaded ({exc}): {INSTALL_HINT}") from None
    except AttributeError as exc:  # a librtlsdr without a function pyrtlsdr binds
        raise SourceError(f"RTL-SDR: librtlsdr does not match pyrtlsdr ({exc}): {INSTALL_HINT}, "
                          f"or pyrtlsdr<0.3 with Debian's librtlsdr0") from None
    try:
        if serial:
            return RtlSdr(serial_number=serial)
        return RtlSdr(device_index=device_index)
    except (OSError, IOError) as exc:  # LibUSBError is an IOError
        where = f"serial {serial}" if serial else f"index {device_index}"
        raise SourceError(f"RTL-SDR: no dongle at {where}: {exc}") from None


class RtlSdrSource:
    """A dongle streaming into a ring buffer (see the module docstring). ``device``: an
    opened ``RtlSdr`` (or anything with its methods); ``clock()``: env seconds now."""

    def __init__(self, device, clock, sample_rate_hz: float = 2.4e6, center_mhz: float = 49.0,
                 gain_db: float | str = "auto", ppm: int = 0, buffer_s: float = 12.0, block: int = 2**18) -> None:
        self.dev, self.clock = device, clock
        self.block = int(block)
        device.sample_rate = float(sample_rate_hz)
        self.sample_rate_hz = float(device.sample_rate)
        if ppm:
            device.freq_correction = int(ppm)
        device.gain = gain_db
        self._lock = threading.Lock()
        self._blocks: deque[tuple[int, np.ndarray]] = deque()  # (first sample number, samples)
        self._max = int(math.ceil(buffer_s * self.sample_rate_hz / self.block)) + 1
        self._n = 0  # samples read so far
        self._t_origin: float | None = None  # env time of sample 0
        self._valid_from = 0  # the first sample at the present tuning
        self.center_mhz = float(center_mhz)
        device.center_freq = self.center_mhz * 1e6
        self.error: Exception | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="rtlsdr", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                x = np.asarray(self.dev.read_samples(self.block), dtype=np.complex64)
            except Exception as exc:  # noqa: BLE001 - a USB error ends the stream; listens then fail
                self.error = exc
                return
            now = self.clock()
            with self._lock:
                if self._t_origin is None:
                    self._t_origin = now - len(x) / self.sample_rate_hz
                self._blocks.append((self._n, x))
                self._n += len(x)
                while len(self._blocks) > self._max:
                    self._blocks.popleft()

    def tune(self, center_mhz: float) -> None:
        with self._lock:
            self.dev.center_freq = float(center_mhz) * 1e6
            self.center_mhz = float(center_mhz)
            self._valid_from = self._n + self.block  # the block being read may hold either tuning
            self._blocks.clear()

    def available_until(self) -> float:
        if self.error is not None:
            raise SourceError(f"RTL-SDR: the stream stopped: {self.error}")
        with self._lock:
            if self._t_origin is None:
                return -math.inf
            return self._t_origin + self._n / self.sample_rate_hz

    def window(self, t0_s: float, t1_s: float) -> tuple[np.ndarray, float]:
        fs = self.sample_rate_hz
        with self._lock:
            if self._t_origin is None:
                raise SourceError("RTL-SDR: no samples yet")
            i0 = int(math.floor((t0_s - self._t_origin) * fs))
            i1 = int(math.ceil((t1_s - self._t_origin) * fs))
            i0 = max(i0, self._valid_from)
            parts = [x[max(0, i0 - s): max(0, i1 - s)] for s, x in self._blocks if s < i1 and s + len(x) > i0]
            first = max(i0, self._blocks[0][0]) if self._blocks else i0
        if not parts or i1 <= first:
            raise SourceError(f"RTL-SDR: the samples of {t0_s:.3f}-{t1_s:.3f} s are no longer (or not yet) buffered")
        return np.concatenate(parts), self._t_origin + first / fs

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.dev.close()
        except Exception:  # noqa: BLE001 - closing a dead device
            pass

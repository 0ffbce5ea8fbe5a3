"""IQ sources behind one interface, for the SDR receiver device (``twin.sdr.device``).

A source delivers the samples of a time window on the mission clock (env seconds):

    sample_rate_hz, center_mhz       the present tuning
    tune(center_mhz)                 retune (may raise SourceError: a recording cannot)
    available_until() -> float       the latest time whose samples can be had now
    window(t0, t1) -> (x, t_first)   complex64 samples covering [t0, t1), x[0] at t_first
    close()

``RecordingSource`` replays a SigMF recording (its sample 0 at env time ``t_offset_s``);
``twin.sdr.rtlsdr.RtlSdrSource`` streams a dongle.
"""

from __future__ import annotations

import math

import numpy as np

from twin.devices import DeviceError


class SourceError(DeviceError):
    """The source cannot do what was asked (retune a recording, samples past its end, no device)."""


class RecordingSource:
    """A SigMF recording as a live source: the samples at env time t are those at
    ``(t - t_offset_s) * fs``. Fixed tuning."""

    def __init__(self, recording, t_offset_s: float = 0.0) -> None:
        self.recording = recording
        self.sample_rate_hz = recording.sample_rate_hz
        self.center_mhz = recording.center_mhz
        self.t_offset_s = float(t_offset_s)

    def tune(self, center_mhz: float) -> None:
        if abs(center_mhz - self.center_mhz) > 1e-9:
            raise SourceError(f"a recording cannot retune (it is at {self.center_mhz:.6f} MHz)")

    def available_until(self) -> float:
        return self.t_offset_s + self.recording.sample_count / self.sample_rate_hz

    def window(self, t0_s: float, t1_s: float) -> tuple[np.ndarray, float]:
        fs = self.sample_rate_hz
        i0 = max(0, int(math.floor((t0_s - self.t_offset_s) * fs)))
        i1 = int(math.ceil((t1_s - self.t_offset_s) * fs))
        if i1 > self.recording.sample_count:
            raise SourceError(f"the recording ends at {self.available_until():.3f} s")
        return self.recording.read(i0, i1 - i0), self.t_offset_s + i0 / fs

    def close(self) -> None:
        pass


class ArraySource(RecordingSource):
    """Samples in memory (tests, synthesized scenes) as a fixed-tuning source."""

    def __init__(self, samples: np.ndarray, sample_rate_hz: float, center_mhz: float, t_offset_s: float = 0.0) -> None:
        class _Mem:
            pass

        mem = _Mem()
        mem.sample_rate_hz, mem.center_mhz, mem.sample_count = float(sample_rate_hz), float(center_mhz), len(samples)
        mem.read = lambda start, count: np.asarray(samples[start: start + count], dtype=np.complex64)
        super().__init__(mem, t_offset_s)

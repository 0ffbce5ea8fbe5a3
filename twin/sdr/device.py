"""``twin.devices.Receiver`` on an IQ source and the pulse detector: the SDR receiver.

``listen(f, dwell_s)`` picks the tuning that covers ``f`` (``TuningPlan``: as few
tunings as cover the tag list, each at the middle of its tags, off the DC spike),
retunes only when it changes (``tune_s``), dwells, waits until the source has the
window's samples (plus a pulse width: a pulse starting just before the end is whole),
detects on every tag channel of the tuning at once and reports the pulses of ``f``
overlapping the window: ``Pulse(start, mean level dB)`` (dBm with a calibrated
``calibration_db``) and the channel's floor. No samples within ``silence_s`` after the
window: the listen fails with ``SourceError``. With a ``recorder``
(``twin.sdr.sigmf_io.RecordingWriter``) every window's samples go to a SigMF recording,
one capture per window, with the detections as annotations; ``close_recording()``
finishes it with the tag list. In wall-clock time (``simpy.rt``) the samples are fetched
and searched on a worker thread while the loop goes on (heartbeats, other devices).
"""

from __future__ import annotations

import math

import simpy
import simpy.rt

from twin.devices import DwellScan, Listening, Pulse

from .detector import DC_GUARD_HZ, USABLE_FRACTION, DetectorConfig, PulseDetector
from .sigmf_io import pulse_annotation, tag_annotation
from .source import SourceError

TUNE_S = 0.03  # twin.physics.receiver.TUNE_S


class TuningPlan:
    """Centres (MHz) covering ``frequencies_mhz`` with an SDR of ``sample_rate_hz``:
    greedy from the lowest tag, each group within the usable band less a channel."""

    def __init__(self, frequencies_mhz, sample_rate_hz: float, bandwidth_hz: float = 5000.0,
                 fixed_center_mhz: float | None = None) -> None:
        self.frequencies_mhz = tuple(sorted(float(f) for f in frequencies_mhz))
        span = USABLE_FRACTION * sample_rate_hz - 2.0 * bandwidth_hz  # tag-to-tag, Hz
        self.centers: dict[float, float] = {}
        if fixed_center_mhz is not None:
            self.centers = {f: float(fixed_center_mhz) for f in self.frequencies_mhz}
            return
        group: list[float] = []
        for f in self.frequencies_mhz + (math.inf,):
            if group and (f - group[0]) * 1e6 > span:
                c = 0.5 * (group[0] + group[-1])
                if any(abs(g - c) * 1e6 < DC_GUARD_HZ + bandwidth_hz / 2 for g in group):
                    c -= (DC_GUARD_HZ + bandwidth_hz) / 1e6  # off the DC spike
                self.centers.update({g: round(c, 6) for g in group})
                group = []
            group.append(f)

    def center_for(self, f_mhz: float) -> float:
        try:
            return self.centers[float(f_mhz)]
        except KeyError:
            raise SourceError(f"{f_mhz:.6f} MHz is not in the receiver's tag list") from None

    def group(self, center_mhz: float) -> list[float]:
        return [f for f, c in self.centers.items() if c == center_mhz]


class SdrReceiver:
    """The SDR receiver device (see the module docstring)."""

    def __init__(self, env: simpy.Environment, source, frequencies_mhz, config: DetectorConfig = DetectorConfig(),
                 tune_s: float = TUNE_S, silence_s: float = 5.0, poll_s: float = 0.05, recorder=None,
                 names: dict[float, str] | None = None, fixed_tuning: bool = False) -> None:
        self.env, self.source, self.config = env, source, config
        self.frequencies_mhz = tuple(float(f) for f in frequencies_mhz)
        self.tune_s, self.silence_s, self.poll_s = tune_s, silence_s, poll_s
        self.plan = TuningPlan(self.frequencies_mhz, source.sample_rate_hz, config.bandwidth_khz * 1000.0,
                               source.center_mhz if fixed_tuning else None)
        self.recorder, self.names = recorder, names or {}
        self._detectors: dict[float, PulseDetector] = {}
        self._annotations: list[dict] = []
        self.windows = 0
        self._pool = None
        if isinstance(env, simpy.rt.RealtimeEnvironment):
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sdr-detect")

    def _detector(self, center: float) -> PulseDetector:
        det = self._detectors.get(center)
        if det is None:
            try:
                det = PulseDetector(self.source.sample_rate_hz, center, self.plan.group(center), self.config)
            except ValueError as exc:
                raise SourceError(str(exc)) from None
            self._detectors[center] = det
        return det

    def listen(self, frequency_mhz: float, dwell_s: float) -> simpy.Event:
        return self.env.process(self._listen(float(frequency_mhz), float(dwell_s)))

    def scan(self, frequency_mhz: float, dwell_s: float) -> DwellScan:
        """``twin.devices.Receiver.scan`` dwell by dwell: each window is searched as it ends."""
        return DwellScan(self, frequency_mhz, dwell_s)

    def _listen(self, f: float, dwell_s: float):
        env, src = self.env, self.source
        center = self.plan.center_for(f)
        det = self._detector(center)
        if abs(src.center_mhz - center) > 1e-9:
            src.tune(center)
            yield env.timeout(self.tune_s)
        t0 = float(env.now)
        yield env.timeout(dwell_s)
        t1 = float(env.now)
        width = self.config.pulse_width_s
        ta, tb = t0 - width - 2 * det.dt, t1 + 2.0 * width + 4.0 * det.dt
        deadline = t1 + self.silence_s
        while env.now < tb or src.available_until() < tb:
            if env.now >= deadline:
                raise SourceError(f"no samples for {self.silence_s:g} s after the window (the source has them "
                                  f"up to {src.available_until():.3f} s, the window needs {tb:.3f} s)")
            yield env.timeout(self.poll_s)
        if self._pool is None:  # simulated time: inline (deterministic, nothing else waits)
            x, t_first = src.window(ta, tb)
            found = det.detect(x, t_first)
        else:  # wall-clock time: off the SimPy loop, which keeps serving heartbeats meanwhile
            job = self._pool.submit(lambda: (lambda xt: (xt, det.detect(xt[0], xt[1])))(src.window(ta, tb)))
            while not job.done():
                yield env.timeout(self.poll_s)
            (x, t_first), found = job.result()
        self.windows += 1
        mine = [p for p in found if p.frequency_mhz == f and p.t_s < t1 and p.t_s + width > t0]
        if self.recorder is not None:
            self.recorder.write(x, center, t_first)
            for p in found:
                self._annotations.append(pulse_annotation(
                    "detection", self.names.get(p.frequency_mhz, f"{p.frequency_mhz:.6f}"), p.frequency_mhz,
                    p.t_s - t_first + (self.recorder.n - len(x)) / src.sample_rate_hz, p.width_s, src.sample_rate_hz,
                    self.config.bandwidth_khz * 1000.0, mission_t_s=p.t_s, mean_db=p.mean_db, snr_db=p.snr_db))
        floor = det.last_noise_db[det.frequencies_mhz.index(f)] if det.last_noise_db else math.nan
        return Listening(f, t0, dwell_s, tuple(Pulse(p.t_s, round(p.mean_db, 1)) for p in mine), floor)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def close_recording(self):
        """Finish the recording (tag list and detections as annotations); its meta path."""
        if self.recorder is None:
            return None
        bw = self.config.bandwidth_khz * 1000.0
        tags = [tag_annotation(self.names.get(f, f"{f:.6f}"), f, bw, self.recorder.n) for f in self.frequencies_mhz]
        path = self.recorder.close(tags + self._annotations)
        self.recorder = None
        return path

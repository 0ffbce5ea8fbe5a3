"""The simulated receiver at ``receiver.fidelity: iq``: every dwell through real samples.

Each listen synthesizes what the robot's SDR would deliver over the window (the tags
within its band, through the same physics and keyed fading as the analytic receiver:
``twin.sdr.scene``; receiver noise at the model's floor per detector channel, gain,
oscillator error, clipping: ``twin.sdr.synth``) and runs ``twin.sdr.detector`` on the
asked channel. What the detector reports is what the controller hears: its own misses,
level noise and false alarms replace the analytic model's ``miss_prob``,
``rssi_noise_db`` and ``false_alarm_rate_hz``. The SDR is tuned an eighth of its rate
below the asked frequency (off the DC spike). Samples of a window are drawn from a
generator keyed by (receiver, window start, frequency): the same run twice is the same.
"""

from __future__ import annotations

import numpy as np

from twin.devices import DwellScan, Listening, Pulse
from twin.sdr.detector import USABLE_FRACTION, DetectorConfig, PulseDetector
from twin.sdr.scene import receiver_scene
from twin.sdr.synth import FrontEnd, synthesize

from .receiver import SimReceiver

HEAD_S = 0.1  # samples before the window (a pulse straddling its start, the floor's edge)


class IQSimReceiver(SimReceiver):
    def __init__(self, *args, sdr, **kw) -> None:
        super().__init__(*args, **kw)
        m = self.model
        self.front = FrontEnd(sample_rate_hz=sdr.sample_rate_hz, gain_db=sdr.gain_db, full_scale_dbm=sdr.full_scale_dbm,
                              noise_floor_dbm=m.noise_floor_dbm, noise_bandwidth_hz=m.bandwidth_khz * 1000.0,
                              ppm=sdr.ppm, bits=sdr.bits)
        self._detectors: dict[float, PulseDetector] = {}
        self.windows = 0  # listens synthesized (for tests and benchmarks)

    def _detector(self, f: float) -> PulseDetector:
        det = self._detectors.get(f)
        if det is None:
            widths = [src[0].schedule.width_s for src in self.sources if self.model.hears(f, src[0].frequency_mhz)]
            cfg = DetectorConfig(bandwidth_khz=self.model.bandwidth_khz, threshold_db=self.model.threshold_db,
                                 pulse_width_s=widths[0] if widths else DetectorConfig.pulse_width_s,
                                 calibration_db=self.front.calibration_db)
            det = self._detectors[f] = PulseDetector(self.front.sample_rate_hz, self.center_mhz(f), [f], cfg)
        return det

    def scan(self, frequency_mhz: float, dwell_s: float) -> DwellScan:
        """Dwell by dwell (every window through the samples), not the analytic batch."""
        return DwellScan(self, frequency_mhz, dwell_s)

    def expect(self, frequencies_mhz, dwell_s: float, repeat: bool = False, servo_angles_rad=()) -> None:
        """No windows computed ahead: each is synthesized and searched as it ends."""

    def center_mhz(self, f: float) -> float:
        return f - self.front.sample_rate_hz / 8.0 / 1e6

    def _heard(self, f: float, t0: float, dwell_s: float, t1: float) -> Listening:
        det = self._detector(f)
        fs = self.front.sample_rate_hz
        width = det.config.pulse_width_s
        ta, tb = t0 - HEAD_S, t1 + 2.0 * width + 4.0 * det.dt
        half = USABLE_FRACTION * fs / 2.0
        center = det.center_mhz
        scene = receiver_scene(self, ta, tb, center, half)
        n = int(round((tb - ta) * fs))
        rng = np.random.default_rng([self.keyed.key, int(round(ta * 1e6)), int(round(f * 1e6))])
        x = synthesize(self.front, center, ta, n, scene, rng)
        got = det.detect(x, ta)
        self.windows += 1
        pulses = tuple(Pulse(p.t_s, round(p.mean_db, 1)) for p in got if p.t_s < t1 and p.t_s + width > t0)
        floor = det.last_noise_db[0] if det.last_noise_db else self.model.noise_floor_dbm
        return Listening(f, t0, dwell_s, pulses, floor)

"""Detector throughput on synthesized IQ: samples per second and the real-time factor at
2.4 MS/s (an RTL-SDR's rate), one core.

    nice python benchmarks/bench_iq.py [--seconds 10] [--tags 14] [--rate 2.4e6]

Synthesizes ``--seconds`` of one tuning holding ``--tags`` tag channels (pulses at 1.1 Hz,
SNR 5-30 dB, a CW interferer), then times ``PulseDetector.detect`` (channelizing, floor,
detection of every channel) over it, best of three. A real-time factor of R means one
second of samples takes 1/R s to search.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core: BLAS (the channels' matrix product) too
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from twin.sdr.detector import DetectorConfig, PulseDetector  # noqa: E402
from twin.sdr.synth import Carrier, FrontEnd, Scene, TruePulse, synthesize  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--tags", type=int, default=14)
    ap.add_argument("--rate", type=float, default=2.4e6)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    fs, fc = args.rate, 49.0
    span = 0.75 * fs
    freqs = [round(fc - span / 2e6 + k * span / 1e6 / max(1, args.tags - 1), 3) for k in range(args.tags)]
    front = FrontEnd(sample_rate_hz=fs)
    pulses = [TruePulse(f"t{j}", f, 0.1 + 0.05 * j + k / 1.1, 0.02, -125.0 + rng.uniform(5, 30))
              for j, f in enumerate(freqs) for k in range(int(args.seconds * 1.1) - 1)]
    t = time.perf_counter()
    x = synthesize(front, fc, 0.0, int(args.seconds * fs), Scene(pulses, [Carrier(fc + 0.1, -100.0)]), rng)
    t_synth = time.perf_counter() - t
    det = PulseDetector(fs, fc, freqs, DetectorConfig(calibration_db=front.calibration_db))
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        found = det.detect(x)
        best = min(best, time.perf_counter() - t)
    rate = len(x) / best
    print(f"{args.seconds:g} s at {fs / 1e6:g} MS/s, {args.tags} channels, {len(pulses)} pulses "
          f"({len(found)} detected)")
    print(f"detector: {best:.3f} s -> {rate / 1e6:.1f} MS/s, real-time factor {rate / 2.4e6:.1f} at 2.4 MS/s")
    print(f"synthesis: {t_synth:.3f} s ({len(x) / t_synth / 1e6:.1f} MS/s)")


if __name__ == "__main__":
    main()

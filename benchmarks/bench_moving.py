"""The moving robot's listening: every batch of foreseen windows of the 20-tag deployment
(``bench_deployment``) heard again by ``KeyedListener.listen_moving``. A figure, not a
pass/fail test: the batches, windows (and how many were heard), pulses and the pulses
that needed the exact 1,152-term scattering field in one run, and the CPU time
(``time.process_time``, best of R) of hearing all the batches again (the same pulses:
checked) and merging the false alarms of the windows heard.

    python benchmarks/bench_moving.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

import bench_deployment  # noqa: E402
from twin import world  # noqa: E402
from twin.physics.radio import TagFields  # noqa: E402
from twin.sim.pulses import KeyedListener  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of R replays (5)")
    args = ap.parse_args()
    calls, rows, merges = [], [0], []
    listen, field, merge = KeyedListener.listen_moving, TagFields.multipath_at, KeyedListener.with_false_alarms

    def keep(self, *a, **k):
        got = listen(self, *a, **k)
        calls.append((self, a, k, got))
        return got

    def count(self, xy, r):
        rows[0] += len(r)
        return field(self, xy, r)

    def heard(self, *a):  # a foreseen window heard: its pulses merged with its false alarms
        got = merge(self, *a)
        merges.append((self, a, got))
        return got

    KeyedListener.listen_moving, TagFields.multipath_at, KeyedListener.with_false_alarms = keep, count, heard
    world.run(bench_deployment.scenario())
    KeyedListener.listen_moving, TagFields.multipath_at, KeyedListener.with_false_alarms = listen, field, merge

    def pairs(got):  # the (t, rssi) arrays of a batch's windows, false alarms merged or not
        return [p for w in got for p in ([w] if isinstance(w, tuple) else w)]

    for self, a, k, got in calls:
        assert all(np.array_equal(t, u) and np.array_equal(r, s)
                   for (t, r), (u, s) in zip(pairs(got), pairs(self.listen_moving(*a, **k))))
    best = float("inf")
    for _ in range(args.repeat):
        c0 = time.process_time()
        for self, a, k, _ in calls:
            self.listen_moving(*a, **k)
        for self, a, _ in merges:
            self.with_false_alarms(*a)
        best = min(best, time.process_time() - c0)
    calls = [c[:2] + c[3:] for c in calls]
    used = [len(merges)]
    windows = sum(len(a[0]) for _, a, _ in calls)
    pulses = sum(t.size for _, a, _ in calls for f, t0, t1, src in a[0] for tag, _, _ in src
                 for t in [tag.schedule.pulse_times(t0, t1)])
    print(f"moving batches: {len(calls)}, {windows} windows ({used[0]} heard, {used[0] / windows:.0%}), {pulses} tag "
          f"pulses, {rows[0]} with the exact scattering field")
    print(f"heard again in {best * 1e3:.1f} ms CPU (best of {args.repeat}), {best / len(calls) * 1e6:.0f} us a batch")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The SDR of a HIL robot: IQ samples of the emulated world (``receiver.sdr_source: emulator``).

An SDR hangs on USB, not on a wire the drivers could be pointed at, so under ``twin hil``
the rig's SDR receiver (``twin.sdr.device.SdrReceiver``, the real detector) reads this
source in-process: ``window(t0, t1)`` synthesizes what the robot's dongle would have
delivered over that stretch of the mission clock, from the emulated world's truth (the
true track, the servo emulator's angle at each pulse, the twin's radio physics and keyed
fading: ``twin.sim.pulses.KeyedListener.true_pulses``) and ``twin.sdr.synth``. Samples
exist only up to the world's present (``available_until``). ``silence()`` stops them
(a dongle unplugged), ``resume()``. ``analytic`` keeps what the analytic receiver
(``fidelity: analytic``: the same keyed pulses with its level noise and misses) reports
over the same windows on every tag channel of the tuning, {(MHz, world time s): dBm}, so
a bearing through the IQ chain can be compared with the analytic chain's on the very
same pulses, angles and places.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from twin.sdr.detector import USABLE_FRACTION
from twin.sdr.source import SourceError
from twin.sdr.synth import FrontEnd, Scene, TruePulse, synthesize

_SOURCES: dict[str, "EmuIQSource"] = {}
_NEXT = itertools.count(1)


def register(source: "EmuIQSource") -> str:
    """A token for the rig's ``receiver.recording`` that ``lookup`` turns back into the source."""
    token = f"emulator:{next(_NEXT)}"
    _SOURCES[token] = source
    return token


def lookup(token: str | None) -> "EmuIQSource":
    src = _SOURCES.get(token or "")
    if src is None:
        raise SourceError("receiver.sdr_source: emulator: only twin hil provides that source")
    return src


class EmuIQSource:
    def __init__(self, world, robot, sample_rate_hz: float = 250e3) -> None:
        self.world, self.robot = world, robot
        rx = robot.sim_receiver
        m = rx.model
        self.front = FrontEnd(sample_rate_hz=sample_rate_hz, noise_floor_dbm=m.noise_floor_dbm,
                              noise_bandwidth_hz=m.bandwidth_khz * 1000.0)
        self.sample_rate_hz = self.front.sample_rate_hz
        self.center_mhz = rx.frequencies_mhz[0] if rx.frequencies_mhz else 49.0
        self.tuned: float | None = None  # for the HIL checkpoint (as the RSSI emulator's)
        self.silent = False
        self.windows = 0
        self.analytic: dict[tuple[float, float], float] = {}
        self._to_unix = self._from_unix = None
        self.token = register(self)

    def attach(self, unix_of_env, env_of_unix) -> None:
        """The driver side's clock mapping (``hardware.bridge.Bridge``)."""
        self._to_unix, self._from_unix = unix_of_env, env_of_unix

    def _world_t(self, t_env: float) -> float:
        return self.world.clock.time_of_unix(self._to_unix(t_env))

    def silence(self) -> None:
        self.silent = True

    def resume(self) -> None:
        self.silent = False

    def tune(self, center_mhz: float) -> None:
        self.center_mhz = self.tuned = float(center_mhz)

    def available_until(self) -> float:
        if self.silent or self._to_unix is None:
            return -math.inf
        return self._from_unix(self.world.clock.unix(self.world.clock()))

    def window(self, t0_s: float, t1_s: float) -> tuple[np.ndarray, float]:
        if self._to_unix is None:
            raise SourceError("the emulated SDR is not attached to a receiver")
        wa, wb = self._world_t(t0_s), self._world_t(t1_s)
        fs = self.sample_rate_hz
        n = int(math.ceil((wb - wa) * fs))
        robot = self.robot
        rx = robot.sim_receiver
        half = USABLE_FRACTION * fs / 2.0
        with self.world.lock:
            body = robot.body
            sources = [(tag, fish.position_at(0.5 * (wa + wb)), depth) for tag, fish, depth in rx.sources
                       if abs(tag.frequency_mhz - self.center_mhz) * 1e6 <= half]

            def rx_xy(ts):
                return np.array([body.position_at(float(x)) for x in ts], dtype=float).reshape(-1, 2)

            def alpha(ts):
                return np.array([body.heading_at(float(x)) + robot.antenna_angle(float(x)) for x in ts])

            got = rx.keyed.true_pulses(wa, wb, sources, rx_xy, alpha, rx.antenna, rx.propagation)
            for tag, _, _ in sources:  # the analytic chain on the same windows (keyed by pulse: no double)
                ts, rs = robot.pulses(tag.frequency_mhz, wa, wb)
                self.analytic.update({(tag.frequency_mhz, round(t, 6)): r for t, r in zip(ts.tolist(), rs.tolist())})
        pulses = [TruePulse(f"{tag.frequency_mhz:.4f}", tag.frequency_mhz, float(t), tag.schedule.width_s, float(p))
                  for tag, ts, ps in got for t, p in zip(ts.tolist(), ps.tolist())]
        rng = np.random.default_rng([rx.keyed.key, int(round(wa * 1e6)), int(round(self.center_mhz * 1e6))])
        x = synthesize(self.front, self.center_mhz, wa, n, Scene(pulses), rng)
        self.windows += 1
        return x, t0_s

    def close(self) -> None:
        _SOURCES.pop(self.token, None)

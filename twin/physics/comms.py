"""Radio links between robots and to the base: distance-dependent loss, latency, bursty
outages.

``LinkModel`` holds a link type's parameters and its pure functions. Loss probability grows
smoothly from ``base_loss`` at 0 m through ``loss_at_half_range`` to ``loss_at_range``, as
``base + (p_R - base) (d / R)^n`` with ``n = log2((p_R - base) / (p_half - base))``, and is
1 beyond ``range_m``. Latency is ``latency_s + 8 size / bandwidth_bps``.

``Link`` is one link's state: a Gilbert-Elliott style on/off continuous-time Markov chain
(outages start at ``outage_rate_per_h``, last exponentially ``outage_mean_s`` on average;
long-run outage fraction ``r m / (1 + r m)``, r per second), generated lazily forward in
time from its own child generator, so ``up_at`` may be queried in any order and the
outage timeline does not depend on how many messages are sent. Loss draws come from the
link's generator, one uniform per ``transmit`` whatever the outcome.

Presets (thesis ch 2 and 7.2.2; the numbers beyond range are engineering assumptions):
``ZIGBEE``: "low-bandwidth communication for up to one kilometer"; 250 kbps 802.15.4 PHY,
~20 kbps application throughput after CSMA, acks and API framing. ``WIFI``: robots to base
station, ~300 m with low antennas over water, ~5 Mbps useful. ``LOW_POWER``: the
ad-hoc network of the field trials that "could not communicate more than 10-20 meters
reliably": 10 % loss at 10 m, 80 % at 20 m.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class LinkModel:
    """Parameters of one link type: metres, probabilities, seconds, bits per second."""

    range_m: float
    loss_at_half_range: float
    loss_at_range: float
    base_loss: float = 0.01
    latency_s: float = 0.02
    bandwidth_bps: float = 20_000.0
    outage_rate_per_h: float = 0.0
    outage_mean_s: float = 10.0

    def __post_init__(self):
        if not (0 <= self.base_loss < self.loss_at_half_range < self.loss_at_range <= 1):
            raise ValueError("need 0 <= base_loss < loss_at_half_range < loss_at_range <= 1")
        if self.range_m <= 0 or self.bandwidth_bps <= 0 or self.outage_mean_s <= 0:
            raise ValueError("range_m, bandwidth_bps, outage_mean_s must be positive")

    @cached_property
    def exponent(self) -> float:
        """Shape ``n`` of the loss curve (d / R)^n."""
        return math.log2((self.loss_at_range - self.base_loss)
                         / (self.loss_at_half_range - self.base_loss))

    def loss_probability(self, distance_m):
        """Probability a message is lost at ``distance_m`` (scalar or array); 1 beyond range."""
        if isinstance(distance_m, (float, int)):
            if distance_m > self.range_m:
                return 1.0
            x = max(distance_m, 0.0) / self.range_m
            return self.base_loss + (self.loss_at_range - self.base_loss) * x**self.exponent
        d = np.asarray(distance_m, dtype=float)
        x = np.clip(d / self.range_m, 0.0, 1.0)
        p = self.base_loss + (self.loss_at_range - self.base_loss) * x**self.exponent
        p = np.where(d > self.range_m, 1.0, p)
        return float(p) if p.ndim == 0 else p

    def latency(self, size_bytes: float) -> float:
        """Delivery delay of a ``size_bytes`` message, seconds."""
        return self.latency_s + 8.0 * size_bytes / self.bandwidth_bps

    @property
    def outage_fraction(self) -> float:
        """Long-run fraction of time the link is down."""
        rm = self.outage_rate_per_h / 3600.0 * self.outage_mean_s
        return rm / (1.0 + rm)


ZIGBEE = LinkModel(range_m=1000.0, loss_at_half_range=0.05, loss_at_range=0.5,
                   base_loss=0.01, latency_s=0.03, bandwidth_bps=20_000.0,
                   outage_rate_per_h=2.0, outage_mean_s=15.0)
WIFI = LinkModel(range_m=300.0, loss_at_half_range=0.02, loss_at_range=0.5,
                 base_loss=0.005, latency_s=0.005, bandwidth_bps=5_000_000.0,
                 outage_rate_per_h=1.0, outage_mean_s=10.0)
LOW_POWER = LinkModel(range_m=20.0, loss_at_half_range=0.1, loss_at_range=0.8,
                      base_loss=0.02, latency_s=0.02, bandwidth_bps=50_000.0,
                      outage_rate_per_h=2.0, outage_mean_s=10.0)
PRESETS = {"zigbee": ZIGBEE, "wifi": WIFI, "low_power": LOW_POWER}


class Link:
    """One link's outage timeline (starts up at ``t0_s``) and message fate."""

    _BLOCK = 64  # on/off pairs drawn per extension of the timeline

    def __init__(self, model: LinkModel, rng: np.random.Generator, t0_s: float = 0.0):
        self.model = model
        self.rng = rng
        self._orng = rng.spawn(1)[0]  # outage timeline: independent of message traffic
        self._t0 = float(t0_s)
        self._switch: list[float] = []  # alternating down, up, down, ... times
        self._horizon = self._t0
        self._rate = model.outage_rate_per_h / 3600.0

    def _extend(self, t: float) -> None:
        while self._horizon <= t:
            n = self._BLOCK
            up = self._orng.exponential(1.0 / self._rate, n)
            down = self._orng.exponential(self.model.outage_mean_s, n)
            steps = np.column_stack([up, down]).ravel()
            times = self._horizon + np.cumsum(steps)
            self._switch.extend(times.tolist())
            self._horizon = self._switch[-1]

    def up_at(self, t_s: float) -> bool:
        """True if the link is not in an outage at ``t_s`` (any order of queries)."""
        t = float(t_s)
        if self._rate <= 0 or t < self._t0:
            return True
        self._extend(t)
        return bisect_right(self._switch, t) % 2 == 0

    def transmit(self, t_s: float, distance_m: float, size_bytes: float
                 ) -> tuple[bool, float, str]:
        """Send ``size_bytes`` over ``distance_m`` at ``t_s``: (delivered, latency_s, reason),
        reason in {"", "out of range", "outage", "lost"}; latency_s is the delivery delay
        (returned also for failures: the sender's airtime)."""
        u = self.rng.random()
        lat = self.model.latency(size_bytes)
        if distance_m > self.model.range_m:
            return False, lat, "out of range"
        if not self.up_at(t_s):
            return False, lat, "outage"
        if u < self.model.loss_probability(distance_m):
            return False, lat, "lost"
        return True, lat, ""

"""Link model: loss curve, empirical loss within binomial bounds, outages, determinism."""

import dataclasses

import numpy as np
import pytest
from scipy.stats import binom

from twin.physics.comms import LOW_POWER, PRESETS, WIFI, ZIGBEE, Link, LinkModel


def test_loss_curve_hits_its_anchor_points():
    for m in PRESETS.values():
        R = m.range_m
        assert m.loss_probability(0.0) == pytest.approx(m.base_loss)
        assert m.loss_probability(R / 2) == pytest.approx(m.loss_at_half_range)
        assert m.loss_probability(R) == pytest.approx(m.loss_at_range)
        assert m.loss_probability(R * 1.0001) == 1.0
        d = np.linspace(0, R, 1001)
        assert np.all(np.diff(m.loss_probability(d)) >= 0)
    assert ZIGBEE.range_m == 1000.0  # thesis ch 2: "up to one kilometer"
    assert LOW_POWER.loss_probability(10.0) == pytest.approx(0.1)  # reliable to ~10 m (7.2.2)
    assert LOW_POWER.loss_probability(20.0) >= 0.5  # not beyond ~20 m


def test_latency():
    assert ZIGBEE.latency(1000) == pytest.approx(0.03 + 8000 / 20_000)
    assert WIFI.latency(0) == pytest.approx(0.005)


@pytest.mark.parametrize("model", [ZIGBEE, LOW_POWER])
def test_empirical_loss_within_binomial_bounds(model):
    quiet = dataclasses.replace(model, outage_rate_per_h=0.0)
    link = Link(quiet, np.random.default_rng(42))
    n = 20_000
    for frac in (0.0, 0.3, 0.5, 0.8, 1.0):
        d = frac * model.range_m
        p = model.loss_probability(d)
        lost = sum(not link.transmit(float(i), d, 50)[0] for i in range(n))
        lo, hi = binom.interval(0.9999, n, p)
        assert lo <= lost <= hi, (d, lost / n, p)


def test_outage_fraction_and_reasons():
    m = LinkModel(range_m=100, loss_at_half_range=0.1, loss_at_range=0.5, base_loss=0.0,
                  outage_rate_per_h=6.0, outage_mean_s=60.0)
    link = Link(m, np.random.default_rng(7))
    t = np.random.default_rng(8).uniform(0, 2000 * 3600, 100_000)
    down = np.array([not link.up_at(x) for x in t])
    assert m.outage_fraction == pytest.approx(0.1 / 1.1)
    assert down.mean() == pytest.approx(0.1 / 1.1, abs=0.006)
    t_down = float(t[down][0])
    assert link.transmit(t_down, 10.0, 10) == (False, m.latency(10), "outage")
    assert link.transmit(t_down, 150.0, 10)[2] == "out of range"
    reasons = {link.transmit(float(x), 99.0, 10)[2] for x in t[~down][:200]}
    assert reasons == {"", "lost"}


def test_outage_timeline_independent_of_query_order_and_traffic():
    t = np.random.default_rng(1).uniform(0, 50 * 3600, 3000)
    a = Link(ZIGBEE, np.random.default_rng(5))
    b = Link(ZIGBEE, np.random.default_rng(5))
    for _ in range(500):
        b.transmit(0.0, 10.0, 10)  # traffic on b only
    ua = [a.up_at(x) for x in t]
    ub = [b.up_at(x) for x in reversed(t)][::-1]
    assert ua == ub and not all(ua)
    c = Link(ZIGBEE, np.random.default_rng(5))
    d = Link(ZIGBEE, np.random.default_rng(5))
    assert [c.transmit(x, 600.0, 80) for x in t] == [d.transmit(x, 600.0, 80) for x in t]

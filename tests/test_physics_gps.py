"""GPS error model: Gauss-Markov statistics, dropouts, dead reckoning, determinism."""

import math

import numpy as np
import pytest

from twin.physics.gps import GpsErrorModel


def _model(seed, **kw):
    return GpsErrorModel(np.random.default_rng(seed), **kw)


def test_stationary_std_and_autocorrelation_on_a_grid():
    sigma, tau = 2.5, 60.0
    m = _model(1, sigma_m=sigma, tau_s=tau, dropout_rate_per_h=0.0)
    ex, ey, fix = m.sample_many(np.arange(200_000) * (tau / 10))
    assert fix.all()
    for e in (ex, ey):
        assert e.std() == pytest.approx(sigma, rel=0.03)
        assert abs(e.mean()) < 0.1
        r = np.corrcoef(e[:-10], e[10:])[0, 1]  # lag = tau
        assert r == pytest.approx(math.exp(-1), abs=0.025)
    assert abs(np.corrcoef(ex, ey)[0, 1]) < 0.03  # independent axes


def test_exact_discretization_with_irregular_query_times():
    """Pairs (t, t + tau) separated by random gaps: statistics do not depend on dt."""
    tau = 60.0
    m = _model(2, sigma_m=3.0, tau_s=tau, dropout_rate_per_h=0.0)
    rng = np.random.default_rng(9)
    t, a, b = 0.0, [], []
    for gap in rng.exponential(3 * tau, 20_000):
        t += gap
        a.append(m.sample(t)[0])
        b.append(m.sample(t + tau)[0])
        t += tau
    a, b = np.array(a), np.array(b)
    assert a.std() == pytest.approx(3.0, rel=0.03)
    assert np.corrcoef(a, b)[0, 1] == pytest.approx(math.exp(-1), abs=0.02)
    # a second query at the same time returns the same error
    assert m.sample(t)[:2] == m.sample(t)[:2]


def test_dropout_fraction_matches_the_markov_chain():
    rate_h, mean_s = 6.0, 60.0
    m = _model(3, dropout_rate_per_h=rate_h, dropout_mean_s=mean_s)
    _, _, fix = m.sample_many(np.arange(0, 1000 * 3600, 20.0))
    rm = rate_h / 3600 * mean_s
    assert m.no_fix_fraction == pytest.approx(rm / (1 + rm))
    assert (~fix).mean() == pytest.approx(rm / (1 + rm), abs=0.006)
    # outages seen on the 20 s grid: rate * time in fix * P(an outage covers a grid point),
    # P = E[min(L / 20, 1)] = (m / 20)(1 - exp(-20 / m)) for exponential L of mean m
    seen = rate_h * 1000 / (1 + rm) * (mean_s / 20) * (1 - math.exp(-20 / mean_s))
    starts = np.count_nonzero(fix[:-1] & ~fix[1:])
    assert starts == pytest.approx(seen, rel=0.05)


def test_dead_reckoning_error_grows_at_drift_speed():
    drift = 0.2
    d = []
    for seed in range(3000):
        m = _model(seed, drift_mps=drift, start_with_fix=False, dropout_mean_s=1e12)
        e0 = m.sample(0.0)
        e1 = m.sample(100.0)
        assert not e0[2] and not e1[2]
        d.append(e1[0] - e0[0])
    assert np.std(d) == pytest.approx(drift * 100.0, rel=0.05)


def test_heading_error_bias_plus_white_noise():
    sh, sb = math.radians(3), math.radians(2)
    m = _model(4, heading_sigma_rad=sh, heading_bias_sigma_rad=sb, heading_bias_tau_s=600.0)
    t = np.arange(0, 40_000 * 1800.0, 1800.0)  # 3 bias time constants apart
    h = np.array([m.heading_error(x) for x in t])
    assert h.std() == pytest.approx(math.hypot(sh, sb), rel=0.03)
    pairs = []
    for k in range(20_000):  # two readings at one instant differ only by white noise
        tk = t[-1] + 10.0 + k
        pairs.append(m.heading_error(tk) - m.heading_error(tk))
    assert np.std(pairs) == pytest.approx(math.sqrt(2) * sh, rel=0.03)


def test_determinism_and_monotone_queries():
    times = np.cumsum(np.random.default_rng(5).exponential(7.0, 500))
    a = _model(11, dropout_rate_per_h=30.0).sample_many(times)
    b = _model(11, dropout_rate_per_h=30.0).sample_many(times)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    m = _model(11)
    m.sample(10.0)
    with pytest.raises(ValueError):
        m.sample(9.0)
    with pytest.raises(ValueError):
        m.heading_error(-1.0)


def test_normals_drawn_in_blocks_are_the_single_draws(monkeypatch):
    """The model takes its normal draws a block at a time and rewinds the generator before
    each exponential (outage) draw: any block size gives the outputs of single draws, bit
    for bit, through fixes lost and regained and interleaved heading queries."""
    import twin.physics.gps as gps_mod

    times = np.cumsum(np.random.default_rng(1).exponential(1.5, 4000))
    runs = []
    for block in (1, 7, 256):
        monkeypatch.setattr(gps_mod, "NORMAL_BLOCK", block)
        m = gps_mod.GpsErrorModel(np.random.default_rng(3), dropout_rate_per_h=60.0, dropout_mean_s=30.0)
        runs.append([(m.sample(t), m.heading_error(t)) for t in times])
    assert runs[0] == runs[1] == runs[2]
    assert not all(fix for (_, _, fix), _ in runs[0]) and any(fix for (_, _, fix), _ in runs[0])  # outages happened


@pytest.mark.parametrize("block", [5, 256])
def test_knots_in_one_loop_are_the_calls_one_by_one(block, monkeypatch):
    """``sample_headings`` (the simulated GPS's grid of knots) gives what ``sample`` then
    ``heading_error`` give at each time, through many dropouts and uneven steps (and
    blocks of normals that end inside a knot's four draws)."""
    import twin.physics.gps as gps_mod

    monkeypatch.setattr(gps_mod, "NORMAL_BLOCK", block)
    times = np.concatenate([np.arange(0.0, 4000.0, 2.0), 4000.0 + np.cumsum(np.random.default_rng(5).uniform(0, 9, 300))])
    times = np.concatenate([times[:50], times[49:50], times[50:]])  # a repeated time too
    one, many = _model(8, dropout_rate_per_h=40.0, dropout_mean_s=30.0), _model(8, dropout_rate_per_h=40.0,
                                                                                  dropout_mean_s=30.0)
    expect = []
    for t in times:
        ex, ey, fix = one.sample(t)
        expect.append((float(ex), float(ey), bool(fix), float(one.heading_error(t))))
    got = many.sample_headings(times[:700].tolist()) + many.sample_headings(times[700:].tolist())
    assert got == expect
    assert 0 < sum(not g[2] for g in got) < len(got)  # some knots without a fix
    with pytest.raises(ValueError):
        many.sample_headings([1.0])


def test_knots_after_the_clocks_parted_are_the_calls_one_by_one():
    """A position query alone (its clock ahead of the heading's) before the knots: the first
    knot takes the general path, the rest the run of common knots, the same floats as the
    calls one by one."""
    one, many = _model(9), _model(9)
    one.sample(3.0)
    many.sample(3.0)
    times = np.arange(4.0, 1000.0, 2.0)
    expect = []
    for t in times:
        ex, ey, fix = one.sample(t)
        expect.append((float(ex), float(ey), bool(fix), float(one.heading_error(t))))
    assert many.sample_headings(times.tolist()) == expect

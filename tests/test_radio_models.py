"""Unit tests of the radio physics: tag schedule, propagation formulas, loop antenna,
site multipath, receiver, servo."""

import math

import numpy as np
import pytest

from twin.physics import propagation as prop
from twin.physics.antenna import LoopAntenna, SiteMultipath
from twin.physics.receiver import ReceiverModel, receive
from twin.physics.servo import ServoModel, sweep_angles
from twin.physics.tag import TagSchedule, unique_frequencies

# ---------------------------------------------------------------- tag schedule


def test_pulse_rate_and_jitter_bounds():
    s = TagSchedule(period_s=1 / 1.1, jitter_s=0.02, width_s=0.02, phase_s=0.3, seed=7)
    t = s.pulse_times(0.0, 3600.0)
    assert abs(t.size / 3600.0 - 1.1) < 0.002
    k = np.round((t - 0.3) / s.period_s)
    jitter = t - (0.3 + k * s.period_s)
    assert np.all(np.abs(jitter) <= 0.02 + 1e-12)
    assert jitter.std() > 0.008  # uniform on +-20 ms: std 11.5 ms
    assert np.all(np.diff(t) > 0)


def test_schedule_is_the_same_whatever_windows_are_asked():
    a = TagSchedule(seed=3, phase_s=0.1)
    b = TagSchedule(seed=3, phase_s=0.1)
    whole = a.pulse_times(0.0, 2000.0)
    # b asked backwards in odd windows, crossing jitter-block boundaries
    edges = np.linspace(0.0, 2000.0, 53)
    parts = [b.pulse_times(t0, t1) for t0, t1 in zip(edges[:-1], edges[1:])][::-1]
    merged = np.unique(np.concatenate(parts[::-1]))
    np.testing.assert_array_equal(merged, whole)
    assert TagSchedule(seed=4, phase_s=0.1).pulse_times(0, 50).tolist() != whole[:55].tolist()


@pytest.mark.parametrize("seed", [0, 7, 2**32 - 1, 2**32, 2**63 - 25])
def test_schedule_blocks_are_drawn_from_the_generator_seeded_by_seed_and_block(seed):
    s = TagSchedule(jitter_s=0.02, phase_s=0.3, seed=seed, block=64)
    for b in (0, 1, 2**32 + 3):
        jit = np.random.default_rng([seed, b]).uniform(-0.02, 0.02, 64)
        assert np.array_equal(s._block(b), 0.3 + np.arange(b * 64, (b + 1) * 64, dtype=float) * s.period_s + jit)


def test_a_generator_seeded_by_array_operations_draws_as_numpys():
    from twin.physics import seedseq

    assert seedseq.seeding_is_numpys()
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 4, 5, 9):
        for _ in range(50):
            w = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
            got, want = seedseq.generator(w), np.random.default_rng(w)
            assert got.bit_generator.state == want.bit_generator.state
            assert np.array_equal(got.uniform(-0.02, 0.02, 7), want.uniform(-0.02, 0.02, 7))


def test_pcg64_state_in_plain_integers_is_numpys():
    from twin.physics import seedseq

    rng = np.random.default_rng(6)
    for n in (1, 3, 5):
        for _ in range(100):
            w = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
            state, inc = seedseq.pcg_seeded(np.random.SeedSequence(w).pool.tolist())
            assert np.random.default_rng(w).bit_generator.state["state"] == {"state": state, "inc": inc}


def test_the_seeding_shortcut_is_off_when_it_is_not_numpys(monkeypatch):
    from twin.physics import seedseq

    monkeypatch.setattr(seedseq, "_CHECKED", [])
    monkeypatch.setattr(seedseq, "_HB_MUL", seedseq._HB_MUL + np.uint32(2))
    assert not seedseq.seeding_is_numpys()


def test_schedule_blocks_without_the_seeding_shortcut_are_the_same(monkeypatch):
    """A numpy whose seeding failed ``seeding_is_numpys`` builds each block's generator."""
    from twin.physics import seedseq

    fast = TagSchedule(seed=2**40 + 9, phase_s=0.2)
    want = [fast._block(b) for b in (0, 3, 2**33)]
    monkeypatch.setattr(seedseq, "_CHECKED", [False])
    slow = TagSchedule(seed=2**40 + 9, phase_s=0.2)
    monkeypatch.setattr(seedseq, "generator", None)
    assert all(np.array_equal(slow._block(b), w) for b, w in zip((0, 3, 2**33), want))


def test_window_overlap_by_width():
    s = TagSchedule(period_s=1.0, jitter_s=0.0, width_s=0.02, phase_s=0.5, seed=1)
    assert s.pulse_times(0.51, 0.6).tolist() == [0.5]  # started 10 ms before, still on
    assert s.pulse_times(0.53, 1.4).size == 0  # over before the window
    assert s.pulse_times(0.0, 0.5).size == 0  # starts exactly at t1: next window
    assert s.count(0.0, 10.0) == 10
    dwell = s.pulse_times(2.0, 5.0)
    assert dwell.tolist() == [2.5, 3.5, 4.5]


def test_unique_frequencies():
    f = unique_frequencies(20, np.random.default_rng(0))
    assert len(set(f.tolist())) == 20 and f.min() >= 48.0 and f.max() <= 50.0
    assert np.min(np.diff(np.sort(f))) >= 0.01 - 1e-9


# ---------------------------------------------------------------- propagation


def test_water_absorption_general_form_and_good_conductor_limit():
    # fresh water at 49 MHz is a low-loss dielectric: alpha ~ (sigma/2) eta0 / sqrt(eps_r)
    a = prop.water_alpha_np_per_m(300.0, 49.0)
    assert a == pytest.approx(0.03 / 2 * 376.73 / math.sqrt(80.0), rel=0.01)
    assert prop.NP_TO_DB * a == pytest.approx(5.5, abs=0.1)
    # sea water (50 000 uS/cm = 5 S/m): sigma >> omega eps, the skin-depth formula
    sea = prop.water_alpha_np_per_m(50_000.0, 49.0)
    assert sea == pytest.approx(math.sqrt(math.pi * 49e6 * prop.MU0 * 5.0), rel=0.05)
    # more conductive water and deeper tags lose more
    assert prop.water_attenuation_db(2.0, 600.0) > prop.water_attenuation_db(2.0, 300.0)
    assert prop.water_attenuation_db(4.5) - prop.water_attenuation_db(0.5) == pytest.approx(4.0 * 5.47, abs=0.3)
    assert 3.0 < prop.interface_loss_db() < 6.0


def test_path_loss_slopes():
    f = 49.0
    assert prop.wavelength_m(f) == pytest.approx(6.12, abs=0.01)
    assert prop.path_loss_db(10.0) == pytest.approx(float(prop.free_space_loss_db(10.0, f)), abs=1e-9)
    assert prop.path_loss_db(100.0) - prop.path_loss_db(10.0) == pytest.approx(40.0)
    assert prop.path_loss_db(0.1) == prop.path_loss_db(1.0)  # near field held
    p = prop.Propagation()
    for d in (3.0, 30.0, 150.0):
        assert p.range_for_loss_m(p.loss_db(d, 1.0), 1.0) == pytest.approx(d, rel=1e-9)


def test_ice_and_snow_cost():
    assert prop.ice_snow_attenuation_db(0.0, 0.0) == 0.0
    winter = prop.Propagation(ice_m=0.4, snow_m=0.1)
    assert winter.loss_db(50.0, 1.0) - prop.Propagation().loss_db(50.0, 1.0) == pytest.approx(3.0)
    assert prop.ice_snow_attenuation_db(0.8, 0.3) > prop.ice_snow_attenuation_db(0.4, 0.1)


def test_shadowing_is_smooth_and_has_its_sigma():
    f = prop.ShadowingField(4.0, 30.0, seed=5)
    xy = np.random.default_rng(1).uniform(-3000, 3000, (4000, 2))
    v = f.at_many(xy)
    assert abs(v.mean()) < 0.5 and v.std() == pytest.approx(4.0, rel=0.15)
    assert abs(f.at(10.0, 10.0) - f.at(10.5, 10.0)) < 0.5  # correlated at half a metre
    far = np.array([f.at(x, 0.0) for x in np.arange(0, 3000, 150)])
    near = np.array([f.at(x + 1.0, 0.0) for x in np.arange(0, 3000, 150)])
    assert np.corrcoef(far, near)[0, 1] > 0.95
    assert f.at(12.0, 34.0) == prop.ShadowingField(4.0, 30.0, seed=5).at(12.0, 34.0)


# ---------------------------------------------------------------- antenna


def test_loop_pattern_symmetric_max_on_plane_nulls_on_axis():
    ant = LoopAntenna()
    phi = np.radians(np.arange(-180, 180, 5.0))
    g = ant.gain_db(phi)
    np.testing.assert_allclose(g, ant.gain_db(phi + math.pi), atol=1e-9)  # z and z+pi equal
    assert g.max() == pytest.approx(0.0) and ant.gain_db(0.0) == pytest.approx(0.0)
    assert ant.gain_db(math.pi / 2) == pytest.approx(-25.0, abs=0.01)  # null depth
    assert ant.gain_db(math.radians(45)) == pytest.approx(-3.0, abs=0.05)  # 90 deg beamwidth


def test_front_back_beamwidth_null_depth_configurable():
    ant = LoopAntenna(front_back_db=6.0, null_depth_db=20.0, beamwidth_deg=70.0)
    assert ant.gain_db(0.0) - ant.gain_db(math.pi) == pytest.approx(6.0, abs=0.05)
    sym = LoopAntenna(null_depth_db=20.0, beamwidth_deg=70.0)
    assert sym.gain_db(math.radians(35)) == pytest.approx(-3.0, abs=0.05)
    assert sym.gain_db(math.pi / 2) == pytest.approx(-20.0, abs=0.01)


@pytest.mark.parametrize("ant", [LoopAntenna(), LoopAntenna(front_back_db=6.0, beamwidth_deg=70.0, peak_gain_dbi=2.0)])
def test_the_gain_bound_at_a_loop_angle_is_never_below_the_gain(ant):
    """``gain_bound_db`` with the sum of the scattered amplitudes, or of each amplitude
    times its wave's voltage, bounds ``gain_multipath_db`` (and is near it without them)."""
    mp = SiteMultipath(seed=[3, 4])
    rng = np.random.default_rng(2)
    xy = rng.uniform(-500.0, 500.0, (4000, 2))
    amps, th = mp.at_many(xy)
    alpha, theta = rng.uniform(-4.0, 4.0, 4000), rng.uniform(-4.0, 4.0, 4000)
    gain = ant.gain_multipath_db(alpha, theta, amps, th)
    power = np.sum(np.abs(amps) ** 2, axis=1)
    loose = ant.gain_bound_db(alpha, theta, mp.max_amplitude_sum, mp.n_paths * mp._rho**2)
    tight = ant.gain_bound_db(alpha, theta, mp._rho * np.abs(ant.voltage(alpha[:, None] - th)).sum(axis=1), power)
    assert np.all(gain <= tight) and np.all(tight <= loose + 1e-9)
    assert np.all(loose <= 20.0 * math.log10(1.0 + mp.max_amplitude_sum) + ant.peak_gain_dbi + 1e-9)
    alone = ant.gain_multipath_db(alpha, theta)
    assert np.allclose(ant.gain_bound_db(alpha, theta, 0.0, 0.0), alone, atol=1e-8)


def _gain_one(ant, alpha, theta, amps, thetas):
    """The gain at one loop angle as the code before ``gains_at_db`` computed it (the same floats)."""
    def volt(phi):
        c = math.cos(phi)
        sv = c if ant._cos_law else math.copysign(abs(c) ** (ant._q / 2.0), c)
        return (sv + ant._b) / (1.0 + ant._b) if ant._b else sv

    vr, vi, total = volt(alpha - theta), 0.0, 1.0
    for a, th in zip(amps, thetas):
        c = volt(alpha - th)
        vr += a.real * c
        vi += a.imag * c
        total += a.real * a.real + a.imag * a.imag
    return 10.0 * math.log10((1.0 - ant._floor) * (vr * vr + vi * vi) + ant._floor * total) + ant.peak_gain_dbi


@pytest.mark.parametrize("ant", [LoopAntenna(), LoopAntenna(front_back_db=6.0, beamwidth_deg=70.0, peak_gain_dbi=2.0)])
def test_the_gains_of_a_sweep_at_rest_are_each_angle_alone(ant):
    """``gains_at_db`` (many loop angles, one set of waves) gives each angle the float that
    ``gain_at_db`` gives it alone, and both are ``gain_multipath_db`` to round-off."""
    mp = SiteMultipath(seed=[3, 4])
    rng = np.random.default_rng(5)
    for x, y in rng.uniform(-300.0, 300.0, (20, 2)):
        amps, th = mp.at_list(x, y)
        alphas, thetas = rng.uniform(-4.0, 4.0, 24).tolist(), rng.uniform(-4.0, 4.0, 24).tolist()
        many = ant.gains_at_db(alphas, thetas, amps, th)
        assert many == [ant.gain_at_db(a, t, amps, th) for a, t in zip(alphas, thetas)] \
            == [_gain_one(ant, a, t, amps, th) for a, t in zip(alphas, thetas)]
        ref = ant.gain_multipath_db(np.array(alphas), np.array(thetas), np.array(amps), np.array(th))
        assert np.allclose(many, ref, rtol=0.0, atol=1e-9)
    assert ant.gains_at_db([0.3, 1.1], [0.2, -0.4]) == [ant.gain_at_db(0.3, 0.2), ant.gain_at_db(1.1, -0.4)]
    assert ant.gains_at_db([], []) == []


@pytest.mark.parametrize("ant", [LoopAntenna(), LoopAntenna(front_back_db=6.0, peak_gain_dbi=2.0, multipath=0.6)])
def test_the_gain_bound_from_the_float32_fields_is_never_below_the_gain(ant):
    """``TagFields.multipath_near``: each float32 field within its stated error of the float64
    one; ``gain_range_near_db`` from them around ``gain_multipath_db`` (on a 2 km lake its
    top ten times nearer it than ``gain_bound_db``: the error grows with the offsets), also
    with fields at 0 (no direction or phase known: a slack of 2)."""
    from twin.physics.radio import TagFields, TagRadio, _scale

    tags = [TagRadio.build(48.0 + 0.01 * i, 40 + i) for i in range(3)]
    fields = TagFields()
    rows = fields.rows(tags, ant)
    rng = np.random.default_rng(5)
    n = 3000
    xy = rng.uniform(-3000.0, 3000.0, (n, 2))
    ti = rows[rng.integers(0, 3, n)]
    alpha, theta = rng.uniform(-7.0, 7.0, n), rng.uniform(-4.0, 4.0, n)
    near, err = fields.multipath_near(xy, ti)
    g, d = fields.multipath_at(xy, ti)
    exact = np.concatenate([g, d], axis=1) / math.sqrt(2.0 / 48)
    assert np.all(np.abs(near - exact) <= err[:, None])
    assert np.median(err) < 0.05  # of sums of 48 cosines (rms 4.9), at up to 4 km
    gain, k = np.empty(n), tags[0].multipath.n_paths
    for r in set(ti.tolist()):
        s = ti == r
        amps, th = tags[r].multipath.at_many(xy[s])
        gain[s] = ant.gain_multipath_db(alpha[s], theta[s], amps * _scale(tags[r], ant), th)
    low, bound = ant.gain_range_near_db(alpha, theta, fields.amp[ti], near, err, fields.amp_power[ti])
    loose = ant.gain_bound_db(alpha, theta, fields.amp_sum[ti], fields.amp_power[ti])
    lake = np.abs(xy).max(axis=1) < 1000.0
    assert np.all(low <= gain) and np.all(gain <= bound)
    assert np.median((bound - gain)[lake]) < 0.1 * np.median((loose - gain)[lake])
    near[:5, k:2 * k] = near[:5, :k] = 0.0  # phases unknown
    near[5:10, 3 * k:] = near[5:10, 2 * k:3 * k] = 0.0  # directions unknown
    low, blind = ant.gain_range_near_db(alpha[:10], theta[:10], fields.amp[ti[:10]], near[:10], err[:10],
                                        fields.amp_power[ti[:10]])
    assert np.all(low <= gain[:10]) and np.all(gain[:10] <= blind) and np.all(np.isfinite(blind))


def test_the_phase_reduction_is_within_its_stated_error():
    """``radio._reduced``: c within 2u' |a| + 3u' pi (u' = 2^-53) of a - 2 pi k for its k,
    computed with 2 pi to 60 digits as an exact rational, and |c| <= pi + 2^-50 (|a| + pi);
    the error reaches more than half its bound (a bound half as wide would fail)."""
    from fractions import Fraction

    from twin.physics.radio import _reduced

    two_pi = 2 * Fraction("3.14159265358979323846264338327950288419716939937510582097494459")
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-10.0, 10.0, 2000), rng.uniform(-1e4, 1e4, 4000), rng.uniform(-1e6, 1e6, 4000),
                        [0.0, math.pi, -math.pi, 3 * math.pi, 1e9]])
    c = _reduced(a)
    k = np.rint(a * (0.5 / math.pi))
    u = 2.0**-53
    err = np.array([abs(float(Fraction(ci) - (Fraction(ai) - int(ki) * two_pi)))
                    for ai, ci, ki in zip(a.tolist(), c.tolist(), k.tolist())])
    bound = 2 * u * np.abs(a) + 3 * u * math.pi
    assert np.all(err <= bound) and (err / bound).max() > 0.5
    assert np.all(np.abs(c) <= math.pi + 2.0**-50 * (np.abs(a) + math.pi))


@pytest.mark.parametrize("ant", [LoopAntenna(), LoopAntenna(front_back_db=6.0, peak_gain_dbi=2.0, multipath=0.6)])
def test_the_gain_range_holds_for_any_fields_within_their_error(ant):
    """``gain_range_near_db`` around the gain of the exact fields when the approximate ones
    are off by up to ``err`` in every component, at the box's corners (the largest moves)
    and inside it, ``err`` from 1e-3 to 10 (some vectors then lost: a chord of 2)."""
    from twin.physics.radio import TagFields, TagRadio, _scale

    tag = TagRadio.build(48.3, 77)
    fields = TagFields()
    rows = fields.rows([tag], ant)
    rng = np.random.default_rng(12)
    n = 4000
    xy = rng.uniform(-500.0, 500.0, (n, 2))
    ti = np.repeat(rows, n)
    alpha, theta = rng.uniform(-7.0, 7.0, n), rng.uniform(-4.0, 4.0, n)
    g, d = fields.multipath_at(xy, ti)
    exact = np.concatenate([g, d], axis=1) / math.sqrt(2.0 / 48)
    amps, th = tag.multipath.at_many(xy)
    gain = ant.gain_multipath_db(alpha, theta, amps * _scale(tag, ant), th)
    err = 10.0 ** rng.uniform(-3.0, 1.0, n)
    for step in (rng.choice([-1.0, 1.0], exact.shape), rng.uniform(-1.0, 1.0, exact.shape)):
        lo, hi = ant.gain_range_near_db(alpha, theta, fields.amp[ti], exact + step * err[:, None], err,
                                        fields.amp_power[ti])
        assert np.all(lo <= gain) and np.all(gain <= hi)
    assert np.median((hi - lo)[err < 2e-3]) < 0.05


@pytest.mark.parametrize("model", [ReceiverModel(), ReceiverModel(quantization_db=0.0), ReceiverModel(rssi_noise_db=0.0),
                                   ReceiverModel(miss_prob=0.0)])
def test_a_settled_pulse_is_measured_the_same_anywhere_within_its_bounds(model):
    """``ReceiverModel.settled``: every power within the bounds of a settled pulse gives the
    same kept mask and RSSI bits from ``measure_drawn`` (bounds around the threshold and
    0.1 dB steps, some very narrow); some are settled, some not."""
    rng = np.random.default_rng(8)
    n = 20_000
    lo = model.noise_floor_dbm + model.threshold_db + rng.uniform(-3.0, 3.0, n)
    hi = lo + rng.choice([0.0, 1e-6, 0.004, 0.03], n)
    e, u = model.draws(rng, n)
    sure = model.settled(lo, hi, e, u)
    assert 0 < np.count_nonzero(sure) < n
    ref_kept = None
    for x in (0.0, 0.5, 1.0, rng.uniform(0.0, 1.0, n)):
        s = lo + x * (hi - lo)
        _, kept = model.measure_drawn(s, e, u)
        r = np.full(n, np.nan)
        r[kept] = model.measure_drawn(s, e, u)[0]
        if ref_kept is None:
            ref_kept, ref_r = kept, r
        assert np.array_equal(kept[sure], ref_kept[sure])
        assert r[sure].tobytes() == ref_r[sure].tobytes()


def test_multipath_keeps_the_pi_symmetry_but_moves_the_peak():
    ant = LoopAntenna()
    mp = SiteMultipath(seed=11)
    alpha = np.radians(np.arange(-180, 180, 0.5))
    shifts = []
    for x in np.arange(0.0, 400.0, 20.0):
        amps, th = mp.at(x, 0.0)
        assert amps.shape == (6,) and np.allclose(np.abs(amps), math.sqrt(10 ** -0.75 / 6))
        g = ant.gain_multipath_db(alpha, 0.3, amps, th)
        np.testing.assert_allclose(g, ant.gain_multipath_db(alpha + math.pi, 0.3, amps, th), atol=1e-9)
        peak = alpha[np.argmax(g)]
        shifts.append(math.degrees((peak - 0.3 + math.pi / 2) % math.pi - math.pi / 2))
    shifts = np.array(shifts)
    assert 4.0 < shifts.std() < 25.0  # a site error of the order of the thesis' 15 deg
    assert np.abs(shifts).max() > 2.0
    # same place, same paths; a few metres away, other phases
    a1, _ = mp.at(50.0, 50.0)
    np.testing.assert_array_equal(a1, SiteMultipath(seed=11).at(50.0, 50.0)[0])
    a2, _ = mp.at(56.0, 50.0)
    assert np.abs(np.angle(a1 / a2)).mean() > 0.3
    many, _ = mp.at_many(np.array([[50.0, 50.0], [56.0, 50.0]]))
    np.testing.assert_allclose(many[0], a1)


# ---------------------------------------------------------------- receiver


def test_receive_threshold_misses_noise_quantization():
    rng = np.random.default_rng(0)
    strong = np.full(20000, -90.0)
    r, kept = receive(strong, rng, noise_floor_dbm=-125, threshold_db=6, miss_prob=0.1,
                      rssi_noise_db=1.5, quantization_db=0.5)
    assert kept.mean() == pytest.approx(0.9, abs=0.01)
    assert r.size == kept.sum() and r.mean() == pytest.approx(-90.0, abs=0.05)
    assert r.std() == pytest.approx(1.5, abs=0.1)
    assert np.allclose(r / 0.5, np.round(r / 0.5))
    weak = np.full(5000, -140.0)  # 15 dB under the floor: only noise
    r, kept = receive(weak, rng, miss_prob=0.0)
    assert kept.mean() < 0.001
    edge = receive(np.full(20000, -125.0 + 4.74), rng, miss_prob=0.0, quantization_db=0.0)[1]
    assert edge.mean() == pytest.approx(0.5, abs=0.03)  # S + N at floor + 6 dB: half the pulses
    assert receive(np.empty(0), rng)[0].size == 0


def test_receiver_windows_and_passband():
    m = ReceiverModel()
    assert m.window(10.0, 3.0) == (10.0 + m.tune_s, 13.0 + m.tune_s)
    scan = m.scan_windows([48.1, 48.2, 48.3], 0.5, 0.0)
    assert [round(s[2] - s[1], 9) for s in scan] == [0.5] * 3
    assert scan[-1][2] == pytest.approx(3 * (m.tune_s + 0.5))
    assert m.hears(48.100, 48.1015) and not m.hears(48.100, 48.110)
    t, r = ReceiverModel(false_alarm_rate_hz=1.0).false_alarms(0.0, 1000.0, np.random.default_rng(1))
    assert 900 < t.size < 1100 and np.all(r >= m.noise_floor_dbm + m.threshold_db)


# ---------------------------------------------------------------- servo


def test_sweep_back_and_forth_within_cable_limits():
    s = ServoModel()
    a = s.sweep_angles(0.1)  # nearer the max? 0.1 rad: min is 3.24 rad away, max 2.78
    assert len(a) == 24 and a[0] == pytest.approx(s.max_angle_rad) and a[-1] == pytest.approx(-math.pi)
    back = s.sweep_angles(a[-1])
    assert back == a[::-1]  # the next sweep comes back
    assert np.allclose(np.diff(back), math.radians(15))
    assert len({round(math.degrees(x) % 360) for x in a}) == 24  # 24 distinct orientations
    assert len(sweep_angles(0.0, -math.pi, math.pi - math.radians(30), math.radians(30))) == 12


def test_servo_timing_and_clamp():
    s = ServoModel(speed_rad_s=math.radians(60), settle_s=0.5)
    assert s.move_time(0.0, math.radians(15)) == pytest.approx(0.25 + 0.5)
    assert s.move_time(1.0, 1.0) == 0.0
    assert s.clamp(4.0) == s.max_angle_rad and s.clamp(-4.0) == s.min_angle_rad
    # no wrap: from +165 to -180 deg the long way round, 345 deg
    assert s.travel_time(s.max_angle_rad, s.min_angle_rad) == pytest.approx(345 / 60)
    assert s.angle_at(0.125, 0.0, 0.0, math.radians(15)) == pytest.approx(math.radians(7.5))


@pytest.mark.parametrize("model", [ReceiverModel(), ReceiverModel(threshold_db=0.0), ReceiverModel(rssi_noise_db=0.0),
                                   ReceiverModel(miss_prob=0.0)])
def test_measuring_with_the_draws_taken_first_and_what_may_be_detected(model):
    """``measure_drawn`` with ``draws`` is ``measure`` bit for bit, and ``may_detect`` never
    leaves out a pulse ``measure`` keeps: powers packed around the detectable level, each
    bound at or a little above its power (the largest gain of the loop's pattern)."""
    rng = np.random.default_rng(4)
    need = model.audible_above_dbm(0.0)
    s = (need if math.isfinite(need) else model.noise_floor_dbm) + rng.uniform(-8.0, 8.0, 20_000)
    s[:50] = need - 1e-12 if math.isfinite(need) else s[:50]  # right at the edge
    r1, k1 = model.measure(s, np.random.default_rng(9))
    e, u = model.draws(np.random.default_rng(9), s.size)
    r2, k2 = model.measure_drawn(s, e, u)
    assert np.array_equal(r1, r2) and np.array_equal(k1, k2)
    for slack in (0.0, rng.uniform(0.0, 6.0, s.size)):
        may = model.may_detect(s + slack, e, u)
        assert not np.any(k1 & ~may)  # every kept pulse may be detected
        if model.threshold_db > 0:
            assert np.count_nonzero(may) < s.size  # and it leaves some out
    assert 0 < np.count_nonzero(k1) < s.size

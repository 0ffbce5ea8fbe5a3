"""The radio path gives every pulse the same numbers however its computation is batched:
a moving robot's dwell against the same window cut in 0.25 s pieces (the HIL emulator's
chunks), the fields at many points against one point at a time, and the seed's summary
pinned."""

from __future__ import annotations

import json
import platform
from pathlib import Path

import numpy as np
import pytest

from twin.physics.antenna import SiteMultipath
from twin.physics.fields import GaussianFieldBank
from twin.physics.vehicle import BOAT, plan_motion
from twin.scenario import load_scenario
from twin.sim.pulses import PulseNoise
from twin.sim.receiver import _Track
from twin.world import World, run

ROOT = Path(__file__).resolve().parents[1]
PINNED = {  # seed 7's summary, by the platform it was made on (``_platform``)
    "x86_64 AVX512_SKX numpy 2.4": "default_seed7_summary.json",
    "x86_64 AVX2 numpy 2.4": "default_seed7_summary_avx2.json",  # the same events; floats differ from 1e-15 relative
}


def _platform() -> str:
    """The CPU family, numpy's widest SIMD level for its cos/exp loops, and numpy's release:
    what the last bits of a float64 cos depend on (numpy dispatches per CPU)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as has
    except ImportError:  # numpy 1.x
        from numpy.core._multiarray_umath import __cpu_features__ as has

    level = next((k for k in ("AVX512_SKX", "AVX2", "ASIMD", "SSE2") if has.get(k)), "baseline")
    return f"{platform.machine()} {level} numpy {'.'.join(np.__version__.split('.')[:2])}"


def test_a_moving_robot_hears_the_same_pulses_however_time_is_cut():
    world = World(load_scenario(ROOT / "tests" / "data" / "hil.yaml"))
    rx = world.robots[0].receiver
    src = [(tag, fish.position_at(0.0), depth) for tag, fish, depth in rx.sources]
    tag_xy = np.asarray(src[0][1], dtype=float)
    f = src[0][0].frequency_mhz
    # drive past the tag, 10-60 m from it, turning: positions and loop angles change per pulse
    plan = plan_motion([tag_xy + (-60.0, 10.0), tag_xy + (0.0, 12.0), tag_xy + (40.0, 50.0)], limits=BOAT, t0_s=90.0)
    track = _Track(plan, 0.4)

    def listen(t0, t1):
        return rx.keyed.listen(f, t0, t1, src, track.positions, track.angles, rx.antenna, rx.propagation)

    whole_t, whole_r = listen(100.0, 160.0)
    assert whole_t.size > 40
    starts = np.arange(100.0, 160.0, 0.25)
    parts = [listen(a, a + 0.25) for a in starts]
    cut_t = np.concatenate([p[0][p[0] >= a] for p, a in zip(parts, starts)])
    cut_r = np.concatenate([p[1][p[0] >= a] for p, a in zip(parts, starts)])
    keep = whole_t >= 100.0
    assert np.array_equal(cut_t, whole_t[keep]) and np.array_equal(cut_r, whole_r[keep])
    # two-second dwells (the search's) agree too
    dw = [listen(a, a + 2.0) for a in np.arange(100.0, 160.0, 2.0)]
    dw_t = np.concatenate([p[0][p[0] >= a] for p, a in zip(dw, np.arange(100.0, 160.0, 2.0))])
    assert np.array_equal(dw_t, whole_t[keep])


def test_fields_at_many_points_are_each_point_alone_bit_for_bit():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-800.0, 800.0, size=(37, 2))
    bank = GaussianFieldBank(3, 30.0, seed=[5, 3])
    many = bank.at_many(xy)
    assert np.array_equal(many, np.array([bank.at(x, y) for x, y in xy]))
    assert np.array_equal(many[5:6], bank.at_many(xy[5:6]))
    mp = SiteMultipath(seed=[9, 4])
    amps, th = mp.at_many(xy)
    for i in (0, 17, 36):
        a1, t1 = mp.at(*xy[i])
        assert np.array_equal(amps[i], a1) and np.array_equal(th[i], t1)


def test_the_default_seed_gives_its_pinned_summary():
    """The default scenario's outcome for seed 7, pinned: a change of the radio path that
    moves any pulse's numbers shows here (and must be stated in the README). Pinned per
    platform: on another CPU or numpy release numpy's vectorized cos and exp (and BLAS)
    may round differently in the last bit, so the comparison is skipped on a platform
    without a pin (the same seed still gives the same summary run after run on one
    machine: test_world)."""
    if _platform() not in PINNED:
        pytest.skip(f"seed 7's summary was pinned on {', '.join(PINNED)}; this is {_platform()}")
    s = load_scenario(ROOT / "scenarios" / "default.yaml", overrides=[("seed", 7), ("mission.duration_s", 5400.0)])
    got = run(s)
    got.pop("wall_time_s", None)
    got.pop("source", None)
    pinned = json.loads((ROOT / "tests" / "data" / PINNED[_platform()]).read_text())
    assert json.loads(json.dumps(got, sort_keys=True, default=str)) == pinned


def test_keyed_noise_of_a_few_pulses_is_that_of_many():
    """A few pulses are hashed in Python integers, many in uint64 arrays: the same draws."""
    ids = np.cumsum(np.full(40, 0.9091)) + 0.1234
    many, few = PulseNoise(987654321, ids), PulseNoise(987654321, ids[3:6])
    assert np.array_equal(many.normal(0.0, 3.5, 40)[3:6], few.normal(0.0, 3.5, 3))
    assert np.array_equal(many.normal(0.0, 1.5, 40)[3:6], few.normal(0.0, 1.5, 3))
    assert np.array_equal(many.random(40)[3:6], few.random(3))
    assert np.all(few.random(3) < 1.0)


def test_keyed_rows_of_many_pulses_are_those_of_a_few_whatever_their_kind():
    """Many pulses take rows 0-2 at once (the normal deviates of rows 0-1 only): row 2 as
    normals, and row 0 as uniforms, are still those of a few pulses."""
    ids = np.cumsum(np.full(40, 0.9091)) + 0.5678
    many, few = PulseNoise(13579, ids), PulseNoise(13579, ids[7:9])
    assert np.array_equal(many.random(40)[7:9], few.random(2))
    assert np.array_equal(many.normal(0.0, 2.0, 40)[7:9], few.normal(0.0, 2.0, 2))
    assert np.array_equal(many.normal(1.0, 0.5, 40)[7:9], few.normal(1.0, 0.5, 2))
    assert np.array_equal(many.normal(0.0, 1.0, 40)[7:9], few.normal(0.0, 1.0, 2))  # row 3: one at a time


def test_the_keyed_normal_bound_is_the_largest_draw():
    from scipy.special import ndtri

    from twin.sim.pulses import _U_MAX, NORMAL_MAX

    assert NORMAL_MAX == float(ndtri(_U_MAX)) and np.nextafter(_U_MAX, 2.0) == 1.0


def test_the_first_uniform_of_a_seeded_generator_without_building_it():
    from twin.sim.pulses import first_uniform

    rng = np.random.default_rng(11)
    for n in (1, 4, 5, 7):
        for _ in range(300):
            words = rng.integers(0, 2**32, n, dtype=np.uint64).astype(np.uint32)
            assert first_uniform(words) == np.random.default_rng(words).random()


def test_the_seed_pool_of_a_false_alarm_slot_is_numpys():
    from twin.sim.pulses import _SlotSeeds

    rng = np.random.default_rng(12)
    for _ in range(300):
        w = rng.integers(0, 2**32, 4, dtype=np.uint64).tolist()
        want = np.random.SeedSequence(np.array(w + [7], dtype=np.uint32)).pool.tolist()
        assert _SlotSeeds(w[0], w[1], w[2]).pool(w[3]) == want


@pytest.mark.parametrize("shortcut", [True, False])
def test_false_alarm_slots_are_those_of_their_seeded_generator(shortcut, monkeypatch):
    """A slot found empty by its generator's first uniform has no false alarm, and any
    other is the generator's draw: both as ``ReceiverModel.false_alarms`` with a
    generator seeded as the slot's, with the seeding shortcuts or (a numpy that failed
    their check) without."""
    from twin.physics.receiver import ReceiverModel
    from twin.sim import pulses
    from twin.sim.pulses import FA_SLOT_S, KeyedListener

    monkeypatch.setattr(pulses, "_SHORTCUT", [] if shortcut else [False])
    for rate in (0.002, 0.05, 0.3):  # 0.3 Hz: 19.2 a slot, numpy's other Poisson method
        model = ReceiverModel(false_alarm_rate_hz=rate)
        keyed = KeyedListener(0x1234_5678_9ABC_DEF0, model)
        empty = 0
        for slot in range(200):
            got = keyed._draw_slot(48_123_000, slot)
            rng = np.random.default_rng([0x9ABC_DEF0, 0x1234_5678, 48_123_000, slot, 7])
            want = model.false_alarms(slot * FA_SLOT_S, (slot + 1) * FA_SLOT_S, rng)
            if got is None:
                empty += 1
                assert want[0].size == 0
            else:
                assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        assert 0 < empty < 200 if rate < 0.1 else empty == 0


def test_the_empty_slot_shortcut_checks_itself_against_numpy(monkeypatch):
    """The shortcut is on with this numpy, and a numpy whose first uniform differed would
    turn it off (then every slot is drawn by its generator)."""
    from twin.sim import pulses

    monkeypatch.setattr(pulses, "_SHORTCUT", [])
    assert pulses._empty_slot_shortcut()
    monkeypatch.setattr(pulses, "_SHORTCUT", [])
    monkeypatch.setattr(pulses, "first_uniform", lambda w: 0.5)
    assert not pulses._empty_slot_shortcut()

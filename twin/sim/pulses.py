"""What a receiver reports on one frequency over a window, with noise keyed by pulse.

``twin.physics.radio.listen`` draws each pulse's fading, RSSI noise and miss from a
generator in call order, so the draws depend on how time is cut into listening windows.
Here every pulse's draws are a hash of (receiver stream, tag, pulse start time, which
draw): a pulse looks the same however time is cut, whether a simulated dwell, the HIL
RSSI emulator's 0.25 s chunks, or a mission resumed from a journal checkpoint. False
alarms are a Poisson process per (receiver, frequency) on fixed ``FA_SLOT_S`` slots, each
slot drawn from a generator seeded by its index. Same statistics as a sequential stream.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from twin.physics import radio
from twin.physics.seedseq import first_double, hash_consts, pcg_seeded, seed_pcg64

FA_SLOT_S = 64.0
_EMPTY = (np.empty(0), np.empty(0))
_MISSING = object()
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_MASK = 0xFFFFFFFFFFFFFFFF
_SALTS = [(k * 0x9E3779B97F4A7C15) & _MASK for k in range(1, 5)]
_SALT_U64 = np.array(_SALTS, dtype=np.uint64)
_U53 = 1.0 / 9007199254740992.0
_U_MAX = 1.0 - _U53  # the largest double below 1: (2^53 - 1 + 0.5) 2^-53 would round to 1.0
NORMAL_MAX = 8.209536151601387  # ndtri(_U_MAX): the largest normal draw of a PulseNoise (tested)
_M32 = 0xFFFFFFFF
_HA = hash_consts(0x43B0D7E5, 0x931E8875, 20)  # SeedSequence's hashmix constants, call by call (5 words: 20)
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715


def _hashmix(v: int, i: int) -> int:
    """SeedSequence's ``hashmix`` as its ``i``-th call makes it (uint32)."""
    v = ((v ^ _HA[i]) * _HA[i + 1]) & _M32
    return v ^ (v >> 16)


def _ss_mix(x: int, y: int) -> int:
    """SeedSequence's ``mix`` of two uint32."""
    r = (_MIX_L * x - _MIX_R * y) & _M32
    return r ^ (r >> 16)


def first_uniform(words: np.ndarray) -> float:
    """``np.random.default_rng(words).random()`` for a uint32 array ``words`` without building
    the generator (3 times cheaper): numpy's ``SeedSequence`` pool, its
    ``generate_state(4, uint64)``, the PCG64 seeding and the first XSL-RR output as a double
    (numpy's algorithms, tested against numpy)."""
    return first_double(*pcg_seeded(np.random.SeedSequence(words).pool.tolist()))


class _SlotSeeds:
    """The ``SeedSequence`` pools of the entropy ``[w0, w1, w2, slot, 7]`` (a false-alarm slot
    of one receiver and frequency) for any slot: numpy's ``mix_entropy`` (pool of 4) unrolled,
    the mixing of the fixed words among themselves done once (checked against numpy with
    the empty-slot shortcut)."""

    def __init__(self, w0: int, w1: int, w2: int) -> None:
        m0, m1, m2 = _hashmix(w0, 0), _hashmix(w1, 1), _hashmix(w2, 2)  # calls 0-2 (3: the slot's word)
        m1, m2, a0 = _ss_mix(m1, _hashmix(m0, 4)), _ss_mix(m2, _hashmix(m0, 5)), _hashmix(m0, 6)
        m0, m2, a1 = _ss_mix(m0, _hashmix(m1, 7)), _ss_mix(m2, _hashmix(m1, 8)), _hashmix(m1, 9)
        m0, m1, a2 = _ss_mix(m0, _hashmix(m2, 10)), _ss_mix(m1, _hashmix(m2, 11)), _hashmix(m2, 12)
        self._m = (m0, m1, m2)
        self._ra = tuple((_MIX_R * a) & _M32 for a in (a0, a1, a2))  # what the slot's word is mixed with
        self._h = tuple((_HA[i], _HA[i + 1]) for i in (13, 14, 15))  # calls 13-15: the slot's word into the others
        self._rk = tuple((_MIX_R * _hashmix(7, 16 + d)) & _M32 for d in range(4))  # calls 16-19: the last word

    def pool(self, slot: int) -> list[int]:
        x = ((slot ^ _HA[3]) * _HA[4]) & _M32
        x ^= x >> 16
        for ra in self._ra:
            x = (_MIX_L * x - ra) & _M32
            x ^= x >> 16
        out = []
        for m, (c, c1), rk in zip(self._m, self._h, self._rk):
            h = ((x ^ c) * c1) & _M32
            h ^= h >> 16
            r = (_MIX_L * m - _MIX_R * h) & _M32
            r ^= r >> 16
            r = (_MIX_L * r - rk) & _M32
            out.append(r ^ (r >> 16))
        r = (_MIX_L * x - self._rk[3]) & _M32
        out.append(r ^ (r >> 16))
        return out


_SHORTCUT: list[bool] = []  # [whether the slots' seeding shortcuts are this numpy's], checked once


def _empty_slot_shortcut() -> bool:
    """Whether ``first_uniform(w) <= exp(-lam)`` is exactly this numpy's
    ``default_rng(w).poisson(lam) == 0`` (its Poisson draw for lam < 10 multiplies
    uniforms until the product is at most exp(-lam)), ``_SlotSeeds`` gives its
    ``SeedSequence``'s pool and a PCG64 put in ``pcg_seeded``'s state draws as
    ``default_rng(w)``: checked once per process on 48 seeds and rates, so that another
    numpy's seeding or Poisson method turns the shortcuts off rather than changing a slot."""
    if not _SHORTCUT:
        ok = True
        g = np.random.Generator(np.random.PCG64(0))
        for i in range(16):
            w = np.array([i, 0xDEADBEEF, 48_000_000 + i, i * 7, 7], dtype=np.uint32)
            u = first_uniform(w)
            ok &= u == np.random.default_rng(w).random()
            pool = _SlotSeeds(i, 0xDEADBEEF, 48_000_000 + i).pool(i * 7)
            ok &= pool == np.random.SeedSequence(w).pool.tolist()
            for lam in (0.05, 2.0, 9.5):
                ok &= (u <= math.exp(-lam)) == (np.random.default_rng(w).poisson(lam) == 0)
                seed_pcg64(g.bit_generator, *pcg_seeded(pool))
                want = np.random.default_rng(w)
                ok &= g.poisson(lam) == want.poisson(lam) and g.uniform(0.0, 64.0) == want.uniform(0.0, 64.0)
                ok &= g.exponential(2.0) == want.exponential(2.0)
        _SHORTCUT.append(bool(ok))
    return _SHORTCUT[0]


def _ndtri(u: np.ndarray) -> np.ndarray:
    """``scipy.special.ndtri``, imported on the first draw (scipy.special costs ~0.15 s)."""
    global _ndtri
    from scipy.special import ndtri

    _ndtri = ndtri
    return ndtri(u)


def _mix(x: np.ndarray) -> np.ndarray:
    """SplitMix64 finaliser on a uint64 array (wrapping arithmetic)."""
    x = x + _GOLDEN
    x = (x ^ (x >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return x ^ (x >> _S31)


def _mix_int(x: int) -> int:
    """``_mix`` of one 64-bit Python integer."""
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def stream_key(rng: np.random.Generator) -> int:
    """A 64-bit key from a stream's seed (its draws are not touched)."""
    seq = getattr(rng.bit_generator, "seed_seq", None)
    if seq is None or not hasattr(seq, "generate_state"):
        raise ValueError("a keyed receiver needs a generator built from a SeedSequence")
    return int(seq.generate_state(4, np.uint64)[3])


class PulseNoise:
    """Stands in for ``np.random.Generator`` in ``radio.listen`` for one tag's pulses
    (``ids``: their start times): draw ``k`` (k < ``ROWS``) of size ``len(ids)`` is a
    function of (key, k, pulse). Other draws come from a generator seeded by (key, k, pulses).
    ``key`` may be a uint64 array, one per pulse (several tags' pulses in one call): then
    only the per-pulse rows can be drawn."""

    ROWS = 4

    def __init__(self, key, ids: np.ndarray) -> None:
        self.ids = np.ascontiguousarray(ids, dtype=np.float64).view(np.uint64)
        self.n = self.ids.size
        self.many = isinstance(key, np.ndarray)  # one key per pulse (several tags' pulses at once)
        self.key = key.astype(np.uint64) if self.many else np.uint64(key & 0xFFFFFFFFFFFFFFFF)
        self._m = None  # the first mix of every pulse, shared by the rows (a few pulses, in Python)
        self._u = self._z = None  # rows 0-2 of many pulses: uniforms (3, N); rows 0-1's normal deviates
        self.calls = 0

    def _uniforms(self, k: int) -> np.ndarray:
        """Row ``k``: ((mix(mix(id ^ key) + salt_k) >> 11) + 1/2) 2^-53, capped below 1.
        A few pulses in plain integers, many in uint64 arrays (which wrap silently): the
        same bits either way."""
        if self.n <= 16 and not self.many:
            if self._m is None:
                key = int(self.key)
                self._m = [_mix_int(i ^ key) for i in self.ids.tolist()]
            salt = _SALTS[k]
            return np.array([min((float(_mix_int((m + salt) & _MASK) >> 11) + 0.5) * _U53, _U_MAX)
                             for m in self._m], dtype=float)
        if self._m is None:
            self._m = _mix(self.ids ^ self.key)
        h = _mix(self._m + _SALT_U64[k])
        return np.minimum(((h >> _S11).astype(np.float64) + 0.5) * _U53, _U_MAX)

    def _row(self, size, normal: bool):
        k = self.calls
        self.calls += 1
        if size is None or k >= self.ROWS or (size != self.n and tuple(np.atleast_1d(size)) != (self.n,)):
            return None
        if k < 3 and (self.many or self.n > 16):  # many pulses: rows 0-2 (fading, level error, miss) at once
            if self._u is None:
                h = _mix(_mix(self.ids ^ self.key) + _SALT_U64[:3, None])
                self._u = np.minimum(((h >> _S11).astype(np.float64) + 0.5) * _U53, _U_MAX)
            if not normal:
                return self._u[k]
            if k == 2:  # (row 2 is the misses' uniforms in radio.listen)
                return _ndtri(self._u[2])
            if self._z is None:
                self._z = _ndtri(self._u[:2])
            return self._z[k]
        u = self._uniforms(k)
        return _ndtri(u) if normal else u

    def _fallback(self) -> np.random.Generator:
        if self.many:
            raise ValueError("keyed noise of several tags draws only its per-pulse rows")
        words = [int(self.key) & 0xFFFFFFFF, int(self.key) >> 32, self.calls,
                 int(np.bitwise_xor.reduce(self.ids)) & 0xFFFFFFFF if self.n else 0]
        self.calls += 1
        return np.random.default_rng(words)

    def random(self, size=None):
        u = self._row(size, False)
        return self._fallback().random(size) if u is None else u

    def uniform(self, low=0.0, high=1.0, size=None):
        u = self._row(size, False)
        return self._fallback().uniform(low, high, size) if u is None else low + (high - low) * u

    def standard_normal(self, size=None):
        z = self._row(size, True)
        return self._fallback().standard_normal(size) if z is None else z

    def normal(self, loc=0.0, scale=1.0, size=None):
        z = self._row(size, True)
        return self._fallback().normal(loc, scale, size) if z is None else loc + scale * z

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._fallback(), name)


def _tag_key(key: int, frequency_mhz: float) -> int:
    words = np.array([key & 0xFFFFFFFFFFFFFFFF, int(round(frequency_mhz * 1e6))], dtype=np.uint64)
    return int(_mix(_mix(words[:1]) ^ words[1:])[0])


class KeyedListener:
    """``radio.listen`` for one receiver with keyed noise (see the module docstring)."""

    def __init__(self, key: int, model) -> None:
        self.key = key
        self.model = model
        self._quiet = replace(model, false_alarm_rate_hz=0.0)
        self._fa: dict[float, dict] = {}  # tuned frequency (MHz) -> {slot: (t_s, rssi_dbm) or None}
        self._p_empty = None  # the probability of a slot without false alarm, -1 without the shortcut
        self._seeds: dict[int, _SlotSeeds] = {}  # f_hz -> its slots' seed pools
        self._rng = None  # the generator of a slot with false alarms, seeded as the slot's
        self._tag_keys: dict[float, int] = {}
        self._audible = model.audible_above_dbm()
        self._fields = radio.TagFields()  # the tags' field weights, stacked for listen_moving

    def false_alarms(self, f_mhz: float, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The false alarms in ``[t0, t1)`` on ``f_mhz``: ``(t_s, rssi_dbm)`` sorted by time,
        from the ``FA_SLOT_S`` slots the window touches (each drawn once, see the module)."""
        slots = self._fa.get(f_mhz)
        if slots is None or len(slots) > 64:  # a mission moves forward in time: keep it small
            if self.model.false_alarm_rate_hz <= 0:
                return _EMPTY
            slots = self._fa[f_mhz] = {}
        if t1 <= t0:
            return _EMPTY
        s0, s1 = int(t0 // FA_SLOT_S), int(t1 // FA_SLOT_S)
        if s0 == s1:  # most windows: within one slot, most slots empty
            got = slots.get(s0, _MISSING)
            if got is _MISSING:
                got = slots[s0] = self._draw_slot(int(round(f_mhz * 1e6)), s0)
            if got is None:
                return _EMPTY
        out = []
        for slot in range(s0, s1 + 1):
            got = slots.get(slot, _MISSING)
            if got is _MISSING:
                got = slots[slot] = self._draw_slot(int(round(f_mhz * 1e6)), slot)
            if got is not None:
                keep = (got[0] >= t0) & (got[0] < t1)
                if keep.any():
                    out.append((got[0][keep], got[1][keep]))
        if not out:
            return _EMPTY
        if len(out) == 1:
            return out[0]
        return np.concatenate([a for a, _ in out]), np.concatenate([b for _, b in out])

    def _draw_slot(self, f_hz: int, slot: int):
        """The false alarms of one slot, ``(t_s, rssi_dbm)``, or None when it has none: those
        of ``ReceiverModel.false_alarms`` over the slot with ``np.random.default_rng([key
        low, key high, f_hz, slot, 7])`` (uint32 words), by its seeding in plain integers
        when this numpy's is checked to be it (``_empty_slot_shortcut``)."""
        t0, t1 = slot * FA_SLOT_S, (slot + 1) * FA_SLOT_S
        if self._p_empty is None:
            lam = self.model.false_alarm_rate_hz * FA_SLOT_S
            self._p_empty = math.exp(-lam) if lam < 10.0 and _empty_slot_shortcut() else -1.0
        if not _empty_slot_shortcut() or not 0 <= f_hz <= _M32:  # (numpy's words: a uint32 each)
            words = np.array([self.key & 0xFFFFFFFF, self.key >> 32, f_hz, slot & 0xFFFFFFFF, 7], dtype=np.uint32)
            got = self.model.false_alarms(t0, t1, np.random.default_rng(words))
            return got if got[0].size else None
        seeds = self._seeds.get(f_hz)
        if seeds is None:
            seeds = self._seeds[f_hz] = _SlotSeeds(self.key & 0xFFFFFFFF, self.key >> 32, f_hz & 0xFFFFFFFF)
        state, inc = pcg_seeded(seeds.pool(slot & 0xFFFFFFFF))
        if first_double(state, inc) <= self._p_empty:
            return None  # the generator's Poisson draw (numpy: by products of uniforms below 10) would be 0
        if self._rng is None:
            self._rng = np.random.Generator(np.random.PCG64(0))
        seed_pcg64(self._rng.bit_generator, state, inc)
        got = self.model.false_alarms(t0, t1, self._rng)
        return got if got[0].size else None

    def listen(self, f_mhz: float, t0: float, t1: float, sources, rx_xy, antenna_world_rad, antenna, propagation):
        """As ``radio.listen``: ``(t_s, rssi_dbm)`` sorted by time, false alarms included.
        A tag too far to be heard even by the largest keyed fading draw (``NORMAL_MAX``
        sigmas) is dropped before its noise is hashed: the same answer, cheaper."""
        ts, rs = [], []
        model = self.model
        audible = self._audible
        fading_max = NORMAL_MAX * propagation.fading_sigma_db if propagation.fading_sigma_db > 0 else 0.0
        for tag, tag_xy, depth in sources:
            if not model.hears(f_mhz, tag.frequency_mhz):
                continue
            ids = tag.schedule.pulse_times(t0, t1)
            if ids.size == 0:
                continue
            got = radio.hear_tag(tag, tag_xy, depth, ids, rx_xy, antenna_world_rad, antenna, propagation, self._quiet,
                                 PulseNoise(self._tag_key(tag.frequency_mhz), ids), audible, fading_max)
            if got is not None:
                ts.append(got[0])
                rs.append(got[1])
        fa_t, fa_r = self.false_alarms(f_mhz, t0, t1)
        return radio.merge_pulses(ts, rs, fa_t, fa_r)

    def _tag_key(self, frequency_mhz: float) -> int:
        tk = self._tag_keys.get(frequency_mhz)
        if tk is None:
            tk = self._tag_keys[frequency_mhz] = _tag_key(self.key, frequency_mhz)
        return tk

    def listen_at_rest(self, f_mhz: float, windows, antenna, propagation) -> list[tuple[np.ndarray, np.ndarray]]:
        """``listen`` of several windows of a robot at rest, each ``(t0, t1, sources, rx_xy,
        loop_world_rad)``, computed together: one keyed draw and measurement per tag for
        all its windows (``radio.hear_tag_at_rest``). The same pulses as one ``listen``
        per window, bit for bit (tested)."""
        model = self.model
        fading_max = NORMAL_MAX * propagation.fading_sigma_db if propagation.fading_sigma_db > 0 else 0.0
        per_tag: dict[int, tuple] = {}  # source index -> (tag, [window index], [window])
        for i, (t0, t1, sources, rx, alpha) in enumerate(windows):
            for k, (tag, tag_xy, depth) in enumerate(sources):
                if not model.hears(f_mhz, tag.frequency_mhz):
                    continue
                ids = tag.schedule.pulse_times(t0, t1)
                if ids.size:
                    entry = per_tag.get(k)
                    if entry is None:
                        entry = per_tag[k] = (tag, [], [])
                    entry[1].append(i)
                    entry[2].append((ids, tag_xy, depth, rx, alpha))
        heard: list[dict] = [{} for _ in windows]
        for k, (tag, which, wins) in per_tag.items():
            tk = self._tag_key(tag.frequency_mhz)
            got = radio.hear_tag_at_rest(tag, wins, antenna, propagation, self._quiet, lambda t: PulseNoise(tk, t),
                                         self._audible, fading_max)
            for i, g in zip(which, got):
                if g is not None:
                    heard[i][k] = g
        out = []
        for (t0, t1, *_), h in zip(windows, heard):
            fa_t, fa_r = self.false_alarms(f_mhz, t0, t1)
            if len(h) < 2 and not fa_t.size:  # what merge_pulses returns: the one tag's pulses, or none
                out.append(next(iter(h.values())) if h else _EMPTY)
            else:
                got = [h[k] for k in sorted(h)]
                out.append(radio.merge_pulses([g[0] for g in got], [g[1] for g in got], fa_t, fa_r))
        return out

    def listen_moving(self, windows, plan, servo_rad, antenna, propagation, false_alarms: bool = True):
        """``listen`` of several windows, each ``(f_mhz, t0, t1, sources)``, of one robot
        driving one motion plan (``MotionPlan.poses_at``) with the loop at heading +
        ``servo_rad`` (rad: one angle, or one per window): every tag's pulses in one
        vectorized evaluation (``radio.hear_tags_moving``), the same as one ``listen`` per
        window, bit for bit (tested). None when the tags' fields differ in shape (then
        listen to each). ``false_alarms`` False: each window's tags' pulses, a list of
        ``(t_s, rssi_dbm)``, for ``with_false_alarms`` when the window is heard (a batch
        cut short draws no false alarms for the windows never heard)."""
        hears = self.model.hears
        per_window = not isinstance(servo_rad, (int, float))
        hits, where, servos = [], [], []  # (tag, pulse starts, tag_xy, depth), window, servo angle
        for i, (f, t0, t1, sources) in enumerate(windows):
            for tag, tag_xy, depth in sources:
                if hears(f, tag.frequency_mhz):
                    ids = tag.schedule.pulse_times(t0, t1)
                    if ids.size:
                        hits.append((tag, ids, tag_xy, depth))
                        where.append(i)
                        servos.append(servo_rad[i] if per_window else servo_rad)
        heard: list[list] = [[] for _ in windows]  # each window's tags' pulses, in the sources' order
        if hits:
            keys = np.array([self._tag_key(h[0].frequency_mhz) for h in hits], dtype=np.uint64)
            got = radio.hear_tags_moving(hits, plan.poses_at, np.array(servos, dtype=float), antenna, propagation,
                                         self._quiet, lambda t, rows: PulseNoise(keys[rows], t), self._audible,
                                         self._fields)
            if got is None:
                return None
            for i, g in zip(where, got):
                if g is not None:
                    heard[i].append(g)
        if not false_alarms:
            return heard
        return [self.with_false_alarms(f, t0, t1, h) for (f, t0, t1, _), h in zip(windows, heard)]

    def with_false_alarms(self, f_mhz: float, t0: float, t1: float, heard: list) -> tuple[np.ndarray, np.ndarray]:
        """The pulses ``heard`` of the tags in window ``[t0, t1)`` (a list of ``(t_s,
        rssi_dbm)``) merged with its false alarms, as ``listen`` reports them."""
        fa_t, fa_r = self.false_alarms(f_mhz, t0, t1)
        if not heard and not fa_t.size:
            return _EMPTY
        return radio.merge_pulses([g[0] for g in heard], [g[1] for g in heard], fa_t, fa_r)

    def true_pulses(self, t0: float, t1: float, sources, rx_xy, antenna_world_rad, antenna, propagation):
        """The pulses of every tag in ``sources`` overlapping ``[t0, t1)`` before the
        receiver: ``[(tag, start_s (N,), true power dBm (N,))]``, with the same keyed
        fading as ``listen`` (what an SDR's samples carry; ``twin.sdr``). Tags that could
        not reach the receiver's audible level are left out, as in ``listen``."""
        out = []
        fading_max = NORMAL_MAX * propagation.fading_sigma_db if propagation.fading_sigma_db > 0 else 0.0
        for tag, tag_xy, depth in sources:
            ids = tag.schedule.pulse_times(t0, t1)
            if ids.size == 0:
                continue
            tk = self._tag_key(tag.frequency_mhz)
            xy = rx_xy(ids) if callable(rx_xy) else rx_xy
            a = (lambda: antenna_world_rad(ids)) if callable(antenna_world_rad) else np.full(ids.size, float(antenna_world_rad))
            p = radio.pulse_power_dbm(tag, tag_xy, depth, xy, a, antenna, propagation, PulseNoise(tk, ids),
                                      self._audible, fading_max)
            if p is not None:
                out.append((tag, ids, p))
        return out

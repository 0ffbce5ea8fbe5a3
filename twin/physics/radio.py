"""The radio link of one dwell: tag schedule x propagation x antenna x receiver.

This is what a simulated receiver calls while it listens: given the window, where the
tag and the robot are and where the loop points at each pulse, it returns the pulses the
receiver reports. Vectorised over the pulses of the window: no per-pulse Python.

    true power (dBm) = tx_power - Propagation.loss_db(d, depth) + shadowing(rx position)
                       + LoopAntenna.gain_multipath_db(alpha, theta_tag, site paths)
                       + fading(pulse)
    reported        = receiver.measure(true power)  (+ the receiver's false alarms)

``d`` is the horizontal distance and ``theta_tag`` the world direction from the receiver
to the tag, ``alpha`` the world angle of the loop plane (robot heading + servo angle).
"""

from __future__ import annotations

import math
from itertools import groupby
from typing import Iterable

import numpy as np

from .antenna import LoopAntenna, SiteMultipath
from .propagation import DEFAULT_TX_POWER_DBM, Propagation, ShadowingField, fading_db, path_loss_db
from .receiver import ReceiverModel
from .tag import TagSchedule


class TagRadio:
    """One tag as the radio sees it: frequency, EIRP, pulse schedule and its spatial
    random fields (shadowing and multipath over receiver positions; None turns one off)."""

    def __init__(self, frequency_mhz: float, schedule: TagSchedule, tx_power_dbm: float = DEFAULT_TX_POWER_DBM,
                 shadowing: ShadowingField | None = None, multipath: SiteMultipath | None = None) -> None:
        self.frequency_mhz = float(frequency_mhz)
        self.schedule = schedule
        self.tx_power_dbm = float(tx_power_dbm)
        self.shadowing = shadowing
        self.multipath = multipath

    @classmethod
    def build(cls, frequency_mhz: float, seed: int, propagation: Propagation = Propagation(), *,
              period_s: float = 1.0 / 1.1, jitter_s: float = 0.02, width_s: float = 0.02,
              phase_s: float | None = None, tx_power_dbm: float | None = None,
              multipath_amplitude: float | None = None) -> "TagRadio":
        """A tag with its own fields from one integer ``seed`` (e.g. ``twin.rng.stream_seed``).
        ``phase_s`` None: uniform in one period; ``multipath_amplitude`` None: antenna default
        (-7.5 dB), else the rms relative amplitude of the scattered waves (0: none)."""
        s = int(seed) % (2**63)
        if phase_s is None:
            phase_s = float(np.random.default_rng([s, 0]).uniform(0.0, period_s))
        sched = TagSchedule(period_s, jitter_s, width_s, phase_s, seed=s)
        shadow = (ShadowingField(propagation.shadowing_sigma_db, propagation.shadowing_corr_m, seed=[s, 3])
                  if propagation.shadowing_sigma_db > 0 else None)
        if multipath_amplitude is None:
            mp = SiteMultipath(seed=[s, 4])
        else:
            mp = SiteMultipath.from_amplitude(multipath_amplitude, seed=[s, 4])
        power = DEFAULT_TX_POWER_DBM if tx_power_dbm is None else tx_power_dbm
        return cls(frequency_mhz, sched, power, shadow, mp)


def _scattered(tag: TagRadio, antenna: LoopAntenna) -> bool:
    return tag.multipath is not None and tag.multipath.n_paths > 0 and antenna.multipath != 0


def _scale(tag: TagRadio, antenna: LoopAntenna) -> float:
    if antenna.multipath is None:
        return 1.0
    return antenna.multipath / tag.multipath.rms_amplitude


def _max_gain_db(tag: TagRadio, antenna: LoopAntenna) -> float:
    """Upper bound of the loop's gain with the site's scattered waves (coherent sum)."""
    amp = tag.multipath.max_amplitude_sum * _scale(tag, antenna) if _scattered(tag, antenna) else 0.0
    return antenna.peak_gain_dbi + 20.0 * math.log10(1.0 + amp)


def _waves_still(tag: TagRadio, antenna: LoopAntenna, rx0: float, rx1: float) -> tuple[list, list]:
    """The scattered waves (amplitudes, scaled; directions, rad) at a receiver at rest at
    (rx0, rx1) m, in plain floats; none where the site scatters nothing."""
    if not _scattered(tag, antenna):
        return [], []
    amps, thetas = tag.multipath.at_list(rx0, rx1)
    k = _scale(tag, antenna)
    if k != 1.0:
        amps = [a * k for a in amps]
    return amps, thetas


def _gain_still_db(tag: TagRadio, antenna: LoopAntenna, rx0: float, rx1: float, alpha: float, theta: float) -> float:
    """The loop's gain (dB) at one loop angle from a receiver at rest, scattered waves
    included, in plain floats (``LoopAntenna.gain_at_db``)."""
    return antenna.gain_at_db(alpha, theta, *_waves_still(tag, antenna, rx0, rx1))


def pulse_power_dbm(tag: TagRadio, tag_xy, depth_m: float, rx_xy, antenna_world_rad,
                    antenna: LoopAntenna, propagation: Propagation, rng: np.random.Generator,
                    audible_dbm: float | None = None, fading_max_db: float | None = None) -> np.ndarray | None:
    """True received power (dBm at the antenna port) of pulses, before the receiver.

    ``rx_xy``: (2,) for a robot standing still, or (N, 2) per pulse; ``antenna_world_rad``:
    (N,) loop-plane world angles per pulse (or a scalar with (N, 2) positions), or a
    function of no arguments returning them (only called for an audible tag). ``tag_xy``
    (2,): tag position. Includes shadowing, multipath and per-pulse fading (``rng``).
    With ``audible_dbm`` (``ReceiverModel.audible_above_dbm``), returns None instead when
    even the best loop angle and scattering could not lift any pulse to it (a far tag:
    the antenna and multipath are not evaluated). ``fading_max_db``: an upper bound of the
    fading draws when the noise source has one (keyed noise, ``twin.sim.pulses``): a tag
    that even the bound cannot lift is dropped before any draw (the same answer, cheaper).
    """
    rx = np.asarray(rx_xy, dtype=float)
    tx, ty = float(tag_xy[0]), float(tag_xy[1])
    still = rx.ndim == 1
    if still:
        rx0, rx1 = float(rx[0]), float(rx[1])
        dx, dy = tx - rx0, ty - rx1
        base = tag.tx_power_dbm - propagation.loss_db(math.hypot(dx, dy), depth_m)
        if tag.shadowing is not None:
            base += tag.shadowing.at(rx0, rx1)
        top = base
    else:
        dx, dy = tx - rx[:, 0], ty - rx[:, 1]
        base = tag.tx_power_dbm - propagation.loss_db(np.hypot(dx, dy), depth_m)
        if tag.shadowing is not None:
            base = base + tag.shadowing.at_many(rx)
        top = None
    top_gain = None if audible_dbm is None else _max_gain_db(tag, antenna)
    if audible_dbm is not None and fading_max_db is not None:
        if top is None:
            top = float(np.max(base, initial=-math.inf))
        if top + fading_max_db + top_gain < audible_dbm:
            return None
    if callable(antenna_world_rad):
        antenna_world_rad = antenna_world_rad()
    alpha = np.atleast_1d(np.asarray(antenna_world_rad, dtype=float))
    if still:
        theta = math.atan2(dy, dx)
        n = alpha.size
        fading = fading_db(rng, n, propagation.fading_sigma_db)
        if audible_dbm is not None and base + float(fading.max(initial=-math.inf)) + top_gain < audible_dbm:
            return None
        a0 = float(alpha[0]) if n else 0.0
        if n and (n == 1 or float(alpha.min()) == float(alpha.max())):  # at rest, loop still
            gain = _gain_still_db(tag, antenna, rx0, rx1, a0, theta)
        elif _scattered(tag, antenna):
            amps, thetas = tag.multipath.at(rx0, rx1)
            gain = antenna.gain_multipath_db(alpha, theta, amps * _scale(tag, antenna), thetas)
        else:
            gain = antenna.gain_multipath_db(alpha, theta)
    else:
        n = len(rx)
        if alpha.shape != (n,):
            alpha = np.broadcast_to(alpha, (n,))
        fading = fading_db(rng, n, propagation.fading_sigma_db)
        if audible_dbm is not None and float(np.max(base + fading, initial=-math.inf)) + top_gain < audible_dbm:
            return None
        theta = np.arctan2(dy, dx)
        if _scattered(tag, antenna):
            amps, thetas = tag.multipath.at_many(rx)
            gain = antenna.gain_multipath_db(alpha, theta, amps * _scale(tag, antenna), thetas)
        else:
            gain = antenna.gain_multipath_db(alpha, theta)
    return base + gain + fading


Source = tuple[TagRadio, "np.ndarray | tuple[float, float]", float]  # (tag, tag_xy, depth_m)
Track = "np.ndarray | tuple[float, float] | Callable[[np.ndarray], np.ndarray]"


def hear_tag(tag: TagRadio, tag_xy, depth_m: float, t: np.ndarray, rx_xy, antenna_world_rad,
             antenna: LoopAntenna, propagation: Propagation, receiver: ReceiverModel, rng: np.random.Generator,
             audible_dbm: float | None = None, fading_max_db: float | None = None):
    """The reported pulses of one tag whose pulses start at ``t`` (s, non-empty):
    ``(t_s, rssi_dbm)`` of those detected, or None when none is. ``rx_xy`` and
    ``antenna_world_rad`` as in ``listen``; the loop angles are only evaluated for an
    audible tag (see ``pulse_power_dbm`` for ``audible_dbm`` and ``fading_max_db``)."""
    xy = rx_xy(t) if callable(rx_xy) else rx_xy
    if callable(antenna_world_rad):
        a = lambda: antenna_world_rad(t)  # noqa: E731
    else:
        a = np.full(t.size, float(antenna_world_rad))
    p = pulse_power_dbm(tag, tag_xy, depth_m, xy, a, antenna, propagation, rng, audible_dbm, fading_max_db)
    if p is None:
        return None
    r, kept = receiver.measure(p, rng)
    return (t[kept], r) if r.size else None


def hear_tag_at_rest(tag: TagRadio, windows, antenna: LoopAntenna, propagation: Propagation,
                     receiver: ReceiverModel, noise, audible_dbm: float, fading_max_db: float) -> list:
    """``hear_tag`` for several windows of a robot at rest, in one vectorized draw and
    measurement: ``windows`` is a list of ``(t, tag_xy, depth_m, rx_xy, loop_world_rad)``
    (pulse starts, non-empty; a position and loop angle per window) and ``noise(t_all)``
    the noise source of all their pulses, which must draw per pulse (keyed noise,
    ``twin.sim.pulses.PulseNoise``: a pulse's draws do not depend on its neighbours).
    Returns per window what ``hear_tag`` returns for it alone, bit for bit: the same
    per-window floats (loss, shadowing, gain at the window's one loop angle in plain
    floats), the same drops, the same elementwise draws and measurement."""
    out: list = [None] * len(windows)
    top_gain = _max_gain_db(tag, antenna)
    live = []  # (window index, pulse starts, base dBm, (rx x, rx y), theta, loop angle)
    where = None  # (tag x, tag y, depth, rx x, rx y) of the last window: a sweep stands still
    for j, (t, tag_xy, depth, rx, alpha) in enumerate(windows):
        rx0, rx1, tx, ty = float(rx[0]), float(rx[1]), float(tag_xy[0]), float(tag_xy[1])
        if where != (tx, ty, depth, rx0, rx1):
            where = (tx, ty, depth, rx0, rx1)
            dx, dy = tx - rx0, ty - rx1
            base = tag.tx_power_dbm - propagation.loss_db(math.hypot(dx, dy), depth)
            if tag.shadowing is not None:
                base += tag.shadowing.at(rx0, rx1)
            theta = math.atan2(dy, dx)
        if base + fading_max_db + top_gain < audible_dbm:
            continue  # even the largest draw could not lift it: no draws needed
        live.append((j, t, base, rx0, rx1, theta, float(alpha)))
    if not live:
        return out
    t_all = np.concatenate([w[1] for w in live])
    sizes = [w[1].size for w in live]
    starts = np.cumsum([0] + sizes[:-1])
    rng = noise(t_all)
    fading = fading_db(rng, t_all.size, propagation.fading_sigma_db)
    levels = [-math.inf] * len(live)  # a window dropped as hear_tag drops it is measured only to keep the draws aligned
    heard = [i for i, (w, top) in enumerate(zip(live, np.maximum.reduceat(fading, starts).tolist()))
             if not w[2] + top + top_gain < audible_dbm]
    for (rx0, rx1), run in groupby(heard, key=lambda i: live[i][3:5]):  # a sweep: one position, many angles
        run = list(run)  # _gain_still_db of each window, the waves found once
        gains = antenna.gains_at_db([live[i][6] for i in run], [live[i][5] for i in run],
                                    *_waves_still(tag, antenna, rx0, rx1))
        for i, g in zip(run, gains):
            levels[i] = live[i][2] + g
    r, kept = receiver.measure(np.repeat(levels, sizes) + fading, rng)
    t_kept = t_all[kept]
    i = 0
    for (j, *_), c in zip(live, np.add.reduceat(kept, starts, dtype=int).tolist()):
        if c:
            out[j] = (t_kept[i:i + c], r[i:i + c])
            i += c
    return out


COS32_ERR = 2.0**-16  # bound of a float32 cosine's error (numpy's SIMD cosine: < 2 ulp, 2^-23)


def _shape_key(tag: TagRadio, antenna: LoopAntenna):
    """What must agree for tags' fields to be evaluated in one stacked call (shadowing and
    scattered waves of the same shapes: every tag of a scenario); None when the tag has
    no shadowing or no scattered waves."""
    if tag.shadowing is None or not _scattered(tag, antenna):
        return None
    sh = tag.shadowing
    return (sh.sigma_db, sh._field.n_fields, sh._field.n_features, tag.multipath.n_paths,
            tuple(tag.multipath._both._shape))


def _reduced(a: np.ndarray) -> np.ndarray:
    """Phases ``a`` (rad, float64) less 2 pi k, k = rint(a / 2 pi) (a third of
    ``np.remainder``'s cost): c = fl(a - fl(k T)), T = fl(2 pi) (|T - 2 pi| <= 2^-51,
    0.64 u' 2 pi with u' = 2^-53; |k T| <= (1 + 3u') (|a| + pi)), within 0.64u' (|a| + pi) + u' (|a| + pi)
    + u' |c| <= 2u' |a| + 3u' pi of a - 2 pi k exactly, and |c| <= pi + 2^-50 (|a| + pi)
    (k off a / 2 pi by at most 1/2 + 2.01u' |a| / 2 pi). Both tested against exact rationals."""
    return a - np.rint(a * (0.5 / math.pi)) * (2.0 * math.pi)


class TagFields:
    """The shadowing and scattering field weights of many tags stacked (row ``i``: the
    ``i``-th tag seen), so that ``hear_tags_moving`` evaluates each pulse's fields with
    its own tag's weights in one call; with each row's EIRP ``tx`` (dBm), and for the
    antenna last asked its gain bound ``top`` (dB, ``_max_gain_db``), scattering
    scale (``_scale``) and the scattered waves' sum_k |a_k| and sum_k |a_k|^2 (``amp_sum``,
    ``amp_power``: ``LoopAntenna.gain_bound_db``). Rebuilt when a new tag (or another
    antenna) is seen."""

    def __init__(self) -> None:
        self._index: dict[int, int] = {}
        self._tags: list[TagRadio] = []  # kept: their ids stay theirs
        self._antenna = None
        self._like = np.zeros(0, dtype=bool)  # whether each row's fields are of the stacked shape
        self.sw0 = self.sw1 = self.sphi = self.rho = None
        self.mw0 = self.mw1 = self.mphi = self._split = None
        self.tx = self.top = self.scale = self.amp_sum = self.amp_power = None

    def rows(self, tags: list[TagRadio], antenna: LoopAntenna) -> np.ndarray | None:
        """Each tag's row, or None when a tag's fields are not of the stacked shape (that of
        the first tag seen with shadowing and scattered waves) or it has none."""
        index = self._index
        rows = [index.get(id(t)) for t in tags]
        if antenna is not self._antenna or None in rows:
            for t in tags:
                if id(t) not in index:
                    index[id(t)] = len(self._tags)
                    self._tags.append(t)
            self._antenna = antenna
            self._stack()
            rows = [index[id(t)] for t in tags]
        rows = np.array(rows)
        return rows if self._like[rows].all() else None

    def multipath_at(self, xy: np.ndarray, rows: np.ndarray) -> list[np.ndarray]:
        """The scattering fields (phases', directions') at points ``xy`` (N, 2), point ``i``
        with the weights of row ``rows[i]``: the same elementwise operations as
        ``FieldStack.at_many`` (bit for bit)."""
        c = xy[:, :1] * self.mw0.take(rows, axis=0) + xy[:, 1:] * self.mw1.take(rows, axis=0) \
            + self.mphi.take(rows, axis=0)  # (take: a row gather a third of indexing's cost)
        return self._split(np.cos(c, out=c))

    def multipath_near(self, xy: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``multipath_at``'s fields before their scaling (sums of n cosines), all banks side
        by side (N, F), from float32 cosines (several times cheaper), and a bound of their
        error (N,). The phases a of a row's pulses are taken at one point p (float64, reduced
        by ``_reduced`` to c, within 2^-50 (|a| + pi) of [-pi, pi]) and the cosines' arguments
        c + dx w0 + dy w1 formed in float32 from the offsets (dx, dy) from p: with u = 2^-24,
        within 8u (|dx||w0| + |dy||w1| + pi) of the exact ones (inputs and three operations
        rounded, in any order; c's excess over pi adds 2^-71 (|a| + pi), within the slack below), plus
        2^-49 ((|x| + |dx|)|w0| + (|y| + |dy|)|w1| + |phi|) for the float64 ones' round-off:
        with u' = 2^-53 and M that sum's factor, the exact argument within 3u' M, a within
        3u' M (|p| <= |x| + |dx|), c within 2u' |a| + 3u' pi (``_reduced``) of a - 2 pi k,
        8.01u' M + 3u' pi in all, of 16u' M (n 3u' pi < 1e-13, within the 1e-9 of ``_err_c``); a float32
        cosine within ``COS32_ERR``; the n cosines summed in float64 (in any order)."""
        near, err = np.empty((len(xy), self.mw0.shape[1] // self._n)), np.empty(len(xy))
        r0 = rows[0]
        same = bool((rows == r0).all())
        for r in [r0] if same else np.unique(rows).tolist():
            s = slice(None) if same else rows == r
            p = xy[s]
            ref = 0.5 * (p.min(axis=0) + p.max(axis=0))
            w = self.w32[r].copy()
            w[2] = _reduced(ref[0] * self.mw0[r] + ref[1] * self.mw1[r] + self.mphi[r])
            x = np.ones((len(p), 3), dtype=np.float32)
            x[:, :2] = d = p - ref
            c = x @ w
            np.cos(c, out=c)  # in place: a temporary of ~100 kB fewer (fresh pages cost more than the cosines)
            near[s] = (c.astype(float).reshape(-1, self._n) @ self._ones).reshape(len(p), -1)
            d, p = np.abs(d), np.abs(p)
            err[s] = d[:, 0] * self.err_x[r] + d[:, 1] * self.err_y[r] + self._err_c \
                + ((p[:, 0] + d[:, 0]) * self.err_x[r] + (p[:, 1] + d[:, 1]) * self.err_y[r] + self.err_1[r]) * 2.0**-28
        return near, err

    def _stack(self) -> None:
        antenna, tags = self._antenna, self._tags
        keys = [_shape_key(t, antenna) for t in tags]
        ref = next((k for k in keys if k is not None), None)
        self._like = np.array([k is not None and k == ref for k in keys], dtype=bool)  # rows of the stacked shape
        self.tx = np.array([t.tx_power_dbm for t in tags])
        self.top = np.array([_max_gain_db(t, antenna) for t in tags])
        if ref is None:
            return
        first = tags[keys.index(ref)]
        like = [t if k == ref else first for t, k in zip(tags, keys)]  # other rows are never used
        self.scale = np.array([_scale(t, antenna) for t in like])
        sh = [t.shadowing._field for t in like]
        mp = [t.multipath._both for t in like]
        self.sw0, self.sw1, self.sphi = (np.stack([getattr(b, k) for b in sh]) for k in ("_w0", "_w1", "_phi"))
        self.mw0, self.mw1, self.mphi = (np.stack([getattr(b, k) for b in mp]) for k in ("_w0", "_w1", "_phi"))
        self._split = first.multipath._both._split
        self.w32 = np.stack([self.mw0, self.mw1, self.mphi], axis=1).astype(np.float32)  # (rows, 3, F n)
        self._n = n = ref[4][0][1]  # features per field, of every bank (SiteMultipath's two)
        if any(b[1] != n for b in ref[4]):
            raise ValueError("the scattering banks differ in features per field")
        u = 2.0**-24  # ``multipath_near``'s error: 8u (sum_i |w0_i| |dx| + ...) + n (8u pi + COS32_ERR), its worst field
        self.err_x, self.err_y, self.err_1 = (np.abs(a).reshape(len(tags), -1, n).sum(axis=2).max(axis=1) * (8.0 * u)
                                              for a in (self.mw0, self.mw1, self.mphi))
        self._err_c = n * (8.0 * u * math.pi + COS32_ERR) + 1e-9
        self._ones = np.ones(n)  # sums of n cosines as products (float64: any order within n^2 2^-53)
        self.rho = np.array([t.multipath._rho for t in like])
        n = first.multipath.n_paths
        self.amp_sum = n * self.rho * self.scale  # sum_k |a_k|, for ``LoopAntenna.gain_bound_db``
        self.amp_power = n * (self.rho * self.scale) ** 2  # sum_k |a_k|^2
        self.amp = self.rho * self.scale  # each |a_k|


def hear_tags_moving(hits, poses, servo_rad: np.ndarray, antenna: LoopAntenna, propagation: Propagation,
                     receiver: ReceiverModel, noise, audible_dbm: float, fields: TagFields) -> list | None:
    """``hear_tag`` for the windows of several tags heard from one moving robot, in one
    vectorized evaluation: ``hits`` is a list of ``(tag, t, tag_xy, depth_m)`` (pulse
    starts, non-empty), ``poses(t_all)`` the robot's ``(positions (N, 2), headings (N,))``
    at all their pulses (``MotionPlan.poses_at``), the loop at heading + ``servo_rad``
    (rad, an array of one angle per hit),
    and ``noise(t_all, keys)`` draws per pulse (keyed noise; ``keys``: each pulse's hit
    index). Each tag's shadowing and scattering fields are evaluated on its own pulses
    (weights from ``fields``) with the same elementwise operations as
    ``GaussianFieldBank.at_many``, so every window gets what ``hear_tag`` gives it
    alone, bit for bit (tested); a hit that its fading and the best gain cannot lift to
    ``audible_dbm`` is not measured (its draws, keyed, are its own). The measurement's
    draws are taken before the loop's gain (the same numbers: keyed per pulse), so that
    the gain, the costly part (a 1,152-term random field per pulse), is evaluated only for
    pulses that are not missed and that a bound of the gain at the pulse's own loop angle
    (``LoopAntenna.gain_bound_db``) could lift to the threshold (``ReceiverModel.may_detect``):
    any other is not kept whatever its gain. Of those, the gain is bounded from the fields
    in float32 (``TagFields.multipath_near``, ``LoopAntenna.gain_range_near_db``, within
    ~0.01 dB), and evaluated exactly only where the bounds do not settle the measurement
    (``ReceiverModel.settled``: the threshold or a 0.1 dB quantization step between them,
    about one pulse in ten). Returns the per-hit results, or None when the
    tags' fields differ in shape (then hear each)."""
    tags = [h[0] for h in hits]
    rows = fields.rows(tags, antenna)  # each hit's row in the stacked fields
    if rows is None:
        return None
    sizes = np.array([h[1].size for h in hits])
    row = np.repeat(np.arange(len(hits)), sizes)  # hit index of each pulse
    starts = np.cumsum(sizes) - sizes
    t_all = np.concatenate([h[1] for h in hits])
    xy, heading = poses(t_all)
    ti = rows[row]  # each pulse's row in the stacked fields
    to_tag = np.concatenate([h[2] for h in hits], dtype=float).reshape(-1, 2).take(row, axis=0) - xy  # (N, 2) m
    dx, dy = to_tag[:, 0], to_tag[:, 1]
    cover_db = propagation.cover_db
    cover = np.array([cover_db(h[3]) for h in hits])[row]
    base = fields.tx[ti] - (path_loss_db(np.hypot(dx, dy), propagation.frequency_mhz, propagation.exponent,
                                         propagation.breakpoint_m) + cover)
    b0 = tags[0].shadowing._field
    arg = xy[:, :1] * fields.sw0.take(ti, axis=0) + xy[:, 1:] * fields.sw1.take(ti, axis=0) \
        + fields.sphi.take(ti, axis=0)
    base = base + (np.cos(arg, out=arg).reshape(len(xy), b0.n_fields, b0.n_features).sum(axis=2) * b0._scale)[:, 0] \
        * tags[0].shadowing.sigma_db
    rng = noise(t_all, row)
    fading = fading_db(rng, t_all.size, propagation.fading_sigma_db)
    heard = np.maximum.reduceat(base + fading, starts) + fields.top[rows] >= audible_dbm
    level = np.full(t_all.size, -math.inf)  # a dropped hit is measured only to keep the draws aligned
    e, u = receiver.draws(rng, t_all.size)  # the measurement's draws, taken now: the same numbers
    on = np.flatnonzero(heard[row])
    if on.size:  # the gain only where its bound at the pulse's own loop angle could lift it to the threshold
        alpha, theta, ti_on = heading[on] + servo_rad[row[on]], np.arctan2(dy[on], dx[on]), ti[on]
        bound = antenna.gain_bound_db(alpha, theta, fields.amp_sum[ti_on], fields.amp_power[ti_on])
        may = receiver.may_detect(base[on] + bound + fading[on], None if e is None else e[on],
                                  None if u is None else u[on])
        on, alpha, theta, ti_on = on[may], alpha[may], theta[may], ti_on[may]
        if antenna._cos_law and on.size:  # the gain from the fields in float32, within bounds
            near, err = fields.multipath_near(xy.take(on, axis=0), ti_on)
            lo, hi = antenna.gain_range_near_db(alpha, theta, fields.amp[ti_on], near, err, fields.amp_power[ti_on])
            b, f = base[on], fading[on]
            level[on] = b + 0.5 * (lo + hi)  # measured as any power within the bounds would be, where they settle it
            exact = ~receiver.settled(b + lo + f, b + hi + f, None if e is None else e[on],
                                      None if u is None else u[on])
            on, alpha, theta, ti_on = on[exact], alpha[exact], theta[exact], ti_on[exact]
        if on.size:
            k = tags[0].multipath.n_paths
            g, d = fields.multipath_at(xy.take(on, axis=0), ti_on)
            amps = fields.rho[ti_on][:, None] * np.exp(1j * np.arctan2(g[:, k:], g[:, :k]))
            level[on] = base[on] + antenna.gain_multipath_db(alpha, theta, amps * fields.scale[ti_on][:, None],
                                                             np.arctan2(d[:, k:], d[:, :k]))
    r, kept = receiver.measure_drawn(level + fading, e, u)
    out: list = [None] * len(hits)
    if r.size:
        t_kept = t_all[kept]
        counts = np.add.reduceat(kept, starts, dtype=int)
        some = np.flatnonzero(counts)
        i = 0
        for j, c in zip(some.tolist(), counts[some].tolist()):
            out[j] = (t_kept[i:i + c], r[i:i + c])
            i += c
    return out


def listen(frequency_mhz: float, t0: float, t1: float, sources: Iterable[Source], rx_xy, antenna_world_rad,
           antenna: LoopAntenna, propagation: Propagation, receiver: ReceiverModel,
           rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Pulses reported while dwelling on ``frequency_mhz`` over ``[t0, t1)``.

    ``sources``: ``(TagRadio, tag_xy, depth_m)`` of the tags (only those in the passband
    are heard). ``rx_xy``: (2,) or a function of the pulse times (N,) -> (N, 2);
    ``antenna_world_rad``: a float or a function of times -> (N,). Returns
    ``(t_s, rssi_dbm)`` sorted by time, false alarms included.
    """
    ts, rs = [], []
    audible = receiver.audible_above_dbm()
    for tag, tag_xy, depth in sources:
        if not receiver.hears(frequency_mhz, tag.frequency_mhz):
            continue
        t = tag.schedule.pulse_times(t0, t1)
        if t.size == 0:
            continue
        got = hear_tag(tag, tag_xy, depth, t, rx_xy, antenna_world_rad, antenna, propagation, receiver, rng, audible)
        if got is not None:
            ts.append(got[0])
            rs.append(got[1])
    fa_t, fa_r = receiver.false_alarms(t0, t1, rng)
    return merge_pulses(ts, rs, fa_t, fa_r)


def merge_pulses(ts: list, rs: list, fa_t: np.ndarray, fa_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pulses of several tags plus the false alarms as one ``(t_s, rssi_dbm)`` pair
    sorted by time (stable: simultaneous pulses keep their order)."""
    if fa_t.size:
        ts, rs = ts + [fa_t], rs + [fa_r]
    if not ts:
        return np.empty(0), np.empty(0)
    if len(ts) == 1:
        return ts[0], rs[0]
    t = np.concatenate(ts)
    r = np.concatenate(rs)
    order = np.argsort(t, kind="stable")
    return t[order], r[order]


def detection_range_m(depth_m: float, propagation: Propagation = Propagation(),
                      receiver: ReceiverModel = ReceiverModel(), antenna: LoopAntenna = LoopAntenna(),
                      tx_power_dbm: float = DEFAULT_TX_POWER_DBM) -> float:
    """Median range (m) at which a pulse is detected with the loop pointed at the tag: where
    the median measured power 10 log10(S + N) equals floor + threshold (about the 50%
    detection point; shadowing, fading and RSSI noise spread it, ``miss_prob`` caps it)."""
    n = receiver.noise_floor_dbm
    s_needed = n + 10.0 * math.log10(10.0 ** (receiver.threshold_db / 10.0) - 1.0)
    max_loss = tx_power_dbm + antenna.peak_gain_dbi - s_needed
    return propagation.range_for_loss_m(max_loss, depth_m)

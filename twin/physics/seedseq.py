"""numpy's PCG64 seeding from a ``SeedSequence``, cheaper, for generators made by the hundred.

``np.random.default_rng(words)`` costs ~66k instructions, more than half of it the
sequence's ``generate_state(4, uint64)`` that ``PCG64`` asks for (a loop word by word).
``generator(words)`` makes the same generator from the same pool, the state words hashed
in four uint32 array operations (~48k instructions); ``pcg_seeded`` gives
PCG64's ``(state, inc)`` in Python integers (for one draw without a generator). numpy's
algorithms (``bit_generator.pyx``: ``generate_state``; ``pcg64.c``: the seeding);
``seeding_is_numpys`` checks them against this numpy once per process, so that another
numpy's seeding turns the shortcut off rather than changing a draw.
"""

from __future__ import annotations

import numpy as np
from numpy.random.bit_generator import ISeedSequence

_M32 = 0xFFFFFFFF
_M128 = (1 << 128) - 1
_MASK = 0xFFFFFFFFFFFFFFFF
_U53 = 1.0 / 9007199254740992.0
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341


def hash_consts(init: int, mult: int, n: int) -> list[int]:
    """SeedSequence's hashmix constants: ``init`` and ``n`` successive products by ``mult`` (uint32)."""
    out = [init]
    for _ in range(n):
        out.append((out[-1] * mult) & _M32)
    return out


_HB = hash_consts(0x8B51F9DD, 0x58F38DED, 8)  # generate_state's hashmix constants (8 uint32 words)


_HB_PAIRS = tuple((_HB[i], _HB[i + 1]) for i in range(8))  # (xor, multiplier) of each state word


def pcg_seeded(pool) -> tuple[int, int]:
    """``PCG64(SeedSequence)``'s ``(state, inc)`` from the sequence's pool (4 uint32): its
    ``generate_state(4, uint64)`` (the pool cycled twice, each word hashed; 8 uint32 words
    read as little-endian uint64: seed, then increment) and the PCG64 seeding (a step from
    0, the seed added, a step). Unrolled: a fifth fewer instructions than a loop."""
    p0, p1, p2, p3 = pool
    (a0, b0), (a1, b1), (a2, b2), (a3, b3), (a4, b4), (a5, b5), (a6, b6), (a7, b7) = _HB_PAIRS
    w0, w1, w2, w3 = ((p0 ^ a0) * b0) & _M32, ((p1 ^ a1) * b1) & _M32, ((p2 ^ a2) * b2) & _M32, ((p3 ^ a3) * b3) & _M32
    w4, w5, w6, w7 = ((p0 ^ a4) * b4) & _M32, ((p1 ^ a5) * b5) & _M32, ((p2 ^ a6) * b6) & _M32, ((p3 ^ a7) * b7) & _M32
    seed = ((w1 ^ (w1 >> 16)) << 96) | ((w0 ^ (w0 >> 16)) << 64) | ((w3 ^ (w3 >> 16)) << 32) | (w2 ^ (w2 >> 16))
    inc = ((((w5 ^ (w5 >> 16)) << 96) | ((w4 ^ (w4 >> 16)) << 64) | ((w7 ^ (w7 >> 16)) << 32) | (w6 ^ (w6 >> 16))) << 1
           | 1) & _M128
    return ((inc + seed) * _PCG_MULT + inc) & _M128, inc


def first_double(state: int, inc: int) -> float:
    """The first ``random()`` of a PCG64 in ``(state, inc)``: a step, the XSL-RR output, 53 bits."""
    s = (state * _PCG_MULT + inc) & _M128
    x, rot = ((s >> 64) ^ s) & _MASK, s >> 122
    return ((((x >> rot) | (x << (64 - rot))) & _MASK) >> 11) * _U53


def seed_pcg64(bit_generator: np.random.PCG64, state: int, inc: int) -> None:
    """Put ``bit_generator`` in the PCG64 state ``(state, inc)``, as freshly seeded."""
    bit_generator.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                           "has_uint32": 0, "uinteger": 0}


_HB_XOR = np.array(_HB[:8], dtype=np.uint32)
_HB_MUL = np.array(_HB[1:9], dtype=np.uint32)
_CYCLE = np.array([0, 1, 2, 3, 0, 1, 2, 3])


class _StateWords(ISeedSequence):
    """A seed sequence that hands ``PCG64`` its state words, already made."""

    def __init__(self, words: np.ndarray) -> None:
        self.words = words

    def generate_state(self, n_words, dtype=np.uint32):
        return self.words


def generator(words: np.ndarray) -> np.random.Generator:
    """``np.random.default_rng(words)`` (``words`` uint32): the ``SeedSequence``'s pool, its
    ``generate_state(4, uint64)`` (the pool cycled twice, each word hashed, read as
    little-endian uint64) in array operations (~48k instructions, not ~66k). Only where ``seeding_is_numpys()``."""
    v = np.random.SeedSequence(words).pool[_CYCLE]
    v ^= _HB_XOR
    v *= _HB_MUL  # (uint32: wraps as numpy's hashmix)
    v ^= v >> 16
    return np.random.Generator(np.random.PCG64(_StateWords(v.view(np.uint64))))  # (a little-endian machine's)


_CHECKED: list[bool] = []  # [whether this numpy seeds as ``generator``], checked once


def seeding_is_numpys() -> bool:
    """Whether ``generator(words)`` draws as ``default_rng(words)`` with this numpy: checked
    once per process on entropies of 1 to 5 words."""
    if not _CHECKED:
        ok = True
        for n in range(1, 6):
            w = np.array([0x9E3779B9 * (i + n) & _M32 for i in range(n)], dtype=np.uint32)
            ok &= np.array_equal(generator(w).uniform(-0.5, 0.5, 3), np.random.default_rng(w).uniform(-0.5, 0.5, 3))
        _CHECKED.append(bool(ok))
    return _CHECKED[0]

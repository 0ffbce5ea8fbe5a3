"""Random streams: one ``numpy.random.Generator`` per model, spawned from the scenario seed.

Streams are keyed by name (e.g. ``("gps", "boat1")``), so adding a model or a robot never
changes the draws of another: the key is hashed into the SeedSequence spawn key.
"""

from __future__ import annotations

import hashlib

import numpy as np


def _key_words(*key: object) -> tuple[int, ...]:
    digest = hashlib.blake2b("/".join(map(str, key)).encode(), digest_size=16).digest()
    return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))


def seed_sequence(seed: int, *key: object) -> np.random.SeedSequence:
    """The SeedSequence of stream ``key`` under scenario ``seed``."""
    return np.random.SeedSequence(entropy=int(seed), spawn_key=_key_words(*key))


def stream(seed: int, *key: object) -> np.random.Generator:
    """An independent generator for the model named by ``key`` (PCG64)."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *key)))


def stream_seed(seed: int, *key: object) -> int:
    """A 64-bit integer seed derived for ``key`` (for models that re-seed per block)."""
    return int(seed_sequence(seed, *key).generate_state(2, np.uint64)[0])

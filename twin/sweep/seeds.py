"""Run seeds: derived from the scenario seed with numpy's ``SeedSequence``.

``common`` seeding (the default) gives run ``r`` the same seed at every point, so points
differ only by their parameters (common random numbers: sharper comparisons, and adding
a point or more runs never changes an existing run). ``independent`` seeding mixes the
point's overrides into the spawn key, so every (point, run) has its own draws. Either
way the seed is an ordinary non-negative integer: ``twin run SCENARIO --seed N --set ...``
repeats the run alone.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np

SEEDINGS = ("common", "independent")


def point_key(overrides: list[tuple[str, Any]]) -> str:
    """A stable text form of a point's overrides (JSON, axis order kept)."""
    return json.dumps([[p, v] for p, v in overrides], separators=(",", ":"), sort_keys=True)


def _words(text: str) -> tuple[int, ...]:
    digest = hashlib.blake2b(text.encode(), digest_size=16).digest()
    return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4))


def run_seed(scenario_seed: int, run_index: int, overrides: list[tuple[str, Any]] | None = None,
             seeding: str = "common") -> int:
    """The 63-bit seed of run ``run_index`` (at the point ``overrides`` if independent)."""
    if seeding not in SEEDINGS:
        raise ValueError(f"seeding must be one of {SEEDINGS}, not {seeding!r}")
    key: tuple[int, ...] = (int(run_index),)
    if seeding == "independent":
        key += _words(point_key(overrides or []))
    ss = np.random.SeedSequence(entropy=int(scenario_seed), spawn_key=key)
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))

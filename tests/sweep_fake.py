"""A fast, deterministic stand-in for ``twin.world.run`` in sweep tests.

Same signature as ``twin.sweep.runner.simulate``: (text, file, overrides, seed) -> a
summary shaped like the world's. It raises for ``battery.capacity_wh == 13`` so tests can
see a failed run recorded, and sleeps ``sleep_s`` (an override) to make kills land midway.
"""

from __future__ import annotations

import time

import numpy as np


def fake_run(text: str, file: str, overrides: list, seed: int) -> dict:
    over = {p: v for p, v in overrides}
    cap = float(over.get("battery.capacity_wh", 500))
    speed = float(over.get("robots[0].speed_mps", 1.0))
    if cap == 13:
        raise ValueError(f"battery of {cap:g} Wh is unlucky")
    time.sleep(float(over.get("sleep_s", 0.0)))
    rng = np.random.default_rng(seed)
    n_tags = 6
    p_loc = min(0.95, cap / 700 * speed)
    loc = rng.random(n_tags) < p_loc
    times = np.sort(rng.uniform(600, 6 * 3600 * 500 / cap, n_tags))
    energy = float(rng.uniform(0.5, 1.0) * cap)
    tags = {
        f"tag{i + 1:02d}": {
            "true_xy_m": [float(i * 10), 5.0],
            "estimate_xy_m": [float(i * 10 + rng.normal()), 5.0] if loc[i] else None,
            "cov_m2": [[1.0, 0.1], [0.1, 2.0]] if loc[i] else None,
            "error_m": float(abs(rng.normal())) if loc[i] else None,
            "localized": bool(loc[i]),
            "time_to_localize_s": float(times[i]) if loc[i] else None,
        }
        for i in range(n_tags)
    }
    return {
        "scenario": "fake",
        "seed": seed,
        "sim_time_s": float(times[-1]),
        "wall_time_s": float(rng.uniform()) + time.perf_counter() % 1,  # non-deterministic, like the world's
        "events": int(rng.integers(1000, 5000)),
        "tags_localized": int(loc.sum()),
        "robots": {"boat1": {"distance_m": float(rng.uniform(1000, 6000)), "energy_wh": energy,
                             "battery_soc_end": 1 - energy / cap, "bearings": int(rng.integers(10, 90)),
                             "returned_home": bool(rng.random() < 0.9)}},
        "tags": tags,
    }

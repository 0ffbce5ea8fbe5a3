"""The outcome of one run, from its summary: what a what-if question asks about.

- ``tags_localized`` / ``tags_total``: tags localized to the mission's precision;
- ``all_localized``: every tag localized;
- ``time_to_localize_s``: when the last tag was localized (runs that localized all);
- ``mean_time_to_localize_s``: mean over the tags that were localized;
- ``energy_wh``: energy used, all robots; ``battery_left_soc``: lowest end charge;
- ``robots_not_home`` and ``return_home_failure`` (any robot whose ``returned_home`` is
  false; ``None``, a mission that does not go home, is no failure);
- ``success``: every tag localized and every robot home.
"""

from __future__ import annotations

import math
from typing import Any

NAMES = ("success", "tags_localized", "tags_total", "all_localized", "time_to_localize_s",
         "mean_time_to_localize_s", "energy_wh", "battery_left_soc", "robots_not_home",
         "return_home_failure")


def _num(x: Any) -> float:
    return float("nan") if x is None else float(x)


def outcome(summary: dict[str, Any]) -> dict[str, Any]:
    """The metrics above (NaN where a time or level does not exist)."""
    tags = summary.get("tags") or {}
    robots = summary.get("robots") or {}
    localized = [t for t in tags.values() if t.get("localized")]
    n_loc = int(summary.get("tags_localized", len(localized)))
    times = [_num(t.get("time_to_localize_s")) for t in localized]
    times = [t for t in times if math.isfinite(t)]
    all_loc = bool(tags) and n_loc == len(tags)
    not_home = sum(1 for r in robots.values() if r.get("returned_home") is False)
    socs = [_num(r.get("battery_soc_end")) for r in robots.values()]
    return {
        "success": all_loc and not_home == 0,
        "tags_localized": n_loc,
        "tags_total": len(tags),
        "all_localized": all_loc,
        "time_to_localize_s": max(times) if all_loc and times else float("nan"),
        "mean_time_to_localize_s": sum(times) / len(times) if times else float("nan"),
        "energy_wh": float(sum(_num(r.get("energy_wh")) for r in robots.values())),
        "battery_left_soc": min(socs) if socs else float("nan"),
        "robots_not_home": not_home,
        "return_home_failure": not_home > 0,
    }

"""Studies multistep (thesis 7.2.1, Figure 7.3) and offline (Figures 6.4, 6.7)."""

import json
import math

import numpy as np

from twin.studies import multistep as M
from twin.studies import offline as OFF


def test_multistep_calls_grow_logarithmically_and_cost_ratio_under_7(tmp_path):
    gains = (10.0, 1e2, 1e4, 1e6)
    s = M.run(trials=6, gains=gains, workers=1, plot=False, out_dir=tmp_path)
    data = json.loads((tmp_path / "multistep.json").read_text())
    assert data["trials"] == 6 and set(data["calls_by_gain"]) == {f"{g:g}" for g in gains}
    calls = np.array([data["calls_by_gain"][f"{g:g}"] for g in gains])
    assert np.all(np.diff(calls) >= 0) and calls[-1] > calls[0]  # more information, more calls
    # logarithmic: a bounded number of calls per decade of gain (linear in G would be 10^5 x from 10 to 10^6)
    per_decade = np.diff(calls) / np.diff(np.log10(gains))
    assert per_decade.max() < 6.0
    assert calls[-1] < 5 * math.log10(1e6 / 10) + calls[0]
    assert max(data["max_cost_ratio_by_gain"].values()) < 7.0  # section 7.2.1
    assert all(v == 1.0 for v in data["converged_by_gain"].values())
    rows = (tmp_path / "multistep.csv").read_text().splitlines()
    assert len(rows) == 1 + 6 * len(gains)
    assert s["calls_per_decade"] > 0


def test_offline_study_plans_meet_eq_3_24(tmp_path):
    s = OFF.run(out_dir=tmp_path, plot=False)  # the figure: twin study offline
    assert s["all_meet_eq_3_24"]
    for ext in ("csv", "json"):
        assert (tmp_path / f"offline.{ext}").stat().st_size > 0
    plans = {(p["figure"], p["panel"], p["value"]): p for p in s["plans"]}
    assert len(plans) == 19
    # top-right panel: r_c 2.1 is the unconstrained plan; r_c 0.1 measures apart and meets
    free = plans[("6.7", "top-left", 1.0)]
    assert plans[("6.7", "top-right", 2.1)]["cost_s"] == free["cost_s"]
    tight = plans[("6.7", "top-right", 0.1)]
    (u,), (v,) = tight["rendezvous_xy_m"][0:1], tight["rendezvous_xy_m"][1:2]
    assert math.dist(u, v) <= 0.1 + 1e-9 and tight["cost_s"] > free["cost_s"]
    # more information, or noisier bearings, cost more (Figure 6.7's left panels)
    tl = [plans[("6.7", "top-left", lam)]["cost_s"] for lam in (0.1, 1.0, 3.0, 8.0)]
    assert tl == sorted(tl)

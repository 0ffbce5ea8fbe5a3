"""The run summary: built from a finished mission, and printed for people."""

from __future__ import annotations

import math
from typing import Any


def format_summary(s: dict[str, Any]) -> str:
    """A readable, fixed-width report of a run summary."""
    lines = [
        f"scenario {s['scenario']}  seed {s['seed']}  controller {s.get('controller', '?')}",
        f"simulated {s['sim_time_s'] / 3600:.2f} h in {s['wall_time_s']:.2f} s wall "
        f"({s['sim_time_s'] / max(s['wall_time_s'], 1e-9):,.0f}x real time), {s['events']:,} events",
        f"tags: {s.get('tags_detected', 0)} detected, {s.get('tags_localized', 0)} localized of {len(s['tags'])}",
        "",
        f"{'robot':<10}{'distance':>10}{'energy':>10}{'battery':>9}{'bearings':>10}{'failed':>8}  home",
    ]
    for name, r in s["robots"].items():  # distance: the path driven (on hardware without a world's truth: -)
        home = {True: "yes", False: "NO", None: "-"}[r.get("returned_home")]
        dist = "-" if r.get("distance_m") is None else f"{r['distance_m']:.0f}m"
        lines.append(f"{name:<10}{dist:>10}{r['energy_wh']:>8.1f}Wh{100 * r['battery_soc_end']:>8.0f}%"
                     f"{r['bearings']:>10}{r.get('failed_bearings', 0):>8}  {home}")
    if any("messages" in r for r in s["robots"].values()):
        lines += ["", f"{'robot':<10}{'msgs sent':>11}{'delivered':>11}{'dropped':>9}"]
        for name, r in s["robots"].items():
            m = r.get("messages") or {}
            lines.append(f"{name:<10}" + "".join(
                f"{'-' if m.get(k) is None else m[k]:>{w}}" for k, w in (("sent", 11), ("delivered", 11), ("dropped", 9))))
    for name, r in s["robots"].items():  # why bearings failed (the most frequent reasons)
        why = sorted((r.get("failed_bearing_reasons") or {}).items(), key=lambda kv: -kv[1])
        lines += [f"  {name} bearing failed {n}x: {reason}" for reason, n in why[:3]]
    lines += _multirobot_lines(s)
    lines += ["", f"{'tag':<9}{'MHz':>8}{'true x,y (m)':>16}{'estimate x,y (m)':>19}{'error':>8}{'1-sigma':>9}{'localized':>11}  why"]
    for name, t in s["tags"].items():
        true = "{:.0f},{:.0f}".format(*t["true_xy_m"])
        est = "-" if t["estimate_xy_m"] is None else "{:.0f},{:.0f}".format(*t["estimate_xy_m"])
        err = "-" if t["error_m"] is None else f"{t['error_m']:.1f}m"
        sig = "-" if t.get("uncertainty_m") is None else f"{t['uncertainty_m']:.1f}m"
        when = "-" if t["time_to_localize_s"] is None else f"{t['time_to_localize_s'] / 60:.0f} min"
        loc = when if t["localized"] else "no"
        lines.append(f"{name:<9}{t['frequency_mhz']:>8.3f}{true:>16}{est:>19}{err:>8}{sig:>9}{loc:>11}  {t.get('reason', '')}")
    g = s.get("gather")
    if g:
        ratio = "-" if g.get("tour_over_lower_bound") is None else f"{g['tour_over_lower_bound']:.1f}x"
        lines += ["", f"gather: U* {g['u_star_m2']:g} m^2 (5.5 U* = {g['bound_m2']:.0f}), {g['covering_points']} covering "
                      f"points, {g['locations']} locations ({g['locations_moved']} moved into water), tour "
                      f"{g['tour_routed_m']:.0f} m = {ratio} the Lemma 9.2 bound, Eq 9.5 cost {g['cost_s'] / 3600:.2f} h"]
        lines += [f"  {name}: area {t['area_m2']:.1f} m^2 = {t['area_over_u_star']:.2f} U*"
                  + ("" if t["within_5_5U"] else " (above 5.5 U*)") + ("" if t["in_regions"] else ", outside the regions")
                  for name, t in sorted((g.get("tags") or {}).items())]
    lines += _tracking_lines(s.get("tracking"))
    return "\n".join(lines)


def _tracking_lines(t: dict[str, Any] | None) -> list[str]:
    """The tracking controller's lag against the truth: per estimator, how far behind."""
    if not t:
        return []
    lines = ["", f"tracking {t['tag']} ({t['mode']}): {t['status']}"]
    h = t.get("handover")
    if h:
        lines.append(f"  handed over at {h['t_s'] / 60:.0f} min after {h['bearings']} bearings "
                     f"(drift {h['speed_mps']:.2f} m/s for {h['slow_for_s']:.0f} s)")
    for src, g in (t.get("lag") or {}).items():
        if g.get("median_error_m") is None:
            continue
        age = "" if g.get("median_age_s") is None else f", estimate age median {g['median_age_s']:.0f} s"
        nees = "" if g.get("mean_nees") is None else (f", NEES mean {g['mean_nees']:.2f} "
                                                      f"({100 * g['share_nees_above_5_99']:.0f} % above 5.99)")
        lines.append(f"  {src}: {g['estimates']} estimates, error median {g['median_error_m']:.1f} m, "
                     f"max {g['max_error_m']:.1f} m, last {g['final_error_m']:.1f} m{age}{nees}")
    return lines


def _multirobot_lines(s: dict[str, Any]) -> list[str]:
    """MULTI-STEP's rendezvous and final estimate (the per-robot table is above)."""
    if "rendezvous" not in s:
        return []
    lines = [""]
    for rv in s["rendezvous"]:
        lines.append(f"  rendezvous {rv['step'] + 1} {rv['robot']}: at {rv['xy_m'][0]:.0f},{rv['xy_m'][1]:.0f} after "
                     f"{rv['t_arrive_s'] / 60:.1f} min, waited {rv['waited_s']:.0f} s, "
                     f"{'synced' if rv['synced'] else 'NOT synced'}, {rv['bearings_known']} bearings known")
    f = s.get("final_estimate")
    if f:
        by = ", ".join(f"{n} {k}" for n, k in f["bearings_by_robot"].items())
        sig = math.sqrt(max(0.5 * (f["cov_m2"][0][0] + f["cov_m2"][1][1]) + math.hypot(
            0.5 * (f["cov_m2"][0][0] - f["cov_m2"][1][1]), f["cov_m2"][0][1]), 0.0))
        lines.append(f"  final estimate ({f['robot']}, step {f['step'] + 1}): {f['mean_xy_m'][0]:.1f},"
                     f"{f['mean_xy_m'][1]:.1f} m, 1-sigma {sig:.1f} m, {f['bearings']} bearings ({by})")
    return lines


def finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)

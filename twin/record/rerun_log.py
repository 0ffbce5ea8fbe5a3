"""The log view and the summary: every text too long for a label goes here.

    log/run, log/{r}                 TextLog       phases, detections, decisions (with why),
                                                   bearings, estimates, links, warnings
    summary                          TextDocument  static: the run summary at run_end
"""

from __future__ import annotations

import json
import math

import rerun as rr

from twin.runtime import uncertainty_m

from .rerun_canvas import same_angle
from .rerun_names import SUMMARY, log

LEVELS = {"info": "INFO", "warn": "WARN", "warning": "WARN", "error": "ERROR", "debug": "DEBUG"}


def summary_text(summary: dict) -> str:
    """The run summary as ``twin run`` prints it, without the wall time of a simulation
    (no part of the run's picture); a partial summary (hardware, crash) as raw JSON."""
    try:
        from .summary import format_summary

        text = format_summary(summary)
        lines = text.splitlines()
        if "sim_time_s" in summary and lines[1:2] and lines[1].startswith("simulated"):
            lines[1] = f"simulated {summary['sim_time_s'] / 3600:.2f} h, {summary.get('events', 0):,} events"
            text = "\n".join(lines)
        return text
    except Exception:  # noqa: BLE001 - any shape of partial summary
        return json.dumps(summary, indent=2, default=str)


class Log:
    def __init__(self, canvas) -> None:
        self.canvas = canvas
        self._links: dict[tuple[str, str], bool] = {}

    def write(self, t: float, wall, robot: str | None, level: str, text: str) -> None:
        self.canvas.col(log(robot), rr.TextLog).row(t, wall, text=[text], level=[level])

    def on_run_start(self, r: dict, t: float, wall) -> None:
        self.write(t, wall, None, "INFO", f"run start: scenario {r.get('scenario')} seed {r.get('seed')}, "
                   f"{len(r.get('robots', []))} robots, {len(r.get('tags', []))} tags")

    def on_phase(self, r: dict, t: float, wall) -> None:
        detail = r.get("detail")
        self.write(t, wall, r["robot"], "INFO", f"{r['robot']}: phase {r['phase']}" + (f" ({detail})" if detail else ""))

    def on_bearing(self, r: dict, t: float, wall) -> None:
        name, tag = r["robot"], r.get("tag")
        if not r.get("ok"):
            self.write(t, wall, name, "WARN", f"{name}: bearing on {tag} failed ({r.get('reason')})")
            return
        used = r.get("used_rad")
        which = "z" if same_angle(r["z_rad"], used) else "z+pi" if same_angle(r["z_twin_rad"], used) else "neither (unresolved)"
        self.write(t, wall, name, "DEBUG",
                   f"{name}: bearing on {tag}: z = {math.degrees(float(r['z_rad'])):.1f} deg, used {which}")

    def on_estimate(self, r: dict, t: float, wall) -> None:
        mean, sigma, target = r["mean_xy_m"], uncertainty_m(r["cov_m2"]), r.get("target_m")
        self.write(t, wall, None, "DEBUG", f"estimate {r['tag']}: ({mean[0]:.1f}, {mean[1]:.1f}) m, 1-sigma {sigma:.1f} m"
                   + (f" (target {target:g} m)" if target is not None else "")
                   + f", {r.get('n_bearings')} bearings, {r.get('method')}")

    def on_detection(self, r: dict, t: float, wall) -> None:
        name, rssi = r["robot"], r.get("rssi_dbm")
        self.write(t, wall, name, "INFO", f"{name}: heard {r.get('tag')}" + (f" at {rssi:.0f} dBm" if rssi is not None else ""))

    def on_plan(self, r: dict, t: float, wall) -> None:
        name, nxt = r["robot"], r["next_xy_m"]
        self.write(t, wall, name, "INFO", f"{name}: next ({float(nxt[0]):.0f}, {float(nxt[1]):.0f}) m: {r.get('why', '')}")

    def on_link(self, r: dict, t: float, wall) -> None:
        a, b, up = str(r["a"]), str(r["b"]), bool(r["up"])
        if self._links.get((a, b)) != up:
            self._links[(a, b)] = up
            d = r.get("distance_m")
            self.write(t, wall, None, "INFO" if up else "WARN",
                       f"link {a}-{b} {'up' if up else 'down'}" + (f" at {d:.0f} m" if d is not None else ""))

    def on_log(self, r: dict, t: float, wall) -> None:
        self.write(t, wall, r.get("robot"), LEVELS.get(str(r.get("level", "info")).lower(), "INFO"), str(r.get("text", "")))

    def on_run_end(self, r: dict, t: float, wall) -> None:
        self.canvas.static(SUMMARY, rr.TextDocument(summary_text(r.get("summary") or {}), media_type=rr.MediaType.TEXT))
        self.write(t, wall, None, "INFO", "run end")

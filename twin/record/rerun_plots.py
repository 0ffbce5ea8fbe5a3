"""Time-series plots on ``sim_time``.

    plots/battery/soc/{r}            Scalars  per battery record (0..1), the summary's at the end
    plots/battery/voltage_v/{r}      Scalars  V
    plots/battery/power_w/{r}        Scalars  W
    plots/rssi/{r}                   Scalars  per sample heard, dBm
    plots/uncertainty/{t}            Scalars  per estimate, 1-sigma major axis, m
    plots/uncertainty/target         Scalars  the precision target at start and end, m
    plots/comms/delivered            Scalars  cumulative count of delivered messages
    plots/comms/lost                 Scalars  cumulative count of lost messages
    plots/comms/latency_s            Scalars  per delivered message, s
"""

from __future__ import annotations

import numpy as np

import rerun as rr

from twin.runtime import uncertainty_m

from . import rerun_colors as colors
from .rerun_names import PLOTS, part

BATTERY = ("soc", "voltage_v", "power_w")


def battery(series: str, robot_name) -> str:
    return f"{PLOTS}/battery/{series}/{part(robot_name)}"


class Plots:
    def __init__(self, canvas) -> None:
        self.canvas, self.scene = canvas, canvas.scene
        self._delivered = self._lost = 0
        self._target_done = False

    def on_run_start(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        for info in r.get("robots", []):
            name = info["name"]
            color = self.scene.robot_color[name]
            for series in BATTERY:
                c.style(battery(series, name), rr.SeriesLines(colors=[color], names=[name]))
            c.style(f"{PLOTS}/rssi/{part(name)}", rr.SeriesPoints(colors=[color], names=[name], marker_sizes=[1.5]))
        for info in r.get("tags", []):
            c.style(f"{PLOTS}/uncertainty/{part(info['name'])}",
                    rr.SeriesLines(colors=[self.scene.tag_color[info["name"]]], names=[info["name"]]))
        c.style(f"{PLOTS}/uncertainty/target", rr.SeriesLines(colors=[colors.TARGET], names=["target"], widths=[1.0]))
        c.style(f"{PLOTS}/comms/delivered", rr.SeriesLines(colors=[colors.DELIVERED], names=["delivered"]))
        c.style(f"{PLOTS}/comms/lost", rr.SeriesLines(colors=[colors.LOST], names=["lost"]))
        c.style(f"{PLOTS}/comms/latency_s", rr.SeriesPoints(colors=[colors.LINK], names=["latency s"], marker_sizes=[1.5]))
        if self.scene.precision_m is not None:
            c.scalar(f"{PLOTS}/uncertainty/target").add(t, wall, float(self.scene.precision_m))

    def on_battery(self, r: dict, t: float, wall) -> None:
        for series in BATTERY:
            if r.get(series) is not None:
                self.canvas.scalar(battery(series, r["robot"])).add(t, wall, float(r[series]))

    def on_sample(self, r: dict, t: float, wall) -> None:
        if r.get("rssi_dbm") is not None:
            self.canvas.scalar(f"{PLOTS}/rssi/{part(r['robot'])}").add(t, wall, float(r["rssi_dbm"]))

    def on_estimate(self, r: dict, t: float, wall) -> None:
        self.canvas.scalar(f"{PLOTS}/uncertainty/{part(r['tag'])}").add(
            t, wall, uncertainty_m(np.asarray(r["cov_m2"], dtype=float)))

    def on_message(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        if r.get("delivered"):
            self._delivered += 1
            c.scalar(f"{PLOTS}/comms/delivered").add(t, wall, float(self._delivered))
            if r.get("latency_s") is not None:
                c.scalar(f"{PLOTS}/comms/latency_s").add(t, wall, float(r["latency_s"]))
        else:
            self._lost += 1
            c.scalar(f"{PLOTS}/comms/lost").add(t, wall, float(self._lost))

    def on_run_end(self, r: dict, t: float, wall) -> None:
        for name, robot in ((r.get("summary") or {}).get("robots") or {}).items():  # the final state of charge
            if isinstance(robot, dict) and robot.get("battery_soc_end") is not None:
                self.canvas.scalar(battery("soc", name)).add(t, wall, float(robot["battery_soc_end"]))

    def close(self) -> None:
        """The precision target line ends at the run's end (not the mission's time limit)."""
        if self.scene.precision_m is not None and not self._target_done:
            self._target_done = True
            self.canvas.scalar(f"{PLOTS}/uncertainty/target").add(self.scene.last_t, self.scene.last_wall,
                                                                 float(self.scene.precision_m))

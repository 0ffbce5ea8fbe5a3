"""Robots in the local view: true and GPS-estimated position, heading, GPS error, tracks,
and what they plan (next location, routes, lanes, local-search paths and circles).

    local/robots/{r}/home            Points2D      static
    local/robots/{r}/estimated       Points2D      per pose, labelled with the robot's name
    local/robots/{r}/true            Points2D      per pose (simulation only)
    local/robots/{r}/heading         Arrows2D      per pose, 10 m long
    local/robots/{r}/gps_error       LineStrips2D  per pose, true -> estimated
    local/robots/{r}/track/true      LineStrips2D  one segment per track step (history)
    local/robots/{r}/track/estimated LineStrips2D  idem
    local/robots/{r}/plan            LineStrips2D  per plan: pose -> next location
    local/robots/{r}/plan/next       Points2D      per plan (why: in the log)
    local/paths/{r}/{name}           LineStrips2D  per path record (route, lanes, local_search)
    local/circles/{r}/{t}/{name}     LineStrips2D  per circle record, in the tag's colour
"""

from __future__ import annotations

import math

import numpy as np

import rerun as rr

from . import rerun_colors as colors
from .rerun_canvas import Track, ui
from .rerun_names import LOCAL, label, part, robot

HEADING_M = 10.0


def circle(center, radius: float, n: int = 72) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.asarray(center, dtype=float) + radius * np.stack([np.cos(a), np.sin(a)], -1)


class Robots:
    def __init__(self, canvas, track_step_m: float = 1.0) -> None:
        self.canvas, self.scene = canvas, canvas.scene
        self.track_step_m = track_step_m
        self._tracks: dict[str, tuple[Track, Track]] = {}

    def on_run_start(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        for info in r.get("robots", []):
            name = info["name"]
            color = self.scene.robot_color[name]
            if name in self.scene.homes:
                c.static(robot(name, "home"), rr.Points2D([self.scene.homes[name]], colors=[colors.BASE],
                                                          labels=[label(f"{name} home")], radii=[ui(4.0)],
                                                          show_labels=False))
            c.style(robot(name, "true"), rr.Points2D.from_fields(colors=[colors.TRUTH], radii=[ui(3.0)]))
            c.style(robot(name, "estimated"), rr.Points2D.from_fields(colors=[color], radii=[ui(5.0)]))
            c.style(robot(name, "heading"), rr.Arrows2D.from_fields(colors=[color], radii=[ui(1.5)]))
            c.style(robot(name, "gps_error"), rr.LineStrips2D.from_fields(colors=[colors.GPS_ERROR], radii=[ui(1.0)]))
            c.style(robot(name, "track/true"), rr.LineStrips2D.from_fields(colors=[colors.TRUTH], radii=[ui(0.5)]))
            c.style(robot(name, "track/estimated"), rr.LineStrips2D.from_fields(colors=[color], radii=[ui(1.0)]))
            c.style(robot(name, "plan"), rr.LineStrips2D.from_fields(colors=[color], radii=[ui(0.5)]))
            c.style(robot(name, "plan/next"), rr.Points2D.from_fields(colors=[color], radii=[ui(3.5)],
                                                                      labels=["next"], show_labels=False))

    def on_pose(self, r: dict, t: float, wall) -> None:
        name, c = r["robot"], self.canvas
        est = (float(r["est_xy_m"][0]), float(r["est_xy_m"][1]))
        true = r.get("true_xy_m")
        c.col(robot(name, "estimated"), rr.Points2D).row(
            t, wall, positions=[est], labels=[label(name if r.get("fix", True) else f"{name} (no fix)")])
        h = float(r.get("heading_rad") or 0.0)
        c.col(robot(name, "heading"), rr.Arrows2D).row(
            t, wall, origins=[est], vectors=[(HEADING_M * math.cos(h), HEADING_M * math.sin(h))])
        if true is not None:
            true = (float(true[0]), float(true[1]))
            c.col(robot(name, "true"), rr.Points2D).row(t, wall, positions=[true])
            c.col(robot(name, "gps_error"), rr.LineStrips2D).row(t, wall, strips=[(true, est)])
        tracks = self._tracks.get(name)
        if tracks is None:
            tracks = self._tracks[name] = (Track(self.track_step_m), Track(self.track_step_m))
        for which, xy, track in (("estimated", est, tracks[0]), ("true", true, tracks[1])):
            seg = None if xy is None else track.step(xy)
            if seg is not None:
                c.col(robot(name, f"track/{which}"), rr.LineStrips2D).row(t, wall, strips=[(seg[:2], seg[2:])])

    def on_plan(self, r: dict, t: float, wall) -> None:
        name, c = r["robot"], self.canvas
        nxt = (float(r["next_xy_m"][0]), float(r["next_xy_m"][1]))
        here = self.scene.where(name)
        if here is not None:
            c.col(robot(name, "plan"), rr.LineStrips2D).row(t, wall, strips=[(tuple(here), nxt)])
        c.col(robot(name, "plan/next"), rr.Points2D).row(t, wall, positions=[nxt])

    def on_path(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        pts = np.asarray(r.get("points_xy_m") or [], dtype=float).reshape(-1, 2)
        kind = str(r.get("name", "path"))
        path = f"{LOCAL}/paths/{part(name)}/{part(kind)}"
        if not self.canvas.has(path):  # lanes dim, local search orange, routes in the robot's colour
            color = {"lanes": colors.LANES, "local_search": colors.LOCAL_SEARCH}.get(
                kind, self.scene.robot_color.get(name, colors.OTHER_RAY))
            self.canvas.style(path, rr.LineStrips2D.from_fields(colors=[color], radii=[ui(1.0 if kind == "route" else 0.75)]))
        self.canvas.col(path, rr.LineStrips2D).row(t, wall, strips=[pts] if len(pts) else [])

    def on_circle(self, r: dict, t: float, wall) -> None:
        name, tag = r["robot"], r.get("tag")
        path = f"{LOCAL}/circles/{part(name)}/{part(tag)}/{part(r.get('name', 'circle'))}"
        self.canvas.col(path, rr.LineStrips2D).row(t, wall, strips=[circle(r["center_xy_m"], float(r["radius_m"]))],
                                                   colors=[self.scene.tag_color.get(tag, colors.OTHER_RAY)])

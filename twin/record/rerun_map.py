"""The lake, and everything on the geographic map (lat/lon about the scenario's origin).

    local/lake, local/lake/islands   LineStrips2D    static: shore and islands (local metres)
    local/base                       Points2D        static, when run_start has base_xy_m
    map/lake                         GeoLineStrings  static: outline, islands
    map/tags/{t}/truth               GeoPoints       at the start, and per motion step
    map/tags/{t}/estimate            GeoPoints       per estimate
    map/tags/{t}/estimate/ellipse    GeoLineStrings  per estimate, 1-sigma outline
    map/robots/{r}                   GeoPoints       per pose, estimated position
    map/robots/{r}/track             GeoLineStrings  one segment per track step (history)

The map view draws OpenStreetMap tiles when the viewer is online; offline it shows the
lake outline on an empty background. ``GeoPoints`` carry no text labels (rerun-sdk
0.46): a point's entity path (``map/tags/carp07/truth``) names it on hover.
"""

from __future__ import annotations

import numpy as np

import rerun as rr

from . import rerun_colors as colors
from .rerun_canvas import Track, ui
from .rerun_estimates import ellipse_outline
from .rerun_names import LOCAL, MAP, map_robot, map_tag

def ring(pts) -> np.ndarray:
    pts = np.asarray(pts, dtype=float).reshape(-1, 2)
    return np.vstack([pts, pts[:1]]) if len(pts) else pts


class Map:
    def __init__(self, canvas, track_step_m: float = 1.0) -> None:
        self.canvas, self.scene = canvas, canvas.scene
        self.track_step_m = track_step_m
        self._tracks: dict[str, Track] = {}

    def on_run_start(self, r: dict, t: float, wall) -> None:
        c, scene = self.canvas, self.scene
        outline = [ring(r.get("lake_outline_xy_m") or [])]
        islands = [ring(i) for i in r.get("islands_xy_m") or []]
        if len(outline[0]):
            c.static(f"{LOCAL}/lake", rr.LineStrips2D(outline, colors=[colors.LAKE], radii=[ui(1.5)]))
        if islands:
            c.static(f"{LOCAL}/lake/islands", rr.LineStrips2D(islands, colors=[colors.ISLAND], radii=[ui(1.5)]))
        if scene.base is not None:
            c.static(f"{LOCAL}/base", rr.Points2D([scene.base], labels=["base"], colors=[colors.BASE], radii=[ui(4.0)]))
        if scene.origin is None:
            return
        if len(outline[0]):
            c.static(f"{MAP}/lake", rr.GeoLineStrings(lat_lon=[c.latlon(x) for x in outline + islands],
                                                       colors=[colors.LAKE], radii=[ui(2.0)]))
        for info in r.get("tags", []):
            name = info["name"]
            c.style(map_tag(name), rr.GeoPoints.from_fields(colors=[scene.tag_color[name]], radii=[ui(4.0)]))
            if info.get("true_xy_m") is not None:
                c.col(map_tag(name), rr.GeoPoints).row(t, wall, positions=[info["true_xy_m"]])
            c.style(map_tag(name, "estimate"), rr.GeoPoints.from_fields(colors=[scene.tag_color[name]], radii=[ui(5.0)]))
            c.style(map_tag(name, "estimate/ellipse"), rr.GeoLineStrings.from_fields(colors=[scene.tag_color[name]],
                                                                                     radii=[ui(1.0)]))
        for info in r.get("robots", []):
            name = info["name"]
            c.style(map_robot(name), rr.GeoPoints.from_fields(colors=[scene.robot_color[name]], radii=[ui(6.0)]))
            c.style(map_robot(name, "track"), rr.GeoLineStrings.from_fields(colors=[scene.robot_color[name]],
                                                                            radii=[ui(1.5)]))

    def on_pose(self, r: dict, t: float, wall) -> None:
        if self.scene.origin is None:
            return
        name, c = r["robot"], self.canvas
        est = (float(r["est_xy_m"][0]), float(r["est_xy_m"][1]))
        c.col(map_robot(name), rr.GeoPoints).row(t, wall, positions=[est])
        seg = self._tracks.setdefault(name, Track(self.track_step_m)).step(est)
        if seg is not None:
            c.col(map_robot(name, "track"), rr.GeoLineStrings).row(t, wall, line_strings=[(seg[:2], seg[2:])])

    def on_tag(self, r: dict, t: float, wall) -> None:
        if self.scene.origin is not None:
            self.canvas.col(map_tag(r["tag"]), rr.GeoPoints).row(t, wall, positions=[r["true_xy_m"]])

    def on_estimate(self, r: dict, t: float, wall) -> None:
        if self.scene.origin is None:
            return
        mean = [float(v) for v in r["mean_xy_m"]]
        self.canvas.col(map_tag(r["tag"], "estimate"), rr.GeoPoints).row(t, wall, positions=[mean])
        self.canvas.col(map_tag(r["tag"], "estimate/ellipse"), rr.GeoLineStrings).row(
            t, wall, line_strings=[ellipse_outline(mean, r["cov_m2"])])

"""The GatherData plan in the local view (``gather_plan`` records, thesis Figures 9.2, 9.10).

    local/gather/regions          LineStrips2D  the regions clipped to the lake
    local/gather/covering         LineStrips2D  D(x, 2R) about each covering point x (Lemma 9.1)
    local/gather/planned          Points2D      where Algorithm 9.1 put a location moved into water
    local/gather/locations        Points2D      the measurement locations, numbered in tour order
    local/gather/tour             LineStrips2D  home, the locations in order, home (straight legs)

Static: the plan is made once before the mission (a resumed run draws the same plan).
"""

from __future__ import annotations

import numpy as np

import rerun as rr

from . import rerun_colors as colors
from .rerun_canvas import ui
from .rerun_names import LOCAL
from .rerun_robots import circle

GATHER = f"{LOCAL}/gather"


class Gather:
    def __init__(self, canvas) -> None:
        self.canvas = canvas

    def on_gather_plan(self, r: dict, t: float, wall) -> None:
        c = self.canvas
        regions = [np.asarray(ring, dtype=float) for ring in r.get("regions_xy_m") or []]
        if regions:
            c.static(f"{GATHER}/regions", rr.LineStrips2D(regions, colors=[colors.GATHER_REGION], radii=[ui(1.5)]))
        centres = np.asarray(r.get("covering_xy_m") or [], dtype=float).reshape(-1, 2)
        if len(centres):
            radius = float(r["covered_radius_m"])
            c.static(f"{GATHER}/covering", rr.LineStrips2D([circle(x, radius, 48) for x in centres],
                                                           colors=[colors.GATHER_DISC], radii=[ui(0.5)]))
        loc = np.asarray(r.get("locations_xy_m") or [], dtype=float).reshape(-1, 2)
        planned = np.asarray(r.get("planned_xy_m") or [], dtype=float).reshape(-1, 2)
        if len(planned) == len(loc) and len(loc):
            moved = np.hypot(*(planned - loc).T) > 0.0
            if moved.any():
                c.static(f"{GATHER}/planned", rr.Points2D(planned[moved], colors=[colors.FAILED], radii=[ui(2.0)]))
        tour = np.asarray(r.get("tour_xy_m") or [], dtype=float).reshape(-1, 2)
        if len(tour) > 2:
            c.static(f"{GATHER}/tour", rr.LineStrips2D([tour], colors=[colors.GATHER_TOUR], radii=[ui(0.75)]))
            stops = tour[1:-1]
            c.static(f"{GATHER}/locations", rr.Points2D(stops, colors=[colors.GATHER_LOCATION], radii=[ui(2.5)],
                                                        labels=[str(i + 1) for i in range(len(stops))],
                                                        show_labels=len(stops) <= 200))

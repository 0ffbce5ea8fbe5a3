"""The default Rerun layout of a run: the local view and the map on the left; plots, the
log and the summary on the right; the last sweep across the bottom.

North up and plot axes are view setup: the local view and the sweep are 2D views whose
``SpatialInformation`` axes put +x right and +y up, with rulers (ticks) in metres and in
degrees / dBm, so the data stay true values (hover shows east, north in metres). Entities
that accumulate a picture (tracks, measurement locations, bearing rays, detections, a
moving tag's track) show the whole run up to the time cursor; the rest show their latest
value. Paths are ``twin.record.rerun_names``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .rerun_names import LOCAL, LOG, MAP, PLOTS, SIM_TIME, SUMMARY, SWEEP, history_entities

_WHOLE_RUN_AXIS = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                       end=rrb.TimeRangeBoundary.infinite()))
_UP = rr.components.ViewCoordinates.RUB  # +x right, +y up: north up, or a plot's y axis


def _history(paths: Iterable[str]) -> dict[str, rrb.VisibleTimeRanges]:
    whole_run = rrb.VisibleTimeRanges(
        timeline=SIM_TIME, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    return {p: whole_run for p in paths}


def _plot2d(origin: str, name: str, x_name: str, y_name: str, **kw) -> rrb.Spatial2DView:
    """A 2D view of ``origin`` with +y up and rulers named ``x_name``, ``y_name``."""
    return rrb.Spatial2DView(name=name, origin=origin,
                             spatial_information=rrb.SpatialInformation(target_frame=f"tf#/{origin}", axes=_UP),
                             rulers=rrb.Rulers(True, name_x=x_name, name_y=y_name), **kw)


def map_zoom(bounds_xy_m, origin_lat_deg: float, width_px: float = 800.0, height_px: float = 230.0) -> float:
    """Web-mercator zoom that fits the lake's extent in about ``width_px`` x ``height_px``
    (the default layout's map panel): metres per pixel at zoom z are 156543 cos(lat) / 2^z."""
    ex, ey = max(bounds_xy_m[2] - bounds_xy_m[0], 50.0), max(bounds_xy_m[3] - bounds_xy_m[1], 50.0)
    m_per_px = 156543.0 * np.cos(np.radians(origin_lat_deg))
    return float(np.clip(min(np.log2(m_per_px * width_px / ex), np.log2(m_per_px * height_px / ey)), 1, 19))


def default_blueprint(
    robots: Sequence[str],
    tags: Sequence[str] = (),
    *,
    has_map: bool = True,
    bounds_xy_m: tuple[float, float, float, float] | None = None,
    origin_lat_deg: float | None = None,
) -> rrb.Blueprint:
    """The layout for a run with these robots and tags; ``bounds_xy_m`` = (xmin, ymin,
    xmax, ymax) of the lake (local metres) frames the local view and, with the origin's
    latitude, sets the map's zoom."""
    history = history_entities(robots, tags)
    local_kw = {}
    if bounds_xy_m is not None:
        x0, y0, x1, y1 = bounds_xy_m
        pad = 0.05 * max(x1 - x0, y1 - y0, 1.0)
        local_kw["visual_bounds"] = rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[y0 - pad, y1 + pad])
    local = _plot2d(LOCAL, "Local: east, north (m)", "east (m)", "north (m)",
                    overrides=_history(p for p in history if p.startswith(LOCAL + "/")), **local_kw)
    views = [local]
    if has_map:
        zoom = {"zoom": map_zoom(bounds_xy_m, origin_lat_deg)} if bounds_xy_m is not None and origin_lat_deg is not None else {}
        views.append(rrb.MapView(name="Map (tiles only online)", origin=MAP,
                                 overrides=_history(p for p in history if p.startswith(MAP + "/")), **zoom))
    left = rrb.Vertical(*views, row_shares=[2, 1][: len(views)])

    def series(name: str, origin: str, **kw) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=origin, axis_x=_WHOLE_RUN_AXIS, **kw)

    plots = rrb.Tabs(
        series("Uncertainty (m)", f"{PLOTS}/uncertainty"),
        rrb.Vertical(
            series("State of charge", f"{PLOTS}/battery/soc", axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
            series("Power (W)", f"{PLOTS}/battery/power_w"),
            name="Battery",
        ),
        series("Voltage (V)", f"{PLOTS}/battery/voltage_v"),
        series("RSSI (dBm)", f"{PLOTS}/rssi"),
        series("Messages", f"{PLOTS}/comms"),
        name="Plots",
    )
    sweep = _plot2d(SWEEP, "Last sweep: RSSI vs servo angle", "servo (deg)", "RSSI (dBm)")
    text = rrb.Tabs(rrb.TextLogView(name="Log", origin=LOG), rrb.TextDocumentView(name="Summary", origin=SUMMARY))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(left, rrb.Vertical(plots, text, row_shares=[1, 1]), column_shares=[11, 9]),
            sweep,  # wide and low: a 2D view keeps 1 deg = 1 dB, and a sweep spans 345 deg
            row_shares=[4, 1],
        ),
        # rerun-sdk 0.45 took the play state out of the blueprint: a live stream is told to
        # follow on the running viewer instead (RerunRecorder._follow)
        rrb.TimePanel(timeline=SIM_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )

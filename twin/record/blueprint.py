"""The default Rerun layout of a run: local view and map on the left; plots, the last
sweep, the log and the summary on the right.

Entities that accumulate a picture (tracks, measurement locations, bearing rays,
detections) are shown over the whole run up to the time cursor; everything else shows
its latest value. Paths follow ``twin.record.rerun_recorder``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import rerun.blueprint as rrb

from .rerun_recorder import SIM_TIME, history_entities


_WHOLE_RUN_AXIS = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                       end=rrb.TimeRangeBoundary.infinite()))


def _history(paths: Iterable[str]) -> dict[str, rrb.VisibleTimeRanges]:
    whole_run = rrb.VisibleTimeRanges(
        timeline=SIM_TIME, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
    )
    return {p: whole_run for p in paths}


def default_blueprint(
    robots: Sequence[str],
    tags: Sequence[str] = (),
    *,
    has_map: bool = True,
    bounds_xy_m: tuple[float, float, float, float] | None = None,
    origin_lat_deg: float | None = None,
) -> rrb.Blueprint:
    """The layout for a run with these robots and tags; ``bounds_xy_m`` = (xmin, ymin,
    xmax, ymax) of the lake frames the local view (north up) and, with the origin's
    latitude, sets the map's zoom."""
    history = history_entities(robots)
    local_kwargs = {}
    if bounds_xy_m is not None:
        x0, y0, x1, y1 = bounds_xy_m
        pad = 0.05 * max(x1 - x0, y1 - y0, 1.0)
        # the local view shows y flipped (north up): its bounds are in flipped coordinates
        local_kwargs["visual_bounds"] = rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad])
    # origin "/" so that the static y-flip logged on "local" applies (a view ignores the
    # transform of its own origin)
    local = rrb.Spatial2DView(
        name="Local (m, north up)",
        origin="/",
        contents=["+ /local/**"],
        overrides=_history(p for p in history if p.startswith("local/")),
        **local_kwargs,
    )
    spatial = [local]
    if has_map:
        zoom = {}
        if bounds_xy_m is not None and origin_lat_deg is not None:
            extent_m = max(bounds_xy_m[2] - bounds_xy_m[0], bounds_xy_m[3] - bounds_xy_m[1], 50.0)
            # web-mercator metres per pixel at zoom z: 156543 cos(lat) / 2^z; fit ~600 px
            zoom["zoom"] = float(np.clip(np.floor(np.log2(156543.0 * np.cos(np.radians(origin_lat_deg)) * 600 / extent_m)), 1, 19))
        spatial.append(
            rrb.MapView(name="Map", origin="map", overrides=_history(p for p in history if p.startswith("map/")), **zoom)
        )
    def series(name: str, origin: str, **kw) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=origin, axis_x=_WHOLE_RUN_AXIS, **kw)

    plots = rrb.Tabs(
        rrb.Vertical(
            series("State of charge", "plots/battery/soc", axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
            series("Voltage (V)", "plots/battery/voltage_v"),
            series("Power (W)", "plots/battery/power_w"),
            name="Battery",
        ),
        series("Uncertainty (m, 1-sigma major axis)", "plots/uncertainty"),
        series("RSSI (dBm)", "plots/rssi"),
        series("Messages", "plots/comms"),
        name="Plots",
    )
    sweep = rrb.Spatial2DView(name="Last sweep: RSSI (dBm, up) vs servo angle (deg)", origin="/",
                              contents=["+ /sweep/**"])
    text = rrb.Tabs(
        rrb.TextLogView(name="Log", origin="log"),
        rrb.TextDocumentView(name="Summary", origin="summary"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*spatial, row_shares=[3, 2][: len(spatial)]),
            rrb.Vertical(plots, sweep, text, row_shares=[3, 2, 2]),
            column_shares=[3, 2],
        ),
        # rerun-sdk 0.45 took the play state out of the blueprint: a live stream is told to
        # follow on the running viewer instead (RerunRecorder._follow)
        rrb.TimePanel(timeline=SIM_TIME),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )

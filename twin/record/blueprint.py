"""The default Rerun layout of a run: local view and map on the left; plots, the last
sweep, the log and the summary on the right.

Entities that accumulate a picture (tracks, measurement locations, bearing rays,
detections) are shown over the whole run up to the time cursor; everything else shows
its latest value. Paths follow ``twin.record.rerun_recorder``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import rerun.blueprint as rrb

from .rerun_recorder import SIM_TIME, history_entities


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
) -> rrb.Blueprint:
    """The layout for a run with these robots and tags; ``bounds_xy_m`` = (xmin, ymin,
    xmax, ymax) of the lake frames the local view (north up)."""
    history = history_entities(robots)
    local_kwargs = {}
    if bounds_xy_m is not None:
        x0, y0, x1, y1 = bounds_xy_m
        pad = 0.05 * max(x1 - x0, y1 - y0, 1.0)
        # the local view shows y flipped (north up): its bounds are in flipped coordinates
        local_kwargs["visual_bounds"] = rrb.VisualBounds2D(x_range=[x0 - pad, x1 + pad], y_range=[-y1 - pad, -y0 + pad])
    local = rrb.Spatial2DView(
        name="Local (m, north up)",
        origin="local",
        overrides=_history(p for p in history if p.startswith("local/")),
        **local_kwargs,
    )
    spatial = [local]
    if has_map:
        spatial.append(
            rrb.MapView(name="Map", origin="map", overrides=_history(p for p in history if p.startswith("map/")))
        )
    plots = rrb.Tabs(
        rrb.Vertical(
            rrb.TimeSeriesView(name="State of charge", origin="plots/battery/soc",
                               axis_y=rrb.ScalarAxis(range=(0.0, 1.0))),
            rrb.TimeSeriesView(name="Voltage (V)", origin="plots/battery/voltage_v"),
            rrb.TimeSeriesView(name="Power (W)", origin="plots/battery/power_w"),
            name="Battery",
        ),
        rrb.TimeSeriesView(name="Uncertainty (m, 1-sigma major axis)", origin="plots/uncertainty"),
        rrb.TimeSeriesView(name="RSSI (dBm)", origin="plots/rssi"),
        rrb.TimeSeriesView(name="Messages", origin="plots/comms"),
        name="Plots",
    )
    sweep = rrb.Spatial2DView(name="Last sweep: RSSI (dBm) vs servo angle (deg)", origin="sweep")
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
        rrb.TimePanel(timeline=SIM_TIME),
        collapse_panels=False,
    )

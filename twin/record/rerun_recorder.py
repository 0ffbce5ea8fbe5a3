"""The Rerun recording of a run: a telemetry sink that turns records into entities.

``RerunRecorder`` keeps the records it is given in a list (cheap during the run) and
converts them in batches: at ``close()``, every ``max_pending`` records, and every
``flush_interval_s`` of wall time (1 s when streaming to a viewer). Each batch goes out with
``send_columns``, one call per entity, so a 6-hour deployment costs seconds. Static
content (lake, tags, homes, series styles) is logged once at ``run_start``, which also
creates the run's own ``RecordingStream``: application ``twin``, recording id derived
from the scenario name and seed (``recording_id_for``), so parallel runs never mix.

Timelines: ``sim_time`` (duration, seconds of ``t_s``) on every row; ``wall_time``
(timestamp) too when the records carry ``wall_time`` (Unix seconds, hardware runs).
Coordinates are local ENU metres; the local view flips y (a static ``Transform3D`` on
``local``) so north is up. Entity paths (``{r}`` robot, ``{t}`` tag):

    map/lake                         GeoLineStrings  static: outline, islands
    map/tags/{t}/truth               GeoPoints       static: true position (simulation)
    map/tags/{t}/estimate            GeoPoints       per estimate
    map/tags/{t}/estimate/ellipse    GeoLineStrings  per estimate, 1-sigma outline
    map/robots/{r}                   GeoPoints       per pose, estimated position
    map/robots/{r}/track             GeoLineStrings  one segment per track step (history)
    local/lake, local/lake/islands   LineStrips2D    static
    local/base                       Points2D        static, when run_start has base_xy_m
    local/robots/{r}/home            Points2D        static
    local/robots/{r}/true            Points2D        per pose (simulation only)
    local/robots/{r}/estimated       Points2D        per pose, labelled with the phase
    local/robots/{r}/heading         Arrows2D        per pose
    local/robots/{r}/gps_error       LineStrips2D    per pose, true -> estimated
    local/robots/{r}/track/true      LineStrips2D    one segment per track step (history)
    local/robots/{r}/track/estimated LineStrips2D    idem
    local/robots/{r}/measurements    Points2D        per bearing attempt (history)
    local/robots/{r}/plan            LineStrips2D    per plan: pose -> next location
    local/robots/{r}/plan/next       Points2D        per plan, labelled with why
    local/bearings/{r}               LineStrips2D    per good bearing: rays z and z+pi,
                                                     the used one wide (history)
    local/detections/{r}             Points2D        per detection (history)
    local/tags/{t}/truth             Points2D        static (simulation)
    local/tags/{t}/estimate          Points2D        per estimate
    local/tags/{t}/estimate/ellipse  LineStrips2D    per estimate, 1-sigma outline
    local/paths/{r}/{name}           LineStrips2D    per path record (lanes, local search)
    local/circles/{r}/{t}/{name}     LineStrips2D    per circle record
    local/comms/{a}-{b}              LineStrips2D    while the link is up, empty when down
    sweep/{r}                        LineStrips2D    per sweep: RSSI dBm (y) vs servo deg (x)
    sweep/{r}/samples                Points2D        idem, the samples heard
    sweep/{r}/peak                   LineStrips2D    per bearing: servo angles of z, z+pi
    plots/battery/soc/{r}            Scalars         per battery record (0..1)
    plots/battery/voltage_v/{r}      Scalars
    plots/battery/power_w/{r}        Scalars
    plots/rssi/{r}                   Scalars         per sample heard, dBm
    plots/uncertainty/{t}            Scalars         per estimate, 1-sigma major axis, m
    plots/uncertainty/target         Scalars         the precision target at start and end
    plots/comms/delivered            Scalars         cumulative count of delivered messages
    plots/comms/lost                 Scalars         cumulative count of lost messages
    plots/comms/latency_s            Scalars         per delivered message
    log/run, log/{r}                 TextLog         phases, detections, decisions, warnings
    summary                          TextDocument    static: the run summary at run_end
"""

from __future__ import annotations

import math
import sys
import threading
import time
import uuid
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr

SIM_TIME = "sim_time"
WALL_TIME = "wall_time"
APPLICATION_ID = "twin"
ELLIPSE_POINTS = 48
_NS = uuid.UUID("5b1d2a7e-0c4f-4e59-9a43-7f6c1e0d9b21")  # namespace of twin recording ids

_PALETTE = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (188, 189, 34), (23, 190, 207), (127, 127, 127),
]
_GREY = (150, 150, 150)
_LAKE = (70, 130, 200)
_PATH_COLORS = {"lanes": (110, 110, 110), "local_search": (255, 150, 30)}
_LEVELS = {"info": "INFO", "warn": "WARN", "warning": "WARN", "error": "ERROR", "debug": "DEBUG"}


def recording_id_for(scenario: str, seed: Any, variant: str = "") -> str:
    """Deterministic recording id of a run: same scenario name, seed and variant, same id."""
    return str(uuid.uuid5(_NS, f"{scenario}\x00{seed}\x00{variant}"))


def _part(name: Any) -> str:
    return rr.escape_entity_path_part(str(name))


def history_entities(robots) -> list[str]:
    """Entities whose whole history up to the cursor is the picture (see ``blueprint``)."""
    out = []
    for r in map(_part, robots):
        out += [f"local/robots/{r}/track/true", f"local/robots/{r}/track/estimated",
                f"local/robots/{r}/measurements", f"local/bearings/{r}", f"local/detections/{r}",
                f"map/robots/{r}/track"]
    return out


def ellipse_outline(mean_xy, cov, n: int = ELLIPSE_POINTS, k_sigma: float = 1.0) -> np.ndarray:
    """Closed (n+1, 2) outline of the ``k_sigma`` ellipse of a 2x2 covariance, rotated
    along its eigenvectors (``Ellipses2D`` has no rotation)."""
    w, v = np.linalg.eigh(np.asarray(cov, dtype=float))
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    a[-1] = 0.0
    unit = np.stack([np.cos(a), np.sin(a)], -1) * (k_sigma * np.sqrt(np.clip(w, 0.0, None)))
    return np.asarray(mean_xy, dtype=float) + unit @ v.T


def _circle(center, radius: float, n: int = 72) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.asarray(center, dtype=float) + radius * np.stack([np.cos(a), np.sin(a)], -1)


def uncertainty_m(cov) -> float:
    """1-sigma length of the major axis (as ``twin.runtime.uncertainty_m``)."""
    w = np.linalg.eigvalsh(np.asarray(cov, dtype=float))
    return float(math.sqrt(max(w[-1], 0.0)))


class _Columns:
    """Rows of one entity, kept as flat component lists until they are sent."""

    __slots__ = ("archetype", "t", "wall", "data", "lens")

    def __init__(self, archetype) -> None:
        self.archetype = archetype
        self.t: list[float] = []
        self.wall: list[float | None] = []
        self.data: dict[str, list] = {}
        self.lens: dict[str, list[int]] = {}

    def row(self, t: float, wall: float | None, **components: list) -> None:
        n = len(self.t)
        self.t.append(t)
        self.wall.append(wall)
        for name, values in components.items():
            data = self.data.get(name)
            if data is None:
                data = self.data[name] = []
                self.lens[name] = [0] * n
            data.extend(values)
            self.lens[name].append(len(values))
        if len(self.lens) != len(components):  # a component missing from this row: empty
            for name, lens in self.lens.items():
                if len(lens) == n:
                    lens.append(0)

    def __len__(self) -> int:
        return len(self.t)


class _Series:
    """One scalar time series: three appends a row."""

    __slots__ = ("t", "wall", "v")

    def __init__(self) -> None:
        self.t: list[float] = []
        self.wall: list[float | None] = []
        self.v: list[float] = []

    def add(self, t: float, wall, v: float) -> None:
        self.t.append(t)
        self.wall.append(wall)
        self.v.append(v)

    def __len__(self) -> int:
        return len(self.t)


class _Poses:
    """A robot's poses and track steps, kept as flat lists and sent vectorized."""

    __slots__ = ("t", "wall", "est", "true", "heading", "labels", "step_t", "step_wall", "step_est", "step_true")

    def __init__(self) -> None:
        self.t: list[float] = []
        self.wall: list[float | None] = []
        self.est: list[tuple[float, float]] = []
        self.true: list[tuple[float, float]] = []  # (nan, nan) on hardware
        self.heading: list[float] = []
        self.labels: list[str] = []
        self.step_t: list[float] = []
        self.step_wall: list[float | None] = []
        self.step_est: list[tuple] = []  # (x0, y0, x1, y1)
        self.step_true: list[tuple] = []  # idem, nan without truth

    def __len__(self) -> int:
        return len(self.t)


_XY = {"positions", "vectors", "origins"}
_STRIP_TYPE = rr.components.LineStrip2DBatch._ARROW_DATATYPE
_GEO_STRIP_TYPE = rr.components.GeoLineStringBatch._ARROW_DATATYPE
_STRIPS = {"strips", "line_strings"}


class RerunRecorder:
    """Telemetry sink writing a Rerun recording of the run.

    Give at least one destination: ``path`` (an ``.rrd`` file), ``spawn`` (start a viewer)
    or ``connect`` (URL of a running viewer, e.g. ``rerun+http://127.0.0.1:9876/proxy``);
    or an existing ``recording`` stream (tests). Pending records are converted and sent
    every ``flush_interval_s`` of wall time (default 1 s when streaming, 10 s for a file
    alone), every ``max_pending`` records and at ``close()``; batching changes chunking,
    never content.
    """

    DEFAULT_PORT = 9876

    def __init__(
        self,
        path: str | None = None,
        *,
        spawn: bool = False,
        connect: str | None = None,
        recording: rr.RecordingStream | None = None,
        recording_id: str | None = None,
        id_suffix: str = "",
        blueprint: bool = True,
        flush_interval_s: float | None = None,
        max_pending: int = 50_000,
        ray_length_m: float = 150.0,
        track_step_m: float = 1.0,
        spawn_port: int = DEFAULT_PORT,
        flush_timeout_s: float = 20.0,
    ) -> None:
        if not (path or spawn or connect or recording):
            raise ValueError("RerunRecorder needs a path, spawn, connect or a recording")
        self.path, self.spawn, self.connect = path, spawn, connect
        self.recording = recording
        self.recording_id = recording_id
        self.id_suffix = id_suffix
        self.blueprint = blueprint
        self.streaming = bool(spawn or connect)
        self.flush_interval_s = flush_interval_s if flush_interval_s is not None else (1.0 if self.streaming else 10.0)
        self.max_pending = max_pending
        self.ray_length_m = ray_length_m
        self.track_step_m = track_step_m
        self.spawn_port = spawn_port
        self.flush_timeout_s = flush_timeout_s
        self.closed = False
        self._opened = False
        self._pending: list[dict[str, Any]] = []
        self._last_flush = time.monotonic()
        self._cols: dict[str, _Columns] = {}
        self._styles: dict[str, object] = {}
        self._series: dict[str, _Series] = {}
        self._poses: dict[str, _Poses] = {}
        self._origin: tuple[float, float] | None = None
        self._robot_color: dict[str, tuple[int, int, int]] = {}
        self._tag_color: dict[str, tuple[int, int, int]] = {}
        self._homes: dict[str, list[float]] = {}
        self._base: list[float] | None = None
        self._duration_s: float | None = None
        self._precision_m: float | None = None
        self._target_logged = False
        self._phase: dict[str, str] = {}
        self._phase_at: dict[str, float] = {}
        self._est: dict[str, tuple[float, float]] = {}
        self._track: dict[str, tuple[tuple[float, float] | None, tuple[float, float]]] = {}
        self._sweeps: dict[Any, list[tuple[float, float | None, float]]] = defaultdict(list)
        self._links: dict[tuple[str, str], bool] = {}
        self._delivered = 0
        self._lost = 0
        self._last_t = 0.0
        self._last_wall: float | None = None
        self.counts: dict[str, int] = defaultdict(int)  # records seen per kind

    # -- the sink --------------------------------------------------------------------
    def write(self, record: dict[str, Any]) -> None:
        if self.closed:
            return
        self._pending.append(record)
        if len(self._pending) >= self.max_pending or (
            self.flush_interval_s is not None and time.monotonic() - self._last_flush >= self.flush_interval_s
        ):
            self.flush()

    def flush(self) -> None:
        """Convert the pending records and send them, column-wise, one call per entity."""
        pending, self._pending = self._pending, []
        self._last_flush = time.monotonic()
        for rec in pending:
            self.counts[rec["kind"]] += 1
            handler = getattr(self, "_on_" + rec["kind"], None)
            if not self._opened and rec["kind"] != "run_start":
                self._open({"scenario": "unknown", "seed": None})
            if rec["t_s"] > self._last_t:
                self._last_t = float(rec["t_s"])
            wall = rec.get("wall_time")
            if wall is not None:
                self._last_wall = wall
            if handler is not None:
                handler(rec, float(rec["t_s"]), wall)
        self._send()

    def close(self) -> None:
        if self.closed:
            return
        self.flush()
        for sweep_id in list(self._sweeps):  # sweeps cut short by the end of the run
            self._emit_sweep(sweep_id, None, wall=self._last_wall)
        self._finish_target()
        self._send()
        self.closed = True
        if self.recording is not None:
            try:  # a viewer that is gone must not hang the end of a run
                self.recording.flush(timeout_sec=self.flush_timeout_s if self.streaming else 1e38)
            except Exception as exc:  # noqa: BLE001 - the SDK raises a bare error on timeout
                print(f"rerun: the viewer did not take the whole recording ({exc}); "
                      "--rerun FILE or --journal FILE keep all of it", file=sys.stderr)
            if self.path or self.streaming:
                self.recording.disconnect()

    # -- the stream ------------------------------------------------------------------
    def _open(self, start: dict[str, Any]) -> None:
        self._opened = True
        rid = self.recording_id or recording_id_for(
            start.get("scenario", "unknown"), start.get("seed"), str(start.get("run_id", "")) + self.id_suffix
        )
        self.recording_id = rid
        bp = None
        if self.blueprint:
            from .blueprint import default_blueprint

            outline = start.get("lake_outline_xy_m") or []
            bounds = None
            if outline:
                xy = np.asarray(outline, dtype=float)
                bounds = (*xy.min(0), *xy.max(0))
            bp = default_blueprint([r["name"] for r in start.get("robots", [])],
                                   [t["name"] for t in start.get("tags", [])],
                                   has_map=start.get("origin_lat_lon") is not None, bounds_xy_m=bounds,
                                   origin_lat_deg=(start.get("origin_lat_lon") or [None])[0])
        if self.recording is None:
            self.recording = rr.RecordingStream(APPLICATION_ID, recording_id=rid, send_properties=False)
            sinks = []
            if self.path:
                sinks.append(rr.FileSink(str(self.path)))
            if self.spawn:  # the viewer installed beside this Python, else the one on PATH
                exe = Path(sys.executable).with_name("rerun")
                rr.spawn(port=self.spawn_port, connect=False, executable_path=str(exe) if exe.exists() else None,
                         recording=self.recording)
                sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{self.spawn_port}/proxy"))
            if self.connect:
                sinks.append(rr.GrpcSink(self.connect))
            self.recording.set_sinks(*sinks, default_blueprint=bp)
        elif bp is not None:
            self.recording.send_blueprint(bp)
        self.recording.send_recording_name(f"{start.get('scenario', 'run')} seed {start.get('seed')}")
        # a recording opens in the viewer of its own minor version: say which one wrote it
        self.recording.send_property("twin", rr.AnyValues(rerun_sdk_version=rr.__version__,
                                                          viewer_hint=f"open with rerun {rr.__version__}"))
        if self.streaming:
            self._follow()

    def _follow(self) -> None:
        """Ask the live viewer to follow the incoming data on ``sim_time``. Since rerun-sdk
        0.45 the play state is a command to a running viewer (``rr.Viewer.set_time``), not
        part of the blueprint. Best effort, in the background: the run never waits for the
        viewer and a viewer that does not answer just keeps its own play state."""
        url = self.connect or f"rerun+http://127.0.0.1:{self.spawn_port}/proxy"

        def follow() -> None:
            try:
                rr.Viewer.connect(url).set_time(SIM_TIME, play_state="following")
            except Exception:  # noqa: BLE001 - an old viewer or a proxy without the control API
                pass

        threading.Thread(target=follow, name="rerun-follow", daemon=True).start()

    def _static(self, path: str, archetype) -> None:
        self.recording.log(path, archetype, static=True)

    def _style(self, path: str, archetype) -> None:
        """A static style (colours, radii, series name) logged once the entity gets data."""
        self._styles[path] = archetype

    def _col(self, path: str, archetype) -> _Columns:
        c = self._cols.get(path)
        if c is None:
            c = self._cols[path] = _Columns(archetype)
            self._styled(path)
        return c

    def _styled(self, path: str) -> str:
        """Log the entity's pending static style, if any (first data of the entity)."""
        style = self._styles.pop(path, None)
        if style is not None:
            self._static(path, style)
        return path

    def _scalar(self, path: str) -> _Series:
        c = self._series.get(path)
        if c is None:
            c = self._series[path] = _Series()
            self._styled(path)
        return c

    def _indexes(self, t: list, wall: list) -> list:
        indexes = [rr.TimeColumn(SIM_TIME, duration=np.asarray(t, dtype=np.float64))]
        if wall and wall[0] is not None and all(w is not None for w in wall):
            indexes.append(rr.TimeColumn(WALL_TIME, timestamp=np.asarray(wall, dtype=np.float64)))
        return indexes

    def _send_poses(self, name: str, b: _Poses) -> None:
        n = len(b)
        p = _part(name)
        send = self.recording.send_columns
        ones = np.ones(n, dtype=np.int64)
        idx = self._indexes(b.t, b.wall)
        est = np.asarray(b.est, dtype=np.float64).reshape(-1, 2)
        for k in ("estimated", "heading", "true", "gps_error"):
            self._styled(f"local/robots/{p}/{k}")
        send(f"local/robots/{p}/estimated", indexes=idx,
             columns=[*rr.Points2D.columns(positions=est.astype(np.float32)).partition(ones),
                      *rr.Points2D.columns(labels=b.labels).partition(ones)])
        h = np.asarray(b.heading, dtype=np.float64)
        send(f"local/robots/{p}/heading", indexes=idx,
             columns=[*rr.Arrows2D.columns(origins=est.astype(np.float32)).partition(ones),
                      *rr.Arrows2D.columns(vectors=(10.0 * np.column_stack([np.cos(h), np.sin(h)])).astype(np.float32)).partition(ones)])
        true = np.asarray(b.true, dtype=np.float64).reshape(-1, 2)
        has = ~np.isnan(true[:, 0])
        if has.any():
            k = int(has.sum())
            tidx = self._indexes(list(np.asarray(b.t)[has]), [w for w, ok in zip(b.wall, has) if ok])
            send(f"local/robots/{p}/true", indexes=tidx,
                 columns=rr.Points2D.columns(positions=true[has].astype(np.float32)).partition(np.ones(k, dtype=np.int64)))
            seg = np.stack([true[has], est[has]], axis=1)
            send(f"local/robots/{p}/gps_error", indexes=tidx,
                 columns=rr.LineStrips2D.columns(strips=self._strips(seg, False)).partition(np.ones(k, dtype=np.int64)))
        if self._origin is not None:
            path = self._styled(f"map/robots/{p}")
            send(path, indexes=idx, columns=rr.GeoPoints.columns(positions=self._latlon(est)).partition(ones))
        m = len(b.step_t)
        if m:
            sidx = self._indexes(b.step_t, b.step_wall)
            seg_est = np.asarray(b.step_est, dtype=np.float64).reshape(-1, 2, 2)
            seg_true = np.asarray(b.step_true, dtype=np.float64).reshape(-1, 2, 2)
            targets = [(f"local/robots/{p}/track/estimated", rr.LineStrips2D, seg_est, False, np.ones(m, bool))]
            targets.append((f"local/robots/{p}/track/true", rr.LineStrips2D, seg_true, False, ~np.isnan(seg_true[:, :, 0]).any(1)))
            if self._origin is not None:
                targets.append((f"map/robots/{p}/track", rr.GeoLineStrings, seg_est, True, np.ones(m, bool)))
            for path, arch, seg, geo, ok in targets:
                if not ok.any():
                    continue
                self._styled(path)
                k = int(ok.sum())
                comp = {"line_strings" if geo else "strips": self._strips(seg[ok], geo)}
                send(path, indexes=sidx if k == m else self._indexes(list(np.asarray(b.step_t)[ok]),
                                                                     [w for w, o in zip(b.step_wall, ok) if o]),
                     columns=arch.columns(**comp).partition(np.ones(k, dtype=np.int64)))

    def _send(self) -> None:
        if not self._opened:
            return
        for name, b in self._poses.items():
            if len(b):
                self._send_poses(name, b)
                self._poses[name] = _Poses()
        for path, c in self._series.items():
            if len(c):
                self.recording.send_columns(path, indexes=self._indexes(c.t, c.wall),
                                            columns=rr.Scalars.columns(scalars=np.asarray(c.v, dtype=np.float64)))
                c.t, c.wall, c.v = [], [], []
        for path, c in self._cols.items():
            if not len(c):
                continue
            indexes = self._indexes(c.t, c.wall)
            geo = c.archetype in (rr.GeoPoints, rr.GeoLineStrings)
            columns = []
            for name, values in c.data.items():
                columns.extend(c.archetype.columns(**{name: self._convert(name, values, geo)}).partition(c.lens[name]))
            self.recording.send_columns(path, indexes=indexes, columns=columns)
            c.t, c.wall = [], []
            c.data, c.lens = {}, {}

    def _convert(self, name: str, values: list, geo: bool):
        if name in _XY:
            xy = np.asarray(values, dtype=np.float64).reshape(-1, 2)
            return self._latlon(xy) if geo else xy.astype(np.float32)
        if name in _STRIPS:
            return self._strips(values, geo)
        if name in ("scalars",):
            return np.asarray(values, dtype=np.float64)
        if name in ("radii",):
            return np.asarray(values, dtype=np.float32)
        return values

    def _strips(self, values: list, geo: bool) -> pa.Array:
        """Line strips as one Arrow list array (no per-strip Python conversion)."""
        try:  # all strips of one length (segments, ellipses): one array
            pts = np.asarray(values, dtype=np.float64)
            sizes = np.full(len(values), pts.shape[1] if pts.ndim == 3 else 0, dtype=np.int64)
            pts = pts.reshape(-1, 2)
        except ValueError:
            sizes = np.fromiter(map(len, values), dtype=np.int64, count=len(values))
            pts = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1, 2) for v in values])
        if geo:
            pts, arrow_type, dtype = self._latlon(pts), _GEO_STRIP_TYPE, np.float64
        else:
            arrow_type, dtype = _STRIP_TYPE, np.float32
        offsets = np.zeros(len(sizes) + 1, dtype=np.int32)
        np.cumsum(sizes, out=offsets[1:])
        inner = pa.FixedSizeListArray.from_arrays(pa.array(pts.astype(dtype).ravel()), type=arrow_type.value_type)
        return pa.ListArray.from_arrays(pa.array(offsets), inner, type=arrow_type)

    def _latlon(self, xy: np.ndarray) -> np.ndarray:
        from twin.scenario.geo import enu_to_latlon

        return enu_to_latlon(xy, self._origin) if len(xy) else xy

    # -- record handlers (one per kind) ------------------------------------------------
    def _on_run_start(self, r: dict, t: float, wall) -> None:
        if not self._opened:
            self._open(r)
        ll = r.get("origin_lat_lon")
        self._origin = (float(ll[0]), float(ll[1])) if ll else None
        self._duration_s = r.get("duration_s")
        self._precision_m = r.get("precision_m")
        outline = r.get("lake_outline_xy_m") or []
        islands = r.get("islands_xy_m") or []
        # north up: the local view shows y flipped; hover values stay ENU metres
        self._static("local", rr.Transform3D(scale=[1.0, -1.0, 1.0]))
        self._static("sweep", rr.Transform3D(scale=[1.0, -3.0, 1.0]))
        ring = lambda pts: np.vstack([pts, pts[:1]]) if len(pts) else np.zeros((0, 2))  # noqa: E731
        if outline:
            self._static("local/lake", rr.LineStrips2D([ring(np.asarray(outline, float))], colors=[_LAKE],
                                                       radii=[rr.Radius.ui_points(1.5)], labels=["lake"]))
        if islands:
            self._static("local/lake/islands", rr.LineStrips2D([ring(np.asarray(i, float)) for i in islands],
                                                               colors=[(90, 160, 60)], radii=[rr.Radius.ui_points(1.5)]))
        if self._origin is not None and outline:
            rings = [ring(np.asarray(outline, float))] + [ring(np.asarray(i, float)) for i in islands]
            self._static("map/lake", rr.GeoLineStrings(lat_lon=[self._latlon(x) for x in rings], colors=[_LAKE],
                                                       radii=[rr.Radius.ui_points(2.0)]))
        if r.get("base_xy_m") is not None:
            self._base = [float(v) for v in r["base_xy_m"]]
            self._static("local/base", rr.Points2D([self._base], labels=["base"], colors=[(0, 0, 0)],
                                                   radii=[rr.Radius.ui_points(5.0)]))
        for i, tag in enumerate(r.get("tags", [])):
            name, color = tag["name"], _PALETTE[i % len(_PALETTE)]
            self._tag_color[name] = color
            p = _part(name)
            if tag.get("true_xy_m") is not None:
                self._static(f"local/tags/{p}/truth", rr.Points2D([tag["true_xy_m"]], colors=[color], labels=[name],
                                                                  radii=[rr.Radius.ui_points(3.0)]))
                if self._origin is not None:
                    self._static(f"map/tags/{p}/truth", rr.GeoPoints(lat_lon=self._latlon(np.array([tag["true_xy_m"]])),
                                                                     colors=[color], radii=[rr.Radius.ui_points(4.0)]))
            self._style(f"local/tags/{p}/estimate", rr.Points2D.from_fields(
                colors=[color], radii=[rr.Radius.ui_points(4.0)], labels=[f"{name} estimate"]))
            self._style(f"local/tags/{p}/estimate/ellipse", rr.LineStrips2D.from_fields(
                colors=[color], radii=[rr.Radius.ui_points(1.0)]))
            self._style(f"plots/uncertainty/{p}", rr.SeriesLines(colors=[color], names=[name]))
            if self._origin is not None:
                self._style(f"map/tags/{p}/estimate", rr.GeoPoints.from_fields(colors=[color], radii=[rr.Radius.ui_points(5.0)]))
                self._style(f"map/tags/{p}/estimate/ellipse", rr.GeoLineStrings.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.0)]))
        for i, robot in enumerate(r.get("robots", [])):
            name, color = robot["name"], _PALETTE[(i + 3) % len(_PALETTE)]
            self._robot_color[name] = color
            p = _part(name)
            if robot.get("home_xy_m") is not None:
                self._homes[name] = [float(v) for v in robot["home_xy_m"]]
                self._static(f"local/robots/{p}/home", rr.Points2D([self._homes[name]], colors=[color],
                                                                   labels=[f"{name} home"], radii=[rr.Radius.ui_points(4.0)]))
            self._style(f"local/robots/{p}/true", rr.Points2D.from_fields(colors=[(0, 0, 0)], radii=[rr.Radius.ui_points(3.0)]))
            self._style(f"local/robots/{p}/estimated", rr.Points2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(5.0)]))
            self._style(f"local/robots/{p}/heading", rr.Arrows2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.5)]))
            self._style(f"local/robots/{p}/gps_error", rr.LineStrips2D.from_fields(colors=[(220, 0, 0)], radii=[rr.Radius.ui_points(1.0)]))
            self._style(f"local/robots/{p}/track/true", rr.LineStrips2D.from_fields(colors=[(60, 60, 60)], radii=[rr.Radius.ui_points(0.75)]))
            self._style(f"local/robots/{p}/track/estimated", rr.LineStrips2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.0)]))
            self._style(f"local/robots/{p}/measurements", rr.Points2D.from_fields(radii=[rr.Radius.ui_points(3.5)]))
            self._style(f"local/robots/{p}/plan", rr.LineStrips2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(0.75)]))
            self._style(f"local/robots/{p}/plan/next", rr.Points2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(4.0)]))
            self._style(f"local/detections/{p}", rr.Points2D.from_fields(colors=[(255, 200, 0)], radii=[rr.Radius.ui_points(2.5)],
                                                                                   show_labels=[False]))
            self._style(f"sweep/{p}", rr.LineStrips2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.5)], labels=[name]))
            self._style(f"sweep/{p}/samples", rr.Points2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(3.0)]))
            self._style(f"sweep/{p}/peak", rr.LineStrips2D.from_fields(radii=[rr.Radius.ui_points(1.0)]))
            for series in ("soc", "voltage_v", "power_w"):
                self._style(f"plots/battery/{series}/{p}", rr.SeriesLines(colors=[color], names=[name]))
            self._style(f"plots/rssi/{p}", rr.SeriesPoints(colors=[color], names=[name], marker_sizes=[1.5]))
            if self._origin is not None:
                self._style(f"map/robots/{p}", rr.GeoPoints.from_fields(colors=[color], radii=[rr.Radius.ui_points(6.0)]))
                self._style(f"map/robots/{p}/track", rr.GeoLineStrings.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.5)]))
        self._style("plots/uncertainty/target", rr.SeriesLines(colors=[(0, 0, 0)], names=["target"], widths=[1.0]))
        self._style("plots/comms/delivered", rr.SeriesLines(colors=[(44, 160, 44)], names=["delivered"]))
        self._style("plots/comms/lost", rr.SeriesLines(colors=[(214, 39, 40)], names=["lost"]))
        self._style("plots/comms/latency_s", rr.SeriesPoints(colors=[(31, 119, 180)], names=["latency s"], marker_sizes=[1.5]))
        if self._precision_m is not None:
            self._scalar("plots/uncertainty/target").add(t, wall, float(self._precision_m))
        text = f"run start: scenario {r.get('scenario')} seed {r.get('seed')}, {len(r.get('robots', []))} robots, {len(r.get('tags', []))} tags"
        self._log(t, wall, None, "INFO", text)

    def _finish_target(self) -> None:
        if self._precision_m is None or self._target_logged:
            return
        self._target_logged = True
        end = self._last_t  # the run's end (run_end), not the mission's duration limit
        self._scalar("plots/uncertainty/target").add(end, self._last_wall, float(self._precision_m))

    def _log(self, t: float, wall, robot: str | None, level: str, text: str) -> None:
        self._col(f"log/{_part(robot) if robot else 'run'}", rr.TextLog).row(t, wall, text=[text], level=[level])

    def _on_pose(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        b = self._poses.get(name)
        if b is None:
            b = self._poses[name] = _Poses()
        e = r["est_xy_m"]
        est = (float(e[0]), float(e[1]))
        tr = r.get("true_xy_m")
        true = (float(tr[0]), float(tr[1])) if tr is not None else (math.nan, math.nan)
        self._est[name] = est
        label = f"{name}: {self._phase[name]}" if name in self._phase else name
        if not r.get("fix", True):
            label += " (no fix)"
        b.t.append(t)
        b.wall.append(wall)
        b.est.append(est)
        b.true.append(true)
        b.heading.append(float(r.get("heading_rad") or 0.0))
        b.labels.append(label)
        last = self._track.get(name)
        if last is None or math.dist(last[1], est) >= self.track_step_m:
            if last is not None:
                b.step_t.append(t)
                b.step_wall.append(wall)
                b.step_est.append((*last[1], *est))
                b.step_true.append((*last[0], *true))
            self._track[name] = (true, est)
            for (a, c), up in self._links.items():
                if up and name in (a, c):
                    self._draw_link(t, wall, a, c)

    def _on_battery(self, r: dict, t: float, wall) -> None:
        p = _part(r["robot"])
        for series in ("soc", "voltage_v", "power_w"):
            if r.get(series) is not None:
                self._scalar(f"plots/battery/{series}/{p}").add(t, wall, float(r[series]))

    def _on_sample(self, r: dict, t: float, wall) -> None:
        rssi = r.get("rssi_dbm")
        servo_deg = math.degrees(float(r["servo_rad"]))
        offset = float(r.get("bearing_world_rad", r["servo_rad"])) - float(r["servo_rad"])
        self._sweeps[(r["robot"], r.get("sweep_id"))].append((servo_deg, rssi, offset))
        if rssi is not None:
            self._scalar(f"plots/rssi/{_part(r['robot'])}").add(t, wall, float(rssi))

    def _emit_sweep(self, key, bearing: dict | None, t: float | None = None, wall=None) -> None:
        samples = self._sweeps.pop(key, [])
        heard = [(s, q) for s, q, _ in samples if q is not None]
        if not heard:
            return
        p = _part(key[0])
        t = self._last_t if t is None else t
        pts = np.array(heard, dtype=float)
        self._col(f"sweep/{p}", rr.LineStrips2D).row(t, wall, strips=[pts])
        self._col(f"sweep/{p}/samples", rr.Points2D).row(t, wall, positions=pts.tolist())
        if bearing is None or not bearing.get("ok"):
            return
        lo, hi = float(pts[:, 1].min()), float(pts[:, 1].max())
        smin, smax = min(s for s, _, _ in samples), max(s for s, _, _ in samples)
        offset = samples[0][2]
        strips, colors = [], []
        for ang in (bearing.get("z_rad"), bearing.get("z_twin_rad")):
            if ang is None:
                continue
            s = math.degrees(float(ang) - offset)
            s = smin + (s - smin) % 360.0
            if s <= smax + 1e-6:
                strips.append(np.array([[s, lo - 3.0], [s, hi + 3.0]]))
                colors.append(self._robot_color.get(key[0], _GREY) if _same(ang, bearing.get("used_rad")) else _GREY)
        self._col(f"sweep/{p}/peak", rr.LineStrips2D).row(t, wall, strips=strips, colors=colors)

    def _on_bearing(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        p = _part(name)
        self._emit_sweep((name, r.get("sweep_id")), r, t, wall)
        xy = [float(v) for v in r["sensor_xy_m"]]
        ok = bool(r.get("ok"))
        tag = r.get("tag")
        color = self._tag_color.get(tag, _GREY) if ok else (200, 0, 0)
        self._col(f"local/robots/{p}/measurements", rr.Points2D).row(t, wall, positions=[xy], colors=[color])
        if not ok:
            self._log(t, wall, name, "WARN", f"{name}: bearing on {tag} failed ({r.get('reason')})")
            return
        used = r.get("used_rad")
        strips, colors, radii = [], [], []
        for ang in (r["z_rad"], r["z_twin_rad"]):
            ang = float(ang)
            strips.append(np.array([xy, [xy[0] + self.ray_length_m * math.cos(ang), xy[1] + self.ray_length_m * math.sin(ang)]]))
            emphasized = _same(ang, used)
            colors.append(self._tag_color.get(tag, _GREY) if emphasized or used is None else _GREY)
            radii.append(rr.Radius.ui_points(2.0 if emphasized else 0.75))
        self._col(f"local/bearings/{p}", rr.LineStrips2D).row(t, wall, strips=strips, colors=colors, radii=radii)
        which = "z" if _same(r["z_rad"], used) else "z+pi" if _same(r["z_twin_rad"], used) else "neither (unresolved)"
        self._log(t, wall, name, "DEBUG", f"{name}: bearing on {tag}: z = {math.degrees(float(r['z_rad'])):.1f} deg, used {which}")

    def _on_estimate(self, r: dict, t: float, wall) -> None:
        tag = r["tag"]
        p = _part(tag)
        mean = [float(v) for v in r["mean_xy_m"]]
        cov = np.asarray(r["cov_m2"], dtype=float)
        outline = ellipse_outline(mean, cov)
        sigma = uncertainty_m(cov)
        self._col(f"local/tags/{p}/estimate", rr.Points2D).row(t, wall, positions=[mean])
        self._col(f"local/tags/{p}/estimate/ellipse", rr.LineStrips2D).row(t, wall, strips=[outline])
        self._scalar(f"plots/uncertainty/{p}").add(t, wall, sigma)
        if self._origin is not None:
            self._col(f"map/tags/{p}/estimate", rr.GeoPoints).row(t, wall, positions=[mean])
            self._col(f"map/tags/{p}/estimate/ellipse", rr.GeoLineStrings).row(t, wall, line_strings=[outline])
        target = r.get("target_m", self._precision_m)
        self._log(t, wall, None, "DEBUG", f"estimate {tag}: ({mean[0]:.1f}, {mean[1]:.1f}) m, 1-sigma {sigma:.1f} m"
                  + (f" (target {target:g} m)" if target is not None else "") + f", {r.get('n_bearings')} bearings, {r.get('method')}")

    def _on_detection(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        xy = r.get("xy_m") or self._est.get(name)
        if xy is not None:
            self._col(f"local/detections/{_part(name)}", rr.Points2D).row(t, wall, positions=[[float(v) for v in xy]],
                                                                            labels=[str(r.get("tag"))])
        rssi = r.get("rssi_dbm")
        self._log(t, wall, name, "INFO", f"{name}: heard {r.get('tag')}" + (f" at {rssi:.0f} dBm" if rssi is not None else ""))

    def _on_message(self, r: dict, t: float, wall) -> None:
        if r.get("delivered"):
            self._delivered += 1
            self._scalar("plots/comms/delivered").add(t, wall, float(self._delivered))
            if r.get("latency_s") is not None:
                self._scalar("plots/comms/latency_s").add(t, wall, float(r["latency_s"]))
        else:
            self._lost += 1
            self._scalar("plots/comms/lost").add(t, wall, float(self._lost))

    def _where(self, name: str):
        if name in self._est:
            return self._est[name]
        if name in self._homes:
            return self._homes[name]
        if name == "base":
            return self._base
        return None

    def _draw_link(self, t: float, wall, a: str, b: str) -> None:
        xy_a, xy_b = self._where(a), self._where(b)
        if xy_a is None or xy_b is None:
            return
        self._col(f"local/comms/{_part(a)}-{_part(b)}", rr.LineStrips2D).row(t, wall, strips=[(tuple(xy_a), tuple(xy_b))])

    def _on_link(self, r: dict, t: float, wall) -> None:
        a, b, up = str(r["a"]), str(r["b"]), bool(r["up"])
        was = self._links.get((a, b))
        self._links[(a, b)] = up
        if up:
            self._draw_link(t, wall, a, b)
        else:
            self._col(f"local/comms/{_part(a)}-{_part(b)}", rr.LineStrips2D).row(t, wall, strips=[])
        if was != up:
            d = r.get("distance_m")
            self._log(t, wall, None, "INFO" if up else "WARN",
                      f"link {a}-{b} {'up' if up else 'down'}" + (f" at {d:.0f} m" if d is not None else ""))

    def _on_phase(self, r: dict, t: float, wall) -> None:
        self._phase[r["robot"]] = str(r["phase"])
        self._phase_at[r["robot"]] = t

    def _on_plan(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        p = _part(name)
        nxt = [float(v) for v in r["next_xy_m"]]
        here = self._est.get(name) or self._homes.get(name)
        if here is not None:
            self._col(f"local/robots/{p}/plan", rr.LineStrips2D).row(t, wall, strips=[np.array([here, nxt])])
        why = str(r.get("why", ""))
        self._col(f"local/robots/{p}/plan/next", rr.Points2D).row(t, wall, positions=[nxt], labels=[why])
        self._log(t, wall, name, "INFO", f"{name}: next ({nxt[0]:.0f}, {nxt[1]:.0f}) m: {why}")

    def _on_path(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        pts = np.asarray(r.get("points_xy_m") or [], dtype=float).reshape(-1, 2)
        kind = str(r.get("name", "path"))
        path = f"local/paths/{_part(name)}/{_part(kind)}"
        if path not in self._cols:  # search lanes dim, local-search paths orange, routes in the robot's colour
            color = _PATH_COLORS.get(kind, self._robot_color.get(name, _GREY))
            self._style(path, rr.LineStrips2D.from_fields(colors=[color], radii=[rr.Radius.ui_points(1.0 if kind == "route" else 0.75)]))
        self._col(path, rr.LineStrips2D).row(t, wall, strips=[pts] if len(pts) else [])

    def _on_circle(self, r: dict, t: float, wall) -> None:
        name = r["robot"]
        tag = r.get("tag")
        path = f"local/circles/{_part(name)}/{_part(tag)}/{_part(r.get('name', 'circle'))}"
        self._col(path, rr.LineStrips2D).row(t, wall, strips=[_circle(r["center_xy_m"], float(r["radius_m"]))],
                                             colors=[self._tag_color.get(tag, _GREY)])

    def _on_log(self, r: dict, t: float, wall) -> None:
        level = _LEVELS.get(str(r.get("level", "info")).lower(), "INFO")
        self._log(t, wall, r.get("robot"), level, str(r.get("text", "")))

    def _on_run_end(self, r: dict, t: float, wall) -> None:
        summary = r.get("summary") or {}
        try:
            from .summary import format_summary

            text = format_summary(summary)
            if "sim_time_s" in summary and text.splitlines()[1:2] and text.splitlines()[1].startswith("simulated"):  # wall time of a simulation is no part of the run's picture
                lines = text.splitlines()
                lines[1] = f"simulated {summary['sim_time_s'] / 3600:.2f} h, {summary.get('events', 0):,} events"
                text = "\n".join(lines)
        except Exception:  # a partial summary (hardware, crash): show it raw
            import json

            text = json.dumps(summary, indent=2, default=str)
        self._static("summary", rr.TextDocument(text, media_type=rr.MediaType.TEXT))
        for name, robot in (summary.get("robots") or {}).items():  # the final state of charge
            if isinstance(robot, dict) and robot.get("battery_soc_end") is not None:
                self._scalar(f"plots/battery/soc/{_part(name)}").add(t, wall, float(robot["battery_soc_end"]))
        self._log(t, wall, None, "INFO", "run end")


def _same(a, b) -> bool:
    if a is None or b is None:
        return False
    d = (float(a) - float(b) + math.pi) % (2 * math.pi) - math.pi
    return abs(d) < 1e-9

"""The Rerun recording of a run: a telemetry sink that hands records to the drawers.

``RerunRecorder`` keeps the records it is given in a list (cheap during the run) and
converts them in batches: at ``close()``, every ``max_pending`` records, and every
``flush_interval_s`` of wall time (1 s when streaming to a viewer). Each record goes to
the drawers that handle its kind (``on_<kind>``), each drawing one concern:

    rerun_robots     robots, their tracks and plans        local/robots/..., local/paths, local/circles
    rerun_radio      bearings, sweeps, detections, links   local/bearings, sweep/..., local/comms
    rerun_estimates  tags' truth and estimates             local/tags/...
    rerun_plots      battery, RSSI, uncertainty, messages  plots/...
    rerun_log        texts and the summary                 log/..., summary
    rerun_map        the lake and the geographic map       local/lake, local/base, map/...

Paths and timelines are in ``rerun_names`` (shared with ``blueprint``), colours in
``rerun_colors``, batching in ``rerun_canvas``. The run's own ``RecordingStream`` opens
at ``run_start``: application ``twin``, recording id derived from the scenario name and
seed (``recording_id_for``), so parallel runs never mix. Timelines: ``sim_time`` on every
row, ``wall_time`` too when the records carry ``wall_time`` (hardware).
"""

from __future__ import annotations

import sys
import threading
import time
import uuid
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from . import rerun_colors as colors
from .rerun_canvas import Canvas, Scene
from .rerun_estimates import Estimates
from .rerun_gather import Gather
from .rerun_log import Log
from .rerun_map import Map
from .rerun_names import APPLICATION_ID, SIM_TIME
from .rerun_plots import Plots
from .rerun_radio import Radio
from .rerun_robots import Robots

_NS = uuid.UUID("5b1d2a7e-0c4f-4e59-9a43-7f6c1e0d9b21")  # namespace of twin recording ids


def recording_id_for(scenario: str, seed: Any, variant: str = "") -> str:
    """Deterministic recording id of a run: same scenario name, seed and variant, same id."""
    return str(uuid.uuid5(_NS, f"{scenario}\x00{seed}\x00{variant}"))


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
        self.spawn_port = spawn_port
        self.flush_timeout_s = flush_timeout_s
        self.closed = False
        self._opened = False
        self._pending: list[dict[str, Any]] = []
        self._last_flush = time.monotonic()
        self.scene = Scene()
        self.canvas = Canvas(self.scene)
        self.drawers = [Robots(self.canvas, track_step_m), Radio(self.canvas, ray_length_m), Estimates(self.canvas),
                        Plots(self.canvas), Log(self.canvas), Map(self.canvas, track_step_m), Gather(self.canvas)]
        self._handlers: dict[str, list] = {}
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
        """Hand the pending records to the drawers and send what they drew."""
        pending, self._pending = self._pending, []
        self._last_flush = time.monotonic()
        scene = self.scene
        for rec in pending:
            kind = rec["kind"]
            self.counts[kind] += 1
            if not self._opened:
                self._open(rec if kind == "run_start" else {"scenario": "unknown", "seed": None})
            t = float(rec["t_s"])
            if t > scene.last_t:
                scene.last_t = t
            wall = rec.get("wall_time")
            if wall is not None:
                scene.last_wall = wall
            if kind == "run_start":
                self._start_scene(rec)
            elif kind == "pose":
                scene.est[rec["robot"]] = (float(rec["est_xy_m"][0]), float(rec["est_xy_m"][1]))
            for handler in self._handlers_for(kind):
                handler(rec, t, wall)
        if self._opened:
            self.canvas.send()

    def _handlers_for(self, kind: str) -> list:
        handlers = self._handlers.get(kind)
        if handlers is None:
            handlers = self._handlers[kind] = [getattr(d, "on_" + kind) for d in self.drawers if hasattr(d, "on_" + kind)]
        return handlers

    def _start_scene(self, r: dict) -> None:
        scene = self.scene
        ll = r.get("origin_lat_lon")
        scene.origin = (float(ll[0]), float(ll[1])) if ll else None
        scene.precision_m = r.get("precision_m")
        scene.base = [float(v) for v in r["base_xy_m"]] if r.get("base_xy_m") is not None else None
        for i, tag in enumerate(r.get("tags", [])):
            scene.tag_color[tag["name"]] = colors.tag_color(i)
        for i, robot in enumerate(r.get("robots", [])):
            scene.robot_color[robot["name"]] = colors.robot_color(i)
            if robot.get("home_xy_m") is not None:
                scene.homes[robot["name"]] = [float(v) for v in robot["home_xy_m"]]

    def close(self) -> None:
        if self.closed:
            return
        self.flush()
        if self._opened:
            for drawer in self.drawers:
                if hasattr(drawer, "close"):
                    drawer.close()
            self.canvas.send()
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
        self.canvas.recording = self.recording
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

"""Where the drawers put their rows: per-entity columns sent with ``send_columns``, and
the run state they share (``Scene``).

A drawer adds rows (``Canvas.col(path, archetype).row(t, wall, **components)``, or
``Canvas.scalar(path).add(t, wall, value)``); ``Canvas.send`` sends every entity's rows
in one ``send_columns`` call, so a 6-hour deployment costs seconds. A style (colours,
radii, series name) registered with ``Canvas.style`` is logged static once the entity
gets its first row, so entities without data stay out of the recording.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa
import rerun as rr

from .rerun_names import SIM_TIME, WALL_TIME

_XY = {"positions", "vectors", "origins"}
_STRIPS = {"strips", "line_strings"}
_STRIP_TYPE = rr.components.LineStrip2DBatch._ARROW_DATATYPE
_GEO_STRIP_TYPE = rr.components.GeoLineStringBatch._ARROW_DATATYPE


@dataclass
class Scene:
    """What the drawers know of the run so far (set at ``run_start``, updated per record)."""

    origin: tuple[float, float] | None = None  # lat, lon of local (0, 0); None: no map
    robot_color: dict = field(default_factory=dict)
    tag_color: dict = field(default_factory=dict)
    homes: dict = field(default_factory=dict)
    base: list | None = None
    precision_m: float | None = None
    est: dict = field(default_factory=dict)  # robot -> last estimated (x, y) m
    last_t: float = 0.0
    last_wall: float | None = None

    def where(self, name: str):
        """Estimated position of a robot (else its home), or the base; None if unknown."""
        if name in self.est:
            return self.est[name]
        if name in self.homes:
            return self.homes[name]
        return self.base if name == "base" else None


class Columns:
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
            for lens in self.lens.values():
                if len(lens) == n:
                    lens.append(0)

    def __len__(self) -> int:
        return len(self.t)


class Series:
    """One scalar time series."""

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


class Canvas:
    """The rows of every entity between two sends, on one ``RecordingStream``."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.recording: rr.RecordingStream | None = None
        self._cols: dict[str, Columns] = {}
        self._series: dict[str, Series] = {}
        self._styles: dict[str, object] = {}

    def static(self, path: str, archetype) -> None:
        self.recording.log(path, archetype, static=True)

    def style(self, path: str, archetype) -> None:
        """A static style, logged when the entity gets its first row."""
        self._styles[path] = archetype

    def has(self, path: str) -> bool:
        return path in self._cols or path in self._series

    def col(self, path: str, archetype) -> Columns:
        c = self._cols.get(path)
        if c is None:
            c = self._cols[path] = Columns(archetype)
            self._styled(path)
        return c

    def scalar(self, path: str) -> Series:
        c = self._series.get(path)
        if c is None:
            c = self._series[path] = Series()
            self._styled(path)
        return c

    def _styled(self, path: str) -> None:
        style = self._styles.pop(path, None)
        if style is not None:
            self.static(path, style)

    # -- sending ---------------------------------------------------------------------
    def send(self) -> None:
        send = self.recording.send_columns
        for path, c in self._series.items():
            if len(c):
                send(path, indexes=self._indexes(c.t, c.wall),
                     columns=rr.Scalars.columns(scalars=np.asarray(c.v, dtype=np.float64)))
                c.t, c.wall, c.v = [], [], []
        for path, c in self._cols.items():
            if not len(c):
                continue
            geo = c.archetype in (rr.GeoPoints, rr.GeoLineStrings)
            columns = []
            for name, values in c.data.items():
                columns.extend(c.archetype.columns(**{name: self._convert(name, values, geo)}).partition(c.lens[name]))
            send(path, indexes=self._indexes(c.t, c.wall), columns=columns)
            c.t, c.wall = [], []
            c.data, c.lens = {}, {}

    @staticmethod
    def _indexes(t: list, wall: list) -> list:
        indexes = [rr.TimeColumn(SIM_TIME, duration=np.asarray(t, dtype=np.float64))]
        if wall and all(w is not None for w in wall):
            indexes.append(rr.TimeColumn(WALL_TIME, timestamp=np.asarray(wall, dtype=np.float64)))
        return indexes

    def _convert(self, name: str, values: list, geo: bool):
        if name in _XY:
            xy = np.asarray(values, dtype=np.float64).reshape(-1, 2)
            return self.latlon(xy) if geo else xy.astype(np.float32)
        if name in _STRIPS:
            return self._strips(values, geo)
        if name in ("scalars",):
            return np.asarray(values, dtype=np.float64)
        if name in ("radii",):
            return np.asarray(values, dtype=np.float32)
        return values

    def _strips(self, values: list, geo: bool) -> pa.Array:
        """Line strips as one Arrow list array (no per-strip Python conversion)."""
        if not values:
            sizes, pts = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
        else:
            try:  # all strips of one length (segments, ellipses): one array
                pts = np.asarray(values, dtype=np.float64)
                sizes = np.full(len(values), pts.shape[1] if pts.ndim == 3 else 0, dtype=np.int64)
                pts = pts.reshape(-1, 2)
            except ValueError:
                sizes = np.fromiter(map(len, values), dtype=np.int64, count=len(values))
                pts = np.concatenate([np.asarray(v, dtype=np.float64).reshape(-1, 2) for v in values])
        if geo:
            pts, arrow_type, dtype = self.latlon(pts), _GEO_STRIP_TYPE, np.float64
        else:
            arrow_type, dtype = _STRIP_TYPE, np.float32
        offsets = np.zeros(len(sizes) + 1, dtype=np.int32)
        np.cumsum(sizes, out=offsets[1:])
        inner = pa.FixedSizeListArray.from_arrays(pa.array(pts.astype(dtype).ravel()), type=arrow_type.value_type)
        return pa.ListArray.from_arrays(pa.array(offsets), inner, type=arrow_type)

    def latlon(self, xy: np.ndarray) -> np.ndarray:
        from twin.scenario.geo import enu_to_latlon

        return enu_to_latlon(xy, self.scene.origin) if len(xy) else xy


def ui(points: float):
    """A radius in UI points (stays the same size on screen when zooming)."""
    return rr.Radius.ui_points(points)


def same_angle(a, b) -> bool:
    if a is None or b is None:
        return False
    d = (float(a) - float(b) + math.pi) % (2 * math.pi) - math.pi
    return abs(d) < 1e-9


class Track:
    """A moving thing's track in steps of at least ``step_m``: ``step(xy)`` returns the
    segment (x0, y0, x1, y1) from the last kept point, or None while it moved less."""

    __slots__ = ("step_m", "last")

    def __init__(self, step_m: float) -> None:
        self.step_m = step_m
        self.last: tuple[float, float] | None = None

    def step(self, xy) -> tuple | None:
        last = self.last
        if last is not None and math.dist(last, xy) < self.step_m:
            return None
        self.last = (float(xy[0]), float(xy[1]))
        return None if last is None else (*last, *self.last)

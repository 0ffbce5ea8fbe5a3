"""Load a scenario file: YAML -> overrides -> typed dataclasses -> geometric checks.

Every problem raises ``ScenarioError`` whose text is one line ``FILE:LINE: path: what``.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path as FsPath
from typing import Any

from shapely.errors import GEOSException
from shapely.geometry import Point as ShapelyPoint
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from .build import Builder, split_path
from .errors import ScenarioError, one_line
from .geo import latlon_to_enu
from .models import check_models
from .schema import RobotConfig, Scenario
from .yamltree import Path, format_path, line_of, load_located, load_value, read_yaml_file

MAX_COORD_M = 1e7  # local metres from the origin (10,000 km: any lake, any UTM-like offset)
MAX_VERTICES = 500  # outline and islands together: routing precomputes visibility between reflex vertices (seconds at 500)

_ROBOT_FIELDS = {f.name for f in dataclasses.fields(RobotConfig)}
_TOP_FIELDS = {f.name for f in dataclasses.fields(Scenario) if f.init}


def parse_override(text: str, file: str = "<override>") -> tuple[str, Any]:
    """``'robots[0].speed_mps=1.5'`` -> (path, value); the value is read as YAML, under the
    limits of a scenario file (``ScenarioError`` naming ``--set`` and the path)."""
    if "=" not in text:
        raise ScenarioError(file, "--set", "", f"{text[:60]!r} is not PATH=VALUE")
    path, raw = text.split("=", 1)
    path = path.strip()
    _override_parts(path, file)
    return path, load_value(raw, file, path)


def _override_parts(path: str, file: str) -> list[object]:
    try:
        parts = split_path(path)
    except ValueError as exc:
        raise ScenarioError(file, "--set", path, f"not a field path: {exc}") from None
    if not parts:
        raise ScenarioError(file, "--set", path, "empty override path")
    return parts


def apply_override(tree: dict[str, Any], path: str, value: Any, file: str = "<override>") -> None:
    """Set ``path`` (``a.b[2].c``) in the plain tree, creating mappings as needed.

    A path starting with a robot field (``battery.capacity_wh``) applies to every robot.
    """
    parts = _override_parts(path, file)
    if isinstance(parts[0], str) and parts[0] not in _TOP_FIELDS and parts[0] in _ROBOT_FIELDS:
        robots = tree.get("robots")
        if not isinstance(robots, list) or not robots:
            raise ScenarioError(file, "--set", path, "no robots to apply it to")
        for i in range(len(robots)):
            apply_override(tree, format_path(("robots", i, *parts)), copy.deepcopy(value), file)
        return
    node: Any = tree
    for i, part in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node):
                raise ScenarioError(file, "--set", path, f"no item [{part}] at {format_path(tuple(parts[:i]))}")
            node = node[part]
        else:
            if not isinstance(node, dict):
                raise ScenarioError(file, "--set", path, f"{format_path(tuple(parts[:i]))} is not a mapping")
            if part not in node or node[part] is None:
                if isinstance(nxt, int):
                    raise ScenarioError(file, "--set", path, f"no list at {format_path(tuple(parts[: i + 1]))}")
                node[part] = {}
            node = node[part]
    last = parts[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or not -len(node) <= last < len(node):
            raise ScenarioError(file, "--set", path, f"no item [{last}]")
        node[last] = value
    else:
        if not isinstance(node, dict):
            raise ScenarioError(file, "--set", path, "parent is not a mapping")
        node[last] = value


def load_scenario(
    path: str | FsPath,
    overrides: dict[str, Any] | list[tuple[str, Any]] | None = None,
    seed: int | None = None,
) -> Scenario:
    """Read, override, type-check and geometry-check a scenario file."""
    return load_scenario_text(read_yaml_file(path), str(path), overrides, seed)


def load_scenario_text(
    text: str,
    file: str = "<string>",
    overrides: dict[str, Any] | list[tuple[str, Any]] | None = None,
    seed: int | None = None,
) -> Scenario:
    tree, lines = load_located(text, file)
    if not isinstance(tree, dict):
        raise ScenarioError(file, line_of(lines, ()), "", "a scenario file must be a mapping of sections")
    items = overrides.items() if isinstance(overrides, dict) else (overrides or [])
    for opath, value in items:
        apply_override(tree, opath, value, file)
    if seed is not None:
        tree["seed"] = seed
    builder = Builder(file, lines)
    scenario: Scenario = builder.build_dataclass(Scenario, tree, ())
    scenario.source = file
    _resolve_geometry(scenario, builder)
    try:
        _check_consistency(scenario, builder)
    except GEOSException as exc:  # a last resort: coordinates are bounded, so this should not happen
        raise builder.error(("lake",), f"the geometry cannot be computed ({one_line(exc, 120)})") from None
    return scenario


def _origin(scenario: Scenario) -> tuple[float, float] | None:
    lake = scenario.lake
    if lake.origin is not None:
        return (lake.origin.lat_deg, lake.origin.lon_deg)
    if lake.outline_latlon:
        return tuple(lake.outline_latlon[0])  # type: ignore[return-value]
    return None


def _to_local(points, origin) -> list[tuple[float, float]]:
    return [tuple(map(float, p)) for p in latlon_to_enu(points, origin)]


def _resolve_geometry(s: Scenario, b: Builder) -> None:
    """Convert every lat/lon to local ENU metres, so the rest of the twin sees metres only."""
    lake = s.lake
    latlons: list[tuple[Path, list]] = []
    if lake.outline_latlon is not None:
        latlons.append((("lake", "outline_latlon"), lake.outline_latlon))
    latlons += [(("lake", "islands_latlon", i), isl) for i, isl in enumerate(lake.islands_latlon)]
    latlons += [(("tags", i, "position_latlon"), [t.position_latlon]) for i, t in enumerate(s.tags)
                if t.position_latlon is not None]
    latlons += [(("robots", i, "start", "latlon"), [r.start.latlon]) for i, r in enumerate(s.robots)
                if r.start.latlon is not None]
    for path, pts in latlons:
        for j, (lat, lon) in enumerate(pts):
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                where = path + (j,) if len(pts) > 1 or path[-1] == "outline_latlon" else path
                raise b.error(where, f"[{lat:g}, {lon:g}] is not a [lat, lon] in degrees")
    origin = _origin(s)

    def need_origin(path: Path) -> tuple[float, float]:
        if origin is None:
            raise b.error(path, "lat/lon given but the lake has no origin (lake.origin or lake.outline_latlon)")
        return origin

    if lake.outline_latlon is not None:
        lake.outline = _to_local(lake.outline_latlon, need_origin(("lake", "outline_latlon")))
    for i, isl in enumerate(lake.islands_latlon):
        lake.islands.append(_to_local(isl, need_origin(("lake", "islands_latlon", i))))
    if lake.origin is None and origin is not None:
        from .schema import Origin

        lake.origin = Origin(*origin)
    for i, tag in enumerate(s.tags):
        if tag.position_latlon is not None:
            tag.position = _to_local([tag.position_latlon], need_origin(("tags", i, "position_latlon")))[0]
        if tag.name is None:
            tag.name = f"tag{i + 1:02d}"
    for i, robot in enumerate(s.robots):
        if robot.start.latlon is not None:
            x, y = _to_local([robot.start.latlon], need_origin(("robots", i, "start", "latlon")))[0]
            robot.start.x_m, robot.start.y_m = x, y


def lake_polygon(s: Scenario) -> Polygon:
    """The water: the outline with the islands as holes (local metres)."""
    return Polygon(s.lake.outline, holes=s.lake.islands)


def _check_extent(s: Scenario, b: Builder) -> None:
    """Every position within ``MAX_COORD_M`` of the origin, at most ``MAX_VERTICES`` vertices."""
    lake = s.lake
    geo = lake.outline_latlon is not None
    outline_key = ("lake", "outline_latlon" if geo else "outline")
    groups: list[tuple[Path, list]] = [(outline_key, lake.outline)]
    for i, isl in enumerate(lake.islands):
        groups.append((("lake", "islands_latlon" if lake.islands_latlon else "islands", i), isl))
    n = sum(len(pts) for _, pts in groups)
    if n > MAX_VERTICES:
        raise b.error(outline_key, f"{n:,} vertices in the outline and islands (limit {MAX_VERTICES:,}: simplify the shore)")
    for i, t in enumerate(s.tags):
        groups.append((("tags", i, "position" if t.position_latlon is None else "position_latlon"), [t.position]))
    for i, r in enumerate(s.robots):
        groups.append((("robots", i, "start"), [(r.start.x_m, r.start.y_m)]))
    if s.comms.base is not None:
        groups.append((("comms", "base"), [s.comms.base]))
    for path, pts in groups:
        for j, (x, y) in enumerate(pts):
            if not (abs(x) <= MAX_COORD_M and abs(y) <= MAX_COORD_M):
                where = path + (j,) if len(pts) > 1 else path
                raise b.error(where, f"({x:.4g}, {y:.4g}) m is more than {MAX_COORD_M:g} m from the origin")


def _check_consistency(s: Scenario, b: Builder) -> None:
    _check_extent(s, b)
    lake = s.lake
    key = "outline" if lake.outline_latlon is None else "outline_latlon"
    if len(lake.outline) < 3:
        raise b.error(("lake", key), "an outline needs at least 3 vertices")
    outline = Polygon(lake.outline)
    if not outline.is_valid:
        raise b.error(("lake", key), f"outline is not a simple polygon ({explain_validity(outline)})")
    for i, isl in enumerate(lake.islands):
        ikey = ("lake", "islands", i) if not lake.islands_latlon else ("lake", "islands_latlon", i)
        if len(isl) < 3:
            raise b.error(ikey, "an island needs at least 3 vertices")
        ip = Polygon(isl)
        if not ip.is_valid:
            raise b.error(ikey, f"island is not a simple polygon ({explain_validity(ip)})")
        if not outline.contains(ip):
            raise b.error(ikey, "island is not inside the lake outline")
    water = lake_polygon(s)
    if not water.is_valid:
        raise b.error(("lake", "islands"), f"islands overlap ({explain_validity(water)})")
    from twin.physics.navigation import CLEARANCE_M, navigable_water

    if not navigable_water(water, CLEARANCE_M):
        raise b.error(("lake", key), f"no water is {CLEARANCE_M:g} m from the shore (the vehicles' clearance): "
                                     "the lake is too narrow to navigate")

    seen_freq: dict[float, int] = {}
    seen_tag_names: set[str] = set()
    for i, tag in enumerate(s.tags):
        fkey = round(tag.frequency_mhz, 6)
        if fkey in seen_freq:
            raise b.error(("tags", i, "frequency_mhz"), f"duplicate frequency {tag.frequency_mhz:g} MHz (also tags[{seen_freq[fkey]}])")
        seen_freq[fkey] = i
        if tag.name in seen_tag_names:
            raise b.error(("tags", i, "name"), f"duplicate tag name {tag.name!r}")
        seen_tag_names.add(tag.name)
        pkey = ("tags", i, "position" if tag.position_latlon is None else "position_latlon")
        if not water.contains(ShapelyPoint(tag.position)):
            raise b.error(pkey, f"tag at ({tag.position[0]:.1f}, {tag.position[1]:.1f}) m is not in the lake's water")
        for j, site in enumerate(tag.motion.sites):
            if not water.contains(ShapelyPoint(site)):
                raise b.error(("tags", i, "motion", "sites", j),
                              f"site ({site[0]:.1f}, {site[1]:.1f}) m is not in the lake's water")

    names: set[str] = set()
    for i, robot in enumerate(s.robots):
        if robot.name in names:
            raise b.error(("robots", i, "name"), f"duplicate robot name {robot.name!r}")
        names.add(robot.name)
        skey = ("robots", i, "start")
        if not water.contains(ShapelyPoint(robot.start.x_m, robot.start.y_m)):
            raise b.error(skey, f"robot starts at ({robot.start.x_m:.1f}, {robot.start.y_m:.1f}) m, outside the lake's water")

    if s.comms.base is not None and not outline.buffer(50.0).contains(ShapelyPoint(s.comms.base)):
        raise b.error(("comms", "base"), "base station is more than 50 m from the lake")
    for i, link in enumerate(s.comms.links):
        for end in ("a", "b"):
            name = getattr(link, end)
            if name != "base" and name not in names:
                raise b.error(("comms", "links", i, end), f"no robot named {name!r} (nor 'base')")

    check_models(s, b)

    from twin.missions.registry import check_mission  # controllers own their parameters

    check_mission(s, b)

"""What the Rerun recording and its layout share: timelines, the application id and the
entity paths. The drawers (``rerun_robots``, ``rerun_radio``, ``rerun_estimates``,
``rerun_plots``, ``rerun_log``, ``rerun_map``) write these paths and ``blueprint`` shows
them; neither side imports the other.

Coordinates under ``local/`` and ``sweep/`` are true values: local ENU metres (x east,
y north) and (servo deg, RSSI dBm). North-up and plot-like axes are the views' setup
(``blueprint``), never a transform of the data, so hover shows what was recorded.
"""

from __future__ import annotations

from collections.abc import Iterable

import rerun as rr

SIM_TIME = "sim_time"  # duration timeline, seconds of a record's t_s
WALL_TIME = "wall_time"  # timestamp timeline, only when records carry wall_time (hardware)
APPLICATION_ID = "twin"
MAX_LABEL = 24  # characters of a label drawn in a view; longer texts go to the log

LOCAL, MAP, SWEEP, PLOTS, LOG, SUMMARY = "local", "map", "sweep", "plots", "log", "summary"


def part(name) -> str:
    """One escaped path part from a robot, tag or link name."""
    return rr.escape_entity_path_part(str(name))


def robot(name, what: str = "") -> str:
    return f"{LOCAL}/robots/{part(name)}" + (f"/{what}" if what else "")


def tag(name, what: str = "truth") -> str:
    return f"{LOCAL}/tags/{part(name)}/{what}"


def bearings(name) -> str:
    return f"{LOCAL}/bearings/{part(name)}"


def detections(name) -> str:
    return f"{LOCAL}/detections/{part(name)}"


def sweep(name, what: str) -> str:
    """``samples``, ``fit``, ``peak`` or ``candidates`` of a robot's last sweep."""
    return f"{SWEEP}/{part(name)}/{what}"


def map_robot(name, what: str = "") -> str:
    return f"{MAP}/robots/{part(name)}" + (f"/{what}" if what else "")


def map_tag(name, what: str = "truth") -> str:
    return f"{MAP}/tags/{part(name)}/{what}"


def log(robot_name=None) -> str:
    return f"{LOG}/{part(robot_name) if robot_name else 'run'}"


def history_entities(robots: Iterable, tags: Iterable = ()) -> list[str]:
    """Entities whose whole history up to the time cursor is the picture (tracks,
    measurement locations, bearing rays, detections); the rest shows its latest value."""
    out = []
    for r in robots:
        out += [robot(r, "track/true"), robot(r, "track/estimated"), robot(r, "measurements"), bearings(r),
                detections(r), map_robot(r, "track")]
    out += [tag(t, "truth/track") for t in tags]
    return out


def label(text) -> str:
    """A label for a view: at most ``MAX_LABEL`` characters (cut with an ellipsis)."""
    text = str(text)
    return text if len(text) <= MAX_LABEL else text[: MAX_LABEL - 1] + "\u2026"

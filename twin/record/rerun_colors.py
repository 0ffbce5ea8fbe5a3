"""Colours by meaning in the Rerun recording (the legend is in the README).

One colour per meaning: a robot's own colour never doubles as an error or a failure.
Tags take identity colours from ``TAGS`` (cycled); robots from ``ROBOTS``.
"""

from __future__ import annotations

RGB = tuple[int, int, int]

LAKE: RGB = (70, 130, 200)  # shore outline
ISLAND: RGB = (90, 160, 60)
BASE: RGB = (235, 235, 235)  # base station and robot homes (white)
TRUTH: RGB = (190, 190, 190)  # a robot's true position and track (simulation)
GPS_ERROR: RGB = (255, 0, 255)  # magenta: true -> GPS-estimated position
FAILED: RGB = (255, 40, 40)  # red: a bearing attempt that gave no bearing
OTHER_RAY: RGB = (130, 130, 130)  # the candidate bearing (z or z+pi) not used
LANES: RGB = (95, 95, 95)  # the coverage lanes
LOCAL_SEARCH: RGB = (255, 150, 30)  # orange: the local-search path
GATHER_REGION: RGB = (60, 200, 200)  # GatherData: the regions (teal), covering discs, locations, tour
GATHER_DISC: RGB = (60, 110, 110)
GATHER_LOCATION: RGB = (80, 220, 80)  # green squares of Figure 9.10
GATHER_TOUR: RGB = (240, 220, 60)  # the yellow tour of Figures 9.2 and 9.10
LINK: RGB = (120, 230, 160)  # a comm link while up
TARGET: RGB = (255, 255, 255)  # the precision target in the uncertainty plot
DELIVERED: RGB = (44, 160, 44)
LOST: RGB = (214, 39, 40)

ROBOTS: list[RGB] = [(255, 220, 0), (0, 230, 230), (255, 120, 210)]  # yellow, cyan, pink
TAGS: list[RGB] = [  # tab20 without its reds, oranges, greys and olives (too near a robot's yellow)
    (31, 119, 180), (44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194), (23, 190, 207),
    (174, 199, 232), (152, 223, 138), (197, 176, 213), (196, 156, 148), (247, 182, 210), (158, 218, 229),
    (110, 64, 170), (0, 150, 136),
]


def robot_color(index: int) -> RGB:
    return ROBOTS[index % len(ROBOTS)]


def tag_color(index: int) -> RGB:
    return TAGS[index % len(TAGS)]

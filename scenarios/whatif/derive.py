"""Derive the what-if scenarios from ``scenarios/default.yaml``: each is the default with
one change, and a header stating its question and the sweep that answers it.

    python scenarios/whatif/derive.py          # rewrite the what-if files
    python scenarios/whatif/derive.py --check  # exit 1 if any is out of date

``tests/test_sweep_whatif.py`` fails when the default moved and the files were not
re-derived.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT = HERE.parent / "default.yaml"

BOAT = "    start: {x_m: 40, y_m: 40, heading_deg: 30}\n    speed_mps: 1.0\n    battery: {capacity_wh: 500}\n"
LINK = "    - {a: boat1, b: base, kind: wifi}\n"

# file: (name, description, question, what differs, text edits (old, new), how to ask)
WHATIFS = {
    "battery_300wh.yaml": (
        "phalen-battery-300wh", "The default deployment with a 300 Wh pack instead of 500 Wh.",
        "with a 300 Wh pack instead of 500 Wh, how many of the 15 carp are localized in a day, "
        "and how often does the boat fail to come home?",
        "battery.capacity_wh 300 (the default deployment's boat has 500)",
        [(BOAT, BOAT.replace("capacity_wh: 500", "capacity_wh: 300"))],
        ["twin sweep scenarios/default.yaml scenarios/whatif/battery_300wh.yaml --runs 100 --out out/battery",
         "or over a range of packs:",
         "twin sweep scenarios/default.yaml --set battery.capacity_wh=200:600:50 --runs 100 --out out/battery-grid"]),
    "speed_1_5.yaml": (
        "phalen-speed-1.5", "The default deployment at 1.5 m/s instead of 1 m/s.",
        "at 1.5 m/s instead of 1 m/s, are more carp localized before the battery runs low, "
        "or does the faster (hungrier) boat come home less often?",
        "robots[0].speed_mps 1.5",
        [(BOAT, BOAT.replace("speed_mps: 1.0", "speed_mps: 1.5"))],
        ["twin sweep scenarios/default.yaml scenarios/whatif/speed_1_5.yaml --runs 100 --out out/speed",
         "or as a grid with the pack size (a heat map):",
         "twin sweep scenarios/default.yaml --set 'robots[0].speed_mps=0.8,1.0,1.5' "
         "--set battery.capacity_wh=300:600:100 --runs 100 --out out/speed-grid"]),
    "two_boats.yaml": (
        "phalen-two-boats",
        "The default deployment with two boats, boat1 from the south-west and boat2 from the east shore.",
        "with two boats instead of one, how many more carp are localized in a day, and how much sooner?",
        "a second boat, boat2, starting on the east shore with its own wifi link to the base and a zigbee link to "
        "boat1 (thesis ch 2: up to 1 km) over which the two share the work",
        [(BOAT, BOAT + "  - name: boat2\n    kind: boat\n    start: {x_m: 1150, y_m: 330, heading_deg: 180}\n"
                       "    speed_mps: 1.0\n    battery: {capacity_wh: 500}\n"),
         (LINK, LINK + "    - {a: boat2, b: base, kind: wifi}\n    - {a: boat1, b: boat2, kind: zigbee}\n")],
        ["twin sweep scenarios/default.yaml scenarios/whatif/two_boats.yaml --runs 100 --out out/boats"]),
    "quick_bearings.yaml": (
        "phalen-quick-bearings",
        "The default deployment with quick bearings (30 degree steps, 2 s dwell), about 35 s each instead of 90 s.",
        "if a bearing took about 35 s instead of 90 s (30 degree servo steps and a 2 s dwell: 12 angles of 2-3 pulses "
        "instead of 24 of 3-4), does the time saved localize more carp, or do the noisier bearings cost more than they save?",
        "servo.step_deg 30 and receiver.dwell_s 2.0 on the boat",
        [(BOAT, BOAT + "    servo: {step_deg: 30}\n    receiver: {dwell_s: 2.0}\n")],
        ["twin sweep scenarios/default.yaml scenarios/whatif/quick_bearings.yaml --runs 100 --out out/bearings",
         "or over the dwell:",
         "twin sweep scenarios/default.yaml --set receiver.dwell_s=1.5:4.0:0.5 --runs 100 --out out/dwell",
         "What the bearings themselves cost (twin calibrate, same stations):",
         "twin calibrate scenarios/default.yaml --trials 300 --mission-runs 0 --steps 15,30 --dwells 1.5,2,3,4",
         "gives sigma 16.1 deg and 28 % refused here against 15.8 deg and 25 % at the default. Caution: the twin's",
         "bearing error is mostly the site's multipath (about 14 deg, a bias per spot that no dwell averages); the",
         "pulse noise part does grow with fewer pulses (7 to 9 deg) but hides under it. How the thesis' 15 deg",
         "splits between the two is an assumption, so this what-if may understate what quick bearings cost",
         "(README: bearing time against accuracy)."]),
    "winter_ice.yaml": (
        "phalen-winter-ice",
        "The default lake frozen (0.4 m ice, 0.1 m snow), searched by a rover instead of a boat.",
        "in winter, with a rover on 40 cm of ice under 10 cm of snow instead of a boat in summer, "
        "how many of the same 15 carp are localized in a day, and does the rover get home?",
        "lake.season winter (ice 0.4 m, snow 0.1 m) and the robot is a rover, rover1 (Husky, with the same 500 Wh pack)",
        [("  season: summer\n", "  season: winter\n  ice_thickness_m: 0.4\n  snow_thickness_m: 0.1\n"),
         ("  - name: boat1\n    kind: boat\n", "  - name: rover1\n    kind: rover\n"),
         (LINK, LINK.replace("boat1", "rover1"))],
        ["twin sweep scenarios/default.yaml scenarios/whatif/winter_ice.yaml --runs 100 --out out/season"]),
}


def derive(default_text: str) -> dict[str, str]:
    """The text of every what-if file, from the default scenario's text."""
    body = default_text[default_text.index("\nname: ") + 1 :]  # less the default's header comment
    lines = body.split("\n", 2)
    if not (lines[0].startswith("name: ") and lines[1].startswith("description: ")):
        raise ValueError("default.yaml must start (after its comment) with name: and description:")
    out = {}
    for fname, (name, desc, question, differs, edits, ask) in WHATIFS.items():
        text = f"name: {name}\ndescription: {desc}\n{lines[2]}"
        for old, new in edits:
            if old not in text:
                raise ValueError(f"{fname}: the default no longer contains {old.strip()!r}; update derive.py")
            text = text.replace(old, new, 1)
        head = [f"# What-if: {question}",
                f"# Derived from scenarios/default.yaml (same lake, 15 carp, seed) by "
                f"scenarios/whatif/derive.py; only this differs: {differs}.",
                "# Ask it with:"] + [f"#   {a}" if a.startswith("twin ") else f"# {a}" for a in ask]
        out[fname] = "\n".join(head) + "\n" + text
    return out


def main(argv: list[str]) -> int:
    derived = derive(DEFAULT.read_text())
    stale = [f for f, t in derived.items() if not (HERE / f).exists() or (HERE / f).read_text() != t]
    if "--check" in argv:
        for f in stale:
            print(f"{f} is out of date: python scenarios/whatif/derive.py")
        return 1 if stale else 0
    for f in stale:
        (HERE / f).write_text(derived[f])
        print(f"wrote scenarios/whatif/{f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

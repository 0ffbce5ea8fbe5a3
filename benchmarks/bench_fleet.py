"""Several robots sharing the work: tags localized, and robots home idle while lanes were unsearched.

Runs a multi-robot executive scenario over seeds (in-process, one after the other) and
prints one line per seed and the means: tags localized and detected, lanes searched of
the lake's, per robot the path, messages sent / delivered / dropped and the battery at
the end, and every robot that docked while a lane was still unsearched, with why it went
home ("search complete" there would be a robot idle at home with work left; the battery
reserve or the time limit is not, nor is every tag localized). A figure, not a pass/fail test::

    nice python benchmarks/bench_fleet.py [SCENARIO] [--seeds 12] [--set PATH=VALUE ...] [--json OUT.json]
        [--no-split] [--no-tag-grants]
        (default: scenarios/whatif/two_boats.yaml; e.g. --set 'comms.links[2].kind=low_power')

``--no-split``: owners never split the lane they are on for an asker (the executive
before that, for comparison: ``Teammate.split_point`` answers None). ``--no-tag-grants``:
owners never hand an asker the detected tags they hold queued (``Teammate.tag_split``
answers none). Each line also says when the last lane was done (``searched``) and the
last robot docked, and how many queued tags owners handed to askers (``handed``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

from twin import world
from twin.record.telemetry import ListSink, Telemetry
from twin.scenario import load_scenario
from twin.scenario.loader import parse_override


def run_seed(path: str, seed: int, sets: list[str]) -> dict:
    s = load_scenario(path, overrides=[("seed", seed)] + [parse_override(o) for o in sets])
    sink = ListSink()
    t0 = time.perf_counter()
    r = world.run(s, telemetry=Telemetry([sink]))
    lanes = [x for x in sink.records if x["kind"] == "lane"]
    total = lanes[0]["of"] if lanes else None
    docked = {}
    for name, rb in r["robots"].items():
        if rb["docked_s"] is None or total is None:
            continue
        done = len({x["lane"] for x in lanes if x["t_s"] <= rb["docked_s"]})
        why = [x["detail"] for x in sink.records if x["kind"] == "phase" and x["robot"] == name
               and x["phase"] == "return home"]
        docked[name] = {"docked_s": rb["docked_s"], "unsearched": total - done, "why": why[-1] if why else None}
    return {"seed": seed, "localized": r["tags_localized"], "detected": r["tags_detected"], "tags": len(r["tags"]),
            "lanes": total,
            "lanes_done": len({x["lane"] for x in lanes}), "sim_time_s": r["sim_time_s"], "docked": docked,
            "searched_s": max((x["t_s"] for x in lanes), default=None),
            "handed": sum(x["kind"] == "log" and ": hands " in x["text"] and " detected tag(s)" in x["text"]
                          and int(x["text"].split(": hands ", 1)[1].split()[1]) for x in sink.records),
            "robots": {k: {"distance_m": v["distance_m"], "messages": v["messages"], "soc_end": v["battery_soc_end"],
                           "home": v["returned_home"]} for k, v in r["robots"].items()},
            "robots_docked_s": {k: {"docked_s": v["docked_s"]} for k, v in r["robots"].items()},
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="scenarios/whatif/two_boats.yaml")
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--first", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--json")
    ap.add_argument("--no-split", action="store_true")
    ap.add_argument("--no-tag-grants", action="store_true")
    a = ap.parse_args()
    from twin.missions.teamwork import Teammate

    if a.no_split:
        Teammate.split_point = lambda self, *args, **kw: None
    if a.no_tag_grants:
        Teammate.tag_split = lambda self, *args, **kw: []
    rows = []
    for seed in range(a.first, a.first + a.seeds):
        row = run_seed(a.scenario, seed, a.sets)
        rows.append(row)
        robots = "  ".join(f"{k} {v['distance_m'] / 1000:.1f} km msgs {v['messages']['sent']}/"
                           f"{v['messages']['delivered']}/{v['messages']['dropped']} soc {100 * v['soc_end']:.0f}%"
                           for k, v in row["robots"].items())
        idle = [f"{k} ({v['unsearched']} unsearched: {v['why']})" for k, v in row["docked"].items() if v["unsearched"]]
        docks = [v["docked_s"] for v in row["robots_docked_s"].values()]
        last = "" if None in docks or not docks else f", last docked {max(docks) / 3600:.2f} h"
        searched = "" if row["searched_s"] is None else f" (last at {row['searched_s'] / 3600:.2f} h{last})"
        handed = f", {row['handed']} handed" if row["handed"] else ""
        print(f"seed {seed:3d}: {row['localized']:2d} localized{handed}, {row['detected']:2d} detected, lanes "
              f"{row['lanes_done']}/{row['lanes']}{searched}  {robots}" +
              (f"  docked with work left: {idle}" if idle else ""), flush=True)
    loc = [r["localized"] for r in rows]
    idle = [(r["seed"], k) for r in rows for k, v in r["docked"].items()
            if v["unsearched"] and v["why"] == "search complete" and r["localized"] < r["tags"]]
    srch = [r["searched_s"] for r in rows if r["searched_s"] is not None]
    docks = [max(v["docked_s"] for v in r["robots_docked_s"].values()) for r in rows
             if None not in [v["docked_s"] for v in r["robots_docked_s"].values()]]
    print(f"mean localized {statistics.mean(loc):.2f} (min {min(loc)}, max {max(loc)}) over {len(rows)} seeds; "
          f"last lane done at {statistics.mean(srch) / 3600 if srch else math.nan:.2f} h, "
          f"last robot docked at {statistics.mean(docks) / 3600 if docks else math.nan:.2f} h (means); "
          f"tags handed over {sum(r['handed'] for r in rows)} in {sum(bool(r['handed']) for r in rows)} seed(s); "
          f"robots home idle ('search complete') while lanes were unsearched: {idle or 'none'}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()

"""Which controllers a scenario may name, and the typed parameters each one takes.

A controller module defines a parameters dataclass and ``run(env, robots, ctx)``, a
generator (SimPy process) driving the robots through ``twin.devices`` only. The entry
here maps the scenario's ``mission.controller`` to ``(module, params class name)``;
modules load lazily so the scenario loader stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

CONTROLLERS: dict[str, tuple[str, str]] = {
    "scripted": ("twin.missions.scripted", "ScriptedParams"),
    "executive": ("twin.missions.executive", "ExecutiveParams"),
    "gather": ("twin.missions.gather", "GatherParams"),
    "multistep": ("twin.missions.multistep", "MultiStepParams"),
    "tracking": ("twin.missions.tracking", "TrackingParams"),
}


def controller_module(name: str):
    module, _ = CONTROLLERS[name]
    return importlib.import_module(module)


def params_class(name: str) -> type:
    module, cls = CONTROLLERS[name]
    return getattr(importlib.import_module(module), cls)


def check_mission(scenario: Any, builder: Any) -> None:
    """Type-check ``mission.params`` against the named controller's parameters."""
    mission = scenario.mission
    if mission.controller not in CONTROLLERS:
        known = ", ".join(sorted(CONTROLLERS))
        raise builder.error(("mission", "controller"), f"unknown controller {mission.controller!r} (known: {known})")
    cls = params_class(mission.controller)
    mission.settings = builder.build_dataclass(cls, mission.params, ("mission", "params"))
    check = getattr(mission.settings, "check_scenario", None)
    if check is not None:
        check(scenario, builder)

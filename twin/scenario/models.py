"""What validates runs: build every physics model a scenario asks for, as the world will.

The schema checks each field alone; a model may also refuse a combination (an antenna's
``front_back_db`` at or above its ``null_depth_db``, a link losing less at its range
than at half of it, a battery cut off at full charge). Each robot's vehicle limits,
battery, power, servo, antenna, receiver and GPS and each comms link are built here
from the scenario exactly as ``twin.world`` builds them (``twin.sim.kinds``), and a
model's ``ValueError`` becomes the one-line error of the section it came from.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from .yamltree import Path


def _try(builder: Any, path: Path, make: Callable[[], Any], hint: str = "") -> None:
    try:
        make()
    except (ValueError, ZeroDivisionError, OverflowError) as exc:
        raise builder.error(path, f"{exc}{hint}") from None


def check_models(scenario: Any, builder: Any) -> None:
    """Raise the ``ScenarioError`` of the first model the scenario's values would break."""
    from twin.sim import kinds

    rng = np.random.default_rng(0)
    for i, rc in enumerate(scenario.robots):
        at = ("robots", i)
        _try(builder, at, lambda: kinds.limits(rc))
        _try(builder, at + ("battery",), lambda: kinds.battery(rc))
        _try(builder, at + ("power",), lambda: kinds.power(rc))
        _try(builder, at + ("servo",), lambda: kinds.servo(rc))
        null = rc.antenna.null_depth_db
        _try(builder, at + ("antenna",), lambda: kinds.antenna(rc),
             "" if null is not None else " (null_depth_db defaults to 25 dB: set it deeper too)")
        _try(builder, at + ("receiver",), lambda: kinds.receiver(rc))
        _try(builder, at + ("gps",), lambda: kinds.gps_model(rc, rng))
    for i, lc in enumerate(scenario.comms.links):
        _try(builder, ("comms", "links", i), lambda: kinds.link(lc, rng), _link_hint(lc))


def _link_hint(lc: Any) -> str:
    from twin.physics.comms import PRESETS

    p = PRESETS[lc.kind]
    return (f" ({lc.kind} defaults: loss_at_half_range {p.loss_at_half_range:g}, "
            f"loss_at_range {p.loss_at_range:g}, base loss {p.base_loss:g})")

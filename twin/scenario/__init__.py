"""Scenario files: typed configuration, YAML loading, one-line errors with file and line."""

from .errors import FieldError, ScenarioError
from .loader import apply_override, lake_polygon, load_scenario, load_scenario_text, parse_override
from .schema import Scenario

__all__ = [
    "FieldError",
    "Scenario",
    "ScenarioError",
    "apply_override",
    "lake_polygon",
    "load_scenario",
    "load_scenario_text",
    "parse_override",
]

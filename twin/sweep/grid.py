"""Sweep axes from ``--set PATH=SPEC`` and the points they span (a grid or a sample).

A SPEC is one of:

- ``a:b:step``  numbers from a to b inclusive (``200:600:50``); integers if all three are;
- ``a:b``       a continuous range: sampled uniformly with ``--sample``, an error in a grid;
- ``v1,v2,...`` a list of YAML values (``0.8,1.0,1.5``, ``summer,winter``, ``[1,2],[3,4]``);
- ``v``         one YAML value: a fixed override applied to every point.

A point is a list of ``(path, value)`` overrides in axis order, exactly what
``load_scenario(..., overrides=...)`` and ``twin run --set`` take.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import numpy as np
import yaml

from twin.scenario.build import split_path
from twin.scenario.errors import ScenarioError
from twin.scenario.yamltree import MAX_INT, load_value

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^\s*({_NUM})\s*:\s*({_NUM})\s*(?::\s*({_NUM})\s*)?$")

Point = list[tuple[str, Any]]

MAX_POINTS = 1_000_000  # grid or sample points: beyond this a plan is refused outright (``twin sweep``
# asks for --yes well before, see ``twin.cli.sweep.CONFIRM_RUNS``)


class SpecError(ValueError):
    """A ``--set`` spec that cannot be read."""


@dataclass(frozen=True)
class Axis:
    """One swept (or fixed) scenario field."""

    path: str
    values: tuple[Any, ...] = ()  # discrete values (a grid step or a list)
    low: float | None = None  # a continuous range (sample mode only)
    high: float | None = None

    @property
    def continuous(self) -> bool:
        return self.low is not None

    @property
    def swept(self) -> bool:
        return self.continuous or len(self.values) > 1


def _number(text: str) -> int | float:
    value = yaml.safe_load(text)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        value = float(text)
    if abs(value) > MAX_INT or not math.isfinite(value):
        raise SpecError(f"{text[:30]} is too large (limit {MAX_INT:.3g})")
    return value


def _decimals(text: str) -> int:
    d = Decimal(text).as_tuple().exponent
    return max(0, -int(d))  # type: ignore[arg-type]


def _steps(a: str, b: str, step: str) -> tuple[Any, ...]:
    lo, hi, st = _number(a), _number(b), _number(step)
    if st == 0 or (hi - lo) * st < 0:
        raise SpecError(f"range {a}:{b}:{step} never reaches {b}")
    count = (hi - lo) / st
    if not count < MAX_POINTS:
        raise SpecError(f"range {a}:{b}:{step} has {count:,.0f} values (limit {MAX_POINTS:,})")
    n = int(np.floor(count + 1e-9)) + 1
    if all(isinstance(v, int) for v in (lo, hi, st)):
        return tuple(int(lo + i * st) for i in range(n))
    places = max(_decimals(a), _decimals(step))
    return tuple(round(float(lo) + i * float(st), places) for i in range(n))


def parse_set(text: str) -> Axis:
    """``'battery.capacity_wh=200:600:50'`` -> ``Axis``."""
    if "=" not in text:
        raise SpecError(f"--set {text[:60]!r} is not PATH=SPEC")
    path, spec = (s.strip() for s in text.split("=", 1))
    if not path:
        raise SpecError(f"--set {text[:60]!r} has no path")
    try:
        split_path(path)
    except ValueError as exc:
        raise SpecError(f"--set {path}: not a field path: {exc}") from None
    m = _RANGE.match(spec)
    if m:
        a, b, step = m.groups()
        if step is None:
            lo, hi = float(_number(a)), float(_number(b))
            if hi < lo:
                raise SpecError(f"--set {path}: range {spec} is empty")
            return Axis(path, low=lo, high=hi)
        return Axis(path, values=_steps(a, b, step))
    try:
        values = load_value(f"[{spec}]", "--set", path)
    except ScenarioError as exc:
        raise SpecError(f"--set {path}: cannot read {spec[:40]!r} as YAML values ({exc.message})") from None
    if not values:
        raise SpecError(f"--set {path}: no values")
    return Axis(path, values=tuple(values))


def grid_points(axes: list[Axis]) -> list[Point]:
    """Every combination of the axes' values, the first axis varying slowest."""
    for ax in axes:
        if ax.continuous:
            raise SpecError(f"--set {ax.path}={ax.low:g}:{ax.high:g} is a continuous range: give a step "
                            f"(a:b:step) for a grid, or use --sample N")
    seen = [ax.path for ax in axes]
    dup = {p for p in seen if seen.count(p) > 1}
    if dup:
        raise SpecError(f"--set {sorted(dup)[0]} given twice")
    size = math.prod(len(ax.values) for ax in axes)
    if size > MAX_POINTS:
        raise SpecError(f"the grid has {size:,} points (limit {MAX_POINTS:,})")
    combos = itertools.product(*(ax.values for ax in axes))
    return [list(zip(seen, combo)) for combo in combos]


def sample_points(axes: list[Axis], n: int, seed: int) -> list[Point]:
    """``n`` points: a Latin hypercube over continuous ranges, uniform picks from lists.

    Drawn from ``SeedSequence(seed, spawn_key=(2**31,))`` so the same scenario seed and
    specs give the same points.
    """
    if n <= 0:
        raise SpecError("--sample needs a positive number of points")
    if n > MAX_POINTS:
        raise SpecError(f"--sample {n:,} is over the limit of {MAX_POINTS:,} points")
    grid_points([Axis(a.path, values=(0,)) for a in axes])  # duplicate check
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed), spawn_key=(2**31,))))
    cont = [a for a in axes if a.continuous]
    if cont:
        from scipy.stats import qmc

        unit = qmc.LatinHypercube(d=len(cont), seed=rng).random(n)
    points: list[Point] = []
    for i in range(n):
        point: Point = []
        k = 0
        for ax in axes:
            if ax.continuous:
                point.append((ax.path, float(ax.low + unit[i, k] * (ax.high - ax.low))))
                k += 1
            elif len(ax.values) == 1:
                point.append((ax.path, ax.values[0]))
            else:
                point.append((ax.path, ax.values[int(rng.integers(len(ax.values)))]))
        points.append(point)
    return points

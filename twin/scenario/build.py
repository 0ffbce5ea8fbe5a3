"""Build typed config dataclasses from plain YAML values, checking every field.

Supported field types: bool, int, float (ints accepted), str, ``Literal[...]``,
``X | None``, ``list[X]``, ``tuple[X, ...]`` / fixed tuples, ``dict[str, Any]`` and
nested dataclasses. A dataclass may define ``validate(self)`` raising ``FieldError`` with
a path relative to itself. Every problem becomes a ``ScenarioError`` with file and line.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from typing import Any, Literal, get_args, get_origin, get_type_hints

from .errors import FieldError, ScenarioError
from .yamltree import BAD_CHAR, MAX_INT, Path, format_path, line_of

_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = get_type_hints(cls)
    return _HINTS[cls]


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    origin = get_origin(tp)
    if origin in (list, tuple):
        return "a list"
    if origin is dict:
        return "a mapping"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in get_args(tp))
    return str(tp)


def _shown(value: Any) -> str:
    """``repr`` of a value quoted in an error, cut short (a hostile value can be huge)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class Builder:
    """Holds the file name and line table while building one scenario."""

    def __init__(self, file: str, lines: dict[Path, int]) -> None:
        self.file, self.lines = file, lines

    def error(self, path: Path, message: str) -> ScenarioError:
        return ScenarioError(self.file, line_of(self.lines, path), format_path(path), message)

    def build(self, tp: Any, value: Any, path: Path) -> Any:
        origin = get_origin(tp)
        if origin in (typing.Union, types.UnionType):
            args = [a for a in get_args(tp) if a is not type(None)]
            if value is None:
                if type(None) in get_args(tp):
                    return None
            if len(args) == 1:
                return self.build(args[0], value, path)
            raise TypeError(f"unsupported union {tp}")
        if value is None:
            raise self.error(path, f"must be {_type_name(tp)}, not empty")
        if tp is Any:
            return value
        if dataclasses.is_dataclass(tp):
            return self.build_dataclass(tp, value, path)
        if tp is bool:
            if not isinstance(value, bool):
                raise self.error(path, f"must be true or false, not {_shown(value)}")
            return value
        if tp is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise self.error(path, f"must be an integer, not {_shown(value)}")
            if abs(value) > MAX_INT:
                raise self.error(path, f"integer is too large (limit {MAX_INT})")
            return value
        if tp is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.error(path, f"must be a number, not {_shown(value)}")
            if isinstance(value, int) and abs(value) > MAX_INT:
                raise self.error(path, f"number is too large (limit {MAX_INT})")
            if not math.isfinite(value):
                raise self.error(path, f"must be a finite number, not {value!r}")
            return float(value)
        if tp is str:
            if not isinstance(value, str):
                raise self.error(path, f"must be a string, not {_shown(value)}")
            if BAD_CHAR.search(value):
                raise self.error(path, "text contains a control character or a lone surrogate")
            return value
        if origin is Literal:
            if value not in get_args(tp):
                raise self.error(path, f"must be {_type_name(tp)}, not {_shown(value)}")
            return value
        if origin is list:
            if not isinstance(value, list):
                raise self.error(path, f"must be a list, not {_shown(value)}")
            (item,) = get_args(tp)
            return [self.build(item, v, path + (i,)) for i, v in enumerate(value)]
        if origin is tuple:
            args = get_args(tp)
            if not isinstance(value, list):
                raise self.error(path, f"must be a list, not {_shown(value)}")
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(self.build(args[0], v, path + (i,)) for i, v in enumerate(value))
            if len(value) != len(args):
                raise self.error(path, f"must be a list of {len(args)} values, not {len(value)}")
            return tuple(self.build(a, v, path + (i,)) for i, (a, v) in enumerate(zip(args, value)))
        if origin is dict:
            if not isinstance(value, dict):
                raise self.error(path, f"must be a mapping, not {_shown(value)}")
            _, vt = get_args(tp)
            return {k: self.build(vt, v, path + (k,)) for k, v in value.items()}
        raise TypeError(f"unsupported field type {tp}")

    def build_dataclass(self, cls: type, value: Any, path: Path) -> Any:
        if not isinstance(value, dict):
            raise self.error(path, f"must be a mapping, not {_shown(value)}")
        fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
        for key in value:
            if key not in fields:
                known = ", ".join(sorted(fields))
                raise self.error(path + (key,), f"unknown field (known: {known})")
        kwargs = {}
        hints = _hints(cls)
        for name, f in fields.items():
            if name in value:
                kwargs[name] = self.build(hints[name], value[name], path + (name,))
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise self.error(path + (name,), "required field is missing")
        obj = cls(**kwargs)
        validate = getattr(obj, "validate", None)
        if validate is not None:
            try:
                validate()
            except FieldError as exc:
                sub = tuple(_split_path(exc.path))
                raise self.error(path + sub, exc.message) from None
        return obj


_PATH_PART = re.compile(r"([A-Za-z0-9_-]+)?((?:\[-?[0-9]{1,9}\])*)")


def _split_path(text: str) -> list[object]:
    """'a.b[2].c' -> ['a', 'b', 2, 'c']; ValueError for anything else."""
    out: list[object] = []
    if not text:
        return out
    for part in text.split("."):
        m = _PATH_PART.fullmatch(part)
        if not part or not m or not (m.group(1) or m.group(2)):
            raise ValueError(f"{part!r} is not a field name or [index]")
        if m.group(1):
            out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"-?[0-9]+", m.group(2) or ""))
    return out


split_path = _split_path

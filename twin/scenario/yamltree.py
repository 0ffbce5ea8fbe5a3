"""YAML to plain Python values, remembering the line of every node.

``load_located(text, file)`` returns ``(value, lines)`` where ``lines`` maps a path tuple
(keys and list indices) to its 1-based line. Duplicate keys and non-string keys are
errors, as are anchors/tags beyond YAML's core types.
"""

from __future__ import annotations

from typing import Any

import yaml

from .errors import ScenarioError

Path = tuple[object, ...]


def format_path(path: Path) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _convert(node: yaml.Node, path: Path, lines: dict[Path, int], file: str) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise ScenarioError(file, key_node.start_mark.line + 1, format_path(path), "YAML merge keys are not supported")
            key = yaml.constructor.SafeConstructor().construct_object(key_node)
            if not isinstance(key, str):
                raise ScenarioError(file, key_node.start_mark.line + 1, format_path(path), f"key {key!r} is not a string")
            if key in out:
                raise ScenarioError(file, key_node.start_mark.line + 1, format_path(path + (key,)), "duplicate key")
            out[key] = _convert(value_node, path + (key,), lines, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(item, path + (i,), lines, file) for i, item in enumerate(node.value)]
    return yaml.constructor.SafeConstructor().construct_object(node)


def load_located(text: str, file: str) -> tuple[Any, dict[Path, int]]:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        if exc.context_mark is not None and exc.problem_mark is not None and exc.problem_mark.index >= len(text.rstrip()):
            mark = exc.context_mark  # an unclosed bracket: point where it opened, not at the end of file
        line = mark.line + 1 if mark else 1
        msg = " ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise ScenarioError(file, line, "", f"malformed YAML: {msg}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(file, 1, "", f"malformed YAML: {exc}") from None
    lines: dict[Path, int] = {}
    if node is None:
        return {}, {(): 1}
    try:
        return _convert(node, (), lines, file), lines
    except yaml.constructor.ConstructorError as exc:
        mark = exc.problem_mark
        raise ScenarioError(file, mark.line + 1 if mark else 1, "", f"malformed YAML: {exc.problem}") from None


def line_of(lines: dict[Path, int], path: Path) -> int:
    """The line of ``path`` or of its nearest ancestor present in the file."""
    while path not in lines and path:
        path = path[:-1]
    return lines.get(path, 1)

"""YAML to plain Python values, remembering the line of every node, within limits.

``read_yaml_file(path)`` reads a file of at most ``MAX_FILE_BYTES`` as strict UTF-8;
``load_located(text, file)`` returns ``(value, lines)`` where ``lines`` maps a path tuple
(keys and list indices) to its 1-based line. Every problem is a one-line
``ScenarioError``: duplicate or non-string keys, merge keys, tags beyond YAML's plain
types (``!!python/object`` and the like), control characters and lone surrogates in
text, nesting deeper than ``MAX_DEPTH``, more than ``MAX_VALUES`` values once aliases are
expanded (an alias bomb), an alias inside its own anchor, and integers beyond 64 bits.
"""

from __future__ import annotations

import os
import re
from typing import Any

import yaml

from .errors import ScenarioError

Path = tuple[object, ...]

MAX_FILE_BYTES = 1 << 20  # 1 MiB: a scenario (or rig) is a few kB; a GIS outline of 10,000 vertices ~300 kB
MAX_DEPTH = 32  # nesting levels (the deepest real field, a region's vertex coordinate, is at 6)
MAX_VALUES = 250_000  # values after alias expansion (a 1 MiB file of plain numbers holds fewer)
MAX_INT = 2**63 - 1  # integers beyond 64 bits are refused (no field needs them)

_CORE = "tag:yaml.org,2002:"
_PLAIN_TAGS = {_CORE + t for t in ("str", "int", "float", "bool", "null", "seq", "map", "timestamp")}
# control characters other than tab and newline, and lone surrogates (from "\ud800" escapes)
BAD_CHAR = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\ud800-\udfff]")


def format_path(path: Path) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def read_yaml_file(path: str | os.PathLike, file: str | None = None, limit: int = MAX_FILE_BYTES) -> str:
    """The text of a YAML file: at most ``limit`` bytes of UTF-8 (a BOM is dropped)."""
    file = str(path) if file is None else file
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ScenarioError(file, 0, "", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise ScenarioError(file, 0, "", f"file is larger than {limit:,} bytes (the limit for a scenario file)")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ScenarioError(file, line, "", f"not UTF-8 text (byte 0x{data[exc.start]:02x})") from None


def _char_name(ch: str) -> str:
    return f"U+{ord(ch):04X}"


class _LimitedLoader(yaml.SafeLoader):
    """PyYAML's safe loader refusing nesting deeper than ``MAX_DEPTH`` while composing
    (its composer recurses: a list 1,000 deep would raise RecursionError)."""

    def __init__(self, stream, file: str) -> None:
        super().__init__(stream)
        self._file, self._depth = file, 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise ScenarioError(self._file, mark.line + 1, "", f"nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 (PyYAML) reads 1e308 or 5e-3 as text; read them as numbers, as YAML 1.2 does
_LimitedLoader.add_implicit_resolver(
    _CORE + "float", re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


class _Converter:
    """Node tree -> plain values, expanding aliases within ``MAX_VALUES`` and ``MAX_DEPTH``."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.lines: dict[Path, int] = {}
        self.count = 0
        self.constructor = yaml.constructor.SafeConstructor()
        self.open: set[int] = set()  # ids of the collection nodes being converted (alias loops)

    def error(self, node: yaml.Node, path: Path, message: str) -> ScenarioError:
        return ScenarioError(self.file, node.start_mark.line + 1, format_path(path), message)

    def convert(self, node: yaml.Node, path: Path) -> Any:
        self.count += 1
        if self.count > MAX_VALUES:
            raise self.error(node, path, f"more than {MAX_VALUES:,} values (an alias expanded too often?)")
        if len(path) > MAX_DEPTH:
            raise self.error(node, path, f"nested deeper than {MAX_DEPTH} levels (through aliases)")
        self.lines[path] = node.start_mark.line + 1
        self._check_tag(node, path)
        if isinstance(node, (yaml.MappingNode, yaml.SequenceNode)):
            if id(node) in self.open:
                raise self.error(node, path, "an alias inside its own anchor (a recursive value)")
            self.open.add(id(node))
            try:
                if isinstance(node, yaml.MappingNode):
                    return self._mapping(node, path)
                return [self.convert(item, path + (i,)) for i, item in enumerate(node.value)]
            finally:
                self.open.discard(id(node))
        return self._scalar(node, path)

    def _check_tag(self, node: yaml.Node, path: Path) -> None:
        if node.tag not in _PLAIN_TAGS and node.tag != _CORE + "value":
            tag = node.tag.replace(_CORE, "!!")
            raise self.error(node, path, f"tag {tag} is not allowed (plain YAML values only)")

    def _mapping(self, node: yaml.MappingNode, path: Path) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            if key_node.tag == _CORE + "merge":
                raise self.error(key_node, path, "YAML merge keys are not supported")
            key = None
            if isinstance(key_node, yaml.ScalarNode):
                self._check_tag(key_node, path)
                key = self._scalar(key_node, path)
            if not isinstance(key, str):
                shown = key if key is not None else "(a list or mapping)"
                raise self.error(key_node, path, f"key {shown!r} is not a string")
            if key in out:
                raise self.error(key_node, path + (key,), "duplicate key")
            out[key] = self.convert(value_node, path + (key,))
        return out

    def _scalar(self, node: yaml.ScalarNode, path: Path) -> Any:
        text = node.value
        if node.tag == _CORE + "value":  # a lone '=': plain text
            return text
        if node.tag == _CORE + "int":
            digits = text.lstrip("+-").replace("_", "")
            if len(digits) > 24:
                raise self.error(node, path, f"integer with {len(digits)} digits is too large (limit {MAX_INT})")
        try:
            value = self.constructor.construct_object(node)
        except (yaml.constructor.ConstructorError, ValueError, OverflowError) as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise self.error(node, path, f"cannot read {text[:40]!r}: {problem}") from None
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAX_INT:
            raise self.error(node, path, f"integer {text[:30]} is too large (limit {MAX_INT})")
        if isinstance(value, str):
            bad = BAD_CHAR.search(value)
            if bad:
                what = "a lone surrogate" if "\ud800" <= bad.group() <= "\udfff" else "a control character"
                raise self.error(node, path, f"text contains {what} ({_char_name(bad.group())})")
        return value


def _reader_error(exc: yaml.reader.ReaderError, text: str, file: str) -> ScenarioError:
    line = text[: exc.position].count("\n") + 1 if isinstance(exc.position, int) else 1
    ch = exc.character if isinstance(exc.character, str) else chr(exc.character)
    return ScenarioError(file, line, "", f"the text contains a control character ({_char_name(ch)})")


def _compose(text: str, file: str) -> yaml.Node | None:
    loader = None
    try:
        loader = _LimitedLoader(text, file)  # the reader checks every character here
        return loader.get_single_node()
    except yaml.reader.ReaderError as exc:
        raise _reader_error(exc, text, file) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        if exc.context_mark is not None and exc.problem_mark is not None and exc.problem_mark.index >= len(text.rstrip()):
            mark = exc.context_mark  # an unclosed bracket: point where it opened, not at the end of file
        line = mark.line + 1 if mark else 1
        msg = " ".join(str(p) for p in (exc.context, exc.problem) if p)
        raise ScenarioError(file, line, "", f"malformed YAML: {msg}") from None
    except yaml.YAMLError as exc:
        raise ScenarioError(file, 1, "", f"malformed YAML: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()


def load_located(text: str, file: str) -> tuple[Any, dict[Path, int]]:
    node = _compose(text, file)
    if node is None:
        return {}, {(): 1}
    conv = _Converter(file)
    return conv.convert(node, ()), conv.lines


def load_value(text: str, file: str, path: str) -> Any:
    """One YAML value (a ``--set`` value) under the same checks; errors name ``path``."""
    try:
        node = _compose(text, "--set")
        return None if node is None else _Converter("--set").convert(node, ())
    except ScenarioError as exc:
        raise ScenarioError(file, "--set", path, f"value {text[:40]!r}: {exc.message}") from None


def line_of(lines: dict[Path, int], path: Path) -> int:
    """The line of ``path`` or of its nearest ancestor present in the file."""
    while path not in lines and path:
        path = path[:-1]
    return lines.get(path, 1)

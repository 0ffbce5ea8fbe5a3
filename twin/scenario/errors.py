"""Input errors: always one line, ``FILE:LINE: path.to.field: what is wrong``."""

from __future__ import annotations

import re

MAX_MESSAGE_CHARS = 500  # a message quoting hostile input is cut here

_UNPRINTABLE = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def one_line(text: object, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` made safe to print as one line: line breaks and control characters
    escaped, lone surrogates (which no terminal encoding accepts) backslash-escaped, and
    cut to ``limit`` characters (with '...')."""
    s = str(text)
    s = s.encode("utf-8", "backslashreplace").decode("utf-8")
    s = _UNPRINTABLE.sub(lambda m: repr(m.group())[1:-1], s)
    return s if len(s) <= limit else s[: limit - 3] + "..."


class ScenarioError(ValueError):
    """A scenario file (or an override of one) that cannot be used."""

    def __init__(self, file: str, line: int | str, path: str, message: str) -> None:
        self.file, self.line, self.path, self.message = str(file), line, path, message
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = f"{self.file}:{self.line}"
        return one_line(f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}")


class FieldError(ValueError):
    """Raised by a config's ``validate`` for one of its fields (relative path)."""

    def __init__(self, path: str, message: str) -> None:
        self.path, self.message = path, message
        super().__init__(f"{path}: {message}")

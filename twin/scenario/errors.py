"""Scenario loading errors: always one line, ``FILE:LINE: path.to.field: what is wrong``."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario file (or an override of one) that cannot be used."""

    def __init__(self, file: str, line: int | str, path: str, message: str) -> None:
        self.file, self.line, self.path, self.message = str(file), line, path, message
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = f"{self.file}:{self.line}"
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


class FieldError(ValueError):
    """Raised by a config's ``validate`` for one of its fields (relative path)."""

    def __init__(self, path: str, message: str) -> None:
        self.path, self.message = path, message
        super().__init__(f"{path}: {message}")

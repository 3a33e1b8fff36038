"""Typed access to one TOML table, every error naming the file and the key's dotted path."""

import math
import unicodedata
from collections.abc import Iterable
from typing import Any

from formation.control.interface.parameters import MAX_MAGNITUDE
from formation.scenarios.spec.errors import ScenarioError, shown


def has_control_characters(text: str) -> bool:
    """Whether ``text`` holds what a terminal would act on or reorder: C0 and C1 controls, line
    and paragraph separators, and format characters (bidirectional marks among them)."""
    return any(unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp") for c in text)


class TableReader:
    """A TOML table at ``where`` (``""`` for the top level) of file ``source``."""

    def __init__(self, data: dict[str, Any], where: str, source: str) -> None:
        self.data = data
        self.where = where
        self.source = source

    def path(self, name: str) -> str:
        if not name:
            return self.where
        return f"{self.where}.{name}" if self.where else name

    def error(self, name: str, message: str) -> ScenarioError:
        return ScenarioError(self.source, self.path(name), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def check_keys(self, allowed: Iterable[str], what: str = "") -> None:
        allowed = tuple(allowed)
        for name in self.data:
            if name not in allowed:
                hint = ", ".join(allowed)
                owner = what or (f"[{self.where}]" if self.where else "a scenario")
                raise self.error(name, f"unknown key for {owner} (allowed: {hint})")

    def length(self, name: str) -> int:
        """How many items the array ``name`` holds (0 for what is not an array)."""
        value = self._value(name)
        return len(value) if isinstance(value, list) else 0

    def _value(self, name: str) -> Any:
        if name not in self.data:
            raise self.error(name, "missing")
        return self.data[name]

    def _as_number(self, name: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"must be a number (got {shown(value)})")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.error(name, f"must be a finite number (got {value})")
        if abs(value) > MAX_MAGNITUDE:  # an integer of any size: compared, never converted
            raise self.error(name, f"must lie within ±{MAX_MAGNITUDE:g} (got {shown(value)})")
        return float(value)

    def number(self, name: str, default: float | None = None, positive: bool = False) -> float:
        if default is not None and name not in self.data:
            return default
        value = self._as_number(name, self._value(name))
        if positive and not value > 0:
            raise self.error(name, f"must be positive (got {value:g})")
        return value

    def integer(self, name: str, default: int, minimum: int, maximum: int = 2**31 - 1) -> int:
        if name not in self.data:
            return default
        value = self.data[name]
        if isinstance(value, bool) or not isinstance(value, int) or not minimum <= value <= maximum:
            raise self.error(
                name, f"must be an integer in [{minimum}, {maximum}] (got {shown(value)})"
            )
        return value

    def boolean(self, name: str, default: bool) -> bool:
        value = self.data.get(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"must be true or false (got {shown(value)})")
        return value

    def optional_number(self, name: str, positive: bool = False) -> float | None:
        return self.number(name, positive=positive) if name in self.data else None

    def string(self, name: str, default: str | None = None) -> str:
        if default is not None and name not in self.data:
            return default
        value = self._value(name)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"must be a non-empty string (got {shown(value)})")
        if has_control_characters(value) or len(value) > 200:
            raise self.error(
                name, f"must be printable text of at most 200 characters ({shown(value)})"
            )
        return value

    def vector(self, name: str, length: int) -> tuple[float, ...]:
        value = self._value(name)
        if not isinstance(value, list) or len(value) != length:
            raise self.error(name, f"must be an array of {length} numbers (got {shown(value)})")
        return tuple(self._as_number(name, v) for v in value)

    def strings(self, name: str, length: int) -> tuple[str, ...]:
        value = self._value(name)
        if (
            not isinstance(value, list)
            or len(value) != length
            or not all(isinstance(v, str) and v and not has_control_characters(v) for v in value)
        ):
            raise self.error(name, f"must be an array of {length} names (got {shown(value)})")
        return tuple(value)

    def rows(self, name: str, width: int) -> tuple[tuple[float, ...], ...]:
        value = self._value(name)
        if not isinstance(value, list) or not value:
            raise self.error(name, f"must be a non-empty array of [{width} numbers] rows")
        rows = []
        for i, row in enumerate(value):
            item = f"{name}[{i}]"
            if not isinstance(row, list) or len(row) != width:
                raise self.error(item, f"must be an array of {width} numbers (got {shown(row)})")
            rows.append(tuple(self._as_number(item, v) for v in row))
        return tuple(rows)

    def table(self, name: str, required: bool = True) -> "TableReader":
        if name not in self.data and not required:
            return TableReader({}, self.path(name), self.source)
        value = self._value(name)
        if not isinstance(value, dict):
            raise self.error(name, "must be a table")
        return TableReader(value, self.path(name), self.source)

    def tables(self, name: str) -> list["TableReader"]:
        value = self.data.get(name, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.error(name, f"must be an array of tables ([[{name}]])")
        return [TableReader(v, f"{self.path(name)}[{i}]", self.source) for i, v in enumerate(value)]

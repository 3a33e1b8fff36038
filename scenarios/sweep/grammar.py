"""The ``--set KEY=V1,V2,...`` grammar: a dotted key into the scenario file (``name[i]`` indexes
an array of tables) and its values in TOML syntax."""

import tomllib
from dataclasses import dataclass
from itertools import pairwise
from typing import Any

from formation.scenarios.spec.errors import ScenarioError

Value = float | int | bool | str | list[Any] | dict[str, Any]


@dataclass(frozen=True)
class Axis:
    """One ``--set``: a dotted key of the scenario file and the values it takes."""

    key: str
    values: tuple[Value, ...]


def _split_values(text: str) -> list[str]:
    """Split on the commas outside brackets, braces (inline tables) and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, c in enumerate(text):
        if quote:
            quote = "" if c == quote else quote
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_axis(text: str) -> Axis:
    """``KEY=V1,V2,...`` as an :class:`Axis`; raises ScenarioError for ``--set``."""
    key, sep, values = text.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ScenarioError("--set", key, f"expected KEY=V1,V2,... (got {text!r})")
    parsed: list[Value] = []
    for item in _split_values(values):
        try:
            value = tomllib.loads(f"v = {item}")["v"]
        except tomllib.TOMLDecodeError:
            raise ScenarioError("--set", key, f"not a TOML value: {item!r}") from None
        if any(type(value) is type(p) and value == p for p in parsed):
            raise ScenarioError("--set", key, f"{item} is given twice")
        parsed.append(value)
    return Axis(key, tuple(parsed))


def _steps(key: str) -> list[str | int]:
    steps: list[str | int] = []
    for part in key.split("."):
        name, _, rest = part.partition("[")
        if not name:
            raise ScenarioError("--set", key, "empty name in the key")
        steps.append(name)
        while rest:
            index, _, rest = rest.partition("]")
            if not index.isdigit():
                raise ScenarioError("--set", key, f"bad index [{index}]")
            steps.append(int(index))
            rest = rest.removeprefix("[")
    return steps


def apply(data: dict[str, Any], key: str, value: Value) -> None:
    """Set ``key`` (a dotted path, ``name[i]`` indexing arrays of tables) in ``data``, creating
    a missing last table."""
    steps = _steps(key)
    target: Any = data
    for before, (step, following) in zip([None, *steps], pairwise(steps), strict=False):
        if isinstance(step, int):
            if not isinstance(target, list) or step >= len(target):
                count = len(target) if isinstance(target, list) else 0
                raise ScenarioError(
                    "--set",
                    key,
                    f"no item [{step}] in the scenario: {before} has {count} items "
                    f"(counted from 0, so [0] to [{count - 1}])"
                    if count
                    else f"no item [{step}] in the scenario: {before} is not an array of tables",
                )
            target = target[step]
        else:
            if isinstance(target, list):
                raise ScenarioError(
                    "--set", key, f"an array of tables takes an index: write name[i], not .{step}"
                )
            if not isinstance(target, dict):
                raise ScenarioError("--set", key, f"{step!r} is not inside a table")
            if step not in target:
                if isinstance(following, int):
                    raise ScenarioError("--set", key, f"no array {step!r} in the scenario")
                target[step] = {}
            target = target[step]
    last = steps[-1]
    if isinstance(target, list) and isinstance(last, str):
        head = key.rpartition(".")[0]
        raise ScenarioError(
            "--set", key, f"{head} is an array of tables: write {head}[N].{last}, N from 0"
        )
    if isinstance(last, int) or not isinstance(target, dict):
        raise ScenarioError("--set", key, "must name a value inside a table")
    target[last] = value


def dropped_keys(data: dict[str, Any], axis: Axis) -> list[str]:
    """The keys of the table at ``axis.key`` in ``data`` that an inline-table value of the axis
    lacks: setting a table replaces it whole, so these fall back to their defaults."""
    current: Any = data
    for step in _steps(axis.key):
        if isinstance(step, int):
            current = current[step] if isinstance(current, list) and step < len(current) else None
        else:
            current = current.get(step) if isinstance(current, dict) else None
    if not isinstance(current, dict):
        return []
    tables = [v for v in axis.values if isinstance(v, dict)]
    return [k for k in current if any(k not in t for t in tables)]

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
    parsed = []
    for item in _split_values(values):
        try:
            parsed.append(tomllib.loads(f"v = {item}")["v"])
        except tomllib.TOMLDecodeError:
            raise ScenarioError("--set", key, f"not a TOML value: {item!r}") from None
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
    for step, following in pairwise(steps):
        if isinstance(step, int):
            if not isinstance(target, list) or step >= len(target):
                raise ScenarioError("--set", key, f"no item [{step}] in the scenario")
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
    if isinstance(last, int) or not isinstance(target, dict):
        raise ScenarioError("--set", key, "must name a value inside a table")
    target[last] = value

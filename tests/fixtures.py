"""What the tests share: small scenarios, the built-in scenarios' text, and a TOML writer for
mutated scenario data (tomllib reads, nothing in the standard library writes)."""

import json
import math
from importlib import resources

from formation.scenarios import builtin_names

USER_SCENARIO = """\
name = "user"
duration = 4.0
dt = 0.02

[robot]
d = 0.1
radius = 0.15

[leader]
name = "A"
start = [0.0, 0.0, 0.0]
v = 1.0
w = 0.1

[[obstacles]]
center = [3.0, 3.0]
radius = 0.4

[[followers]]
name = "B"
law = "l-psi"
leader = "A"
l = 1.0
psi = 2.5

[[followers]]
name = "C"
law = "l-psi"
leader = "A"
l = 1.0
psi = -2.5
gains = [1.0, 3.0]

[[followers]]
name = "D"
law = "l-l"
leaders = ["B", "C"]
l = [1.0, 1.0]
start = [-1.8, 0.0, 0.0]
"""

"""A user's scenario: a leader, two l–ψ followers and an l–l one, among a disc."""

_SMALL = USER_SCENARIO.split('\n[[followers]]\nname = "C"')[0] + "\n"
SMALL_SCENARIO = _SMALL.replace('name = "user"', 'name = "small"').replace(
    "duration = 4.0", "duration = 2.0"
)
"""A leader and one follower for two seconds: the quickest whole run."""


def builtin_text() -> dict[str, str]:
    return {
        name: resources.files("formation.scenarios").joinpath(f"{name}.toml").read_text()
        for name in builtin_names()
    }


def key_paths(data: object, prefix: tuple = ()) -> list[tuple]:
    """Every key path into the parsed TOML (tables, arrays of tables, values)."""
    found = []
    if isinstance(data, dict):
        for k, v in data.items():
            found.append((*prefix, k))
            found += key_paths(v, (*prefix, k))
    elif isinstance(data, list) and data and all(isinstance(v, dict) for v in data):
        for i, v in enumerate(data):
            found += key_paths(v, (*prefix, i))
    return found


def mutate(data: dict, path: tuple, value: object, delete: bool) -> None:
    target = data
    for key in path[:-1]:
        target = target[key]
    if delete:
        del target[path[-1]]
    elif value is None:
        target[path[-1]] = {}
    else:
        target[path[-1]] = value


def toml_value(v: object) -> str:
    """One TOML value (nan and inf included)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_dump(data: object, prefix: str = "") -> str:
    """A small TOML writer for the mutated data (tomllib reads, nothing writes)."""
    assert isinstance(data, dict)
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict) and v and all(isinstance(x, dict | list) for x in v.values()):
            tables.append((k, v, False))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            tables.append((k, v, True))
        else:
            lines.append(f"{json.dumps(k)} = {toml_value(v)}")
    for k, v, many in tables:
        name = f"{prefix}{json.dumps(k)}"
        for item in v if many else [v]:
            lines.append(f"[[{name}]]" if many else f"[{name}]")
            lines.append(toml_dump(item, name + "."))
    return "\n".join(lines)


def edited(old: str, new: str) -> str:
    """``USER_SCENARIO`` with its first ``old`` replaced by ``new`` (which must be there)."""
    assert old in USER_SCENARIO
    return USER_SCENARIO.replace(old, new, 1)

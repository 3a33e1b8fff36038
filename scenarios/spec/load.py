"""Reading scenario files, and the scenarios that ship with the package."""

import os
import stat
import tomllib
import warnings
from importlib import resources
from pathlib import Path
from typing import Any

from formation.scenarios.spec.errors import ScenarioError, shown
from formation.scenarios.spec.scenario import Scenario
from formation.scenarios.spec.schema import parse_scenario

DEFAULT_SCENARIO = "obstacle_optimal"


def builtin_names() -> tuple[str, ...]:
    """Names of the built-in scenarios (the ``*.toml`` files of this package)."""
    files = resources.files("formation.scenarios").iterdir()
    return tuple(sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml")))


def builtin_summary(name: str) -> str:
    """The first comment line of a built-in scenario: what it shows."""
    text = (
        resources.files("formation.scenarios").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    )
    first = next((line for line in text.splitlines() if line.startswith("#")), "# ")
    return first.lstrip("# ").strip()


def parse_toml(text: str, source: str = "<string>") -> dict[str, Any]:
    """The TOML ``text`` as data; raises ScenarioError on a syntax error."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(source, "", f"TOML syntax: {e}") from None
    except RecursionError:
        raise ScenarioError(source, "", "TOML nested too deeply") from None


def loads_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario TOML ``text``."""
    return parse_scenario(parse_toml(text, source), source)


def looks_like_path(name_or_path: str | Path) -> bool:
    """Whether a scenario argument names a file whatever the built-ins are called: it holds a
    path separator or ends in ``.toml``."""
    text = str(name_or_path)
    return text.endswith(".toml") or any(s in text for s in (os.sep, os.altsep) if s)


def read_scenario_text(name_or_path: str | Path) -> tuple[str, str]:
    """``(text, source)`` of a scenario file, or of a built-in scenario by name. A built-in's
    name is the built-in, unless it looks like a path (:func:`looks_like_path`): a file or
    folder ``NAME`` in the working directory does not hide it (a warning says a file was not
    read, and how to read it)."""
    path = Path(name_or_path)
    name = str(name_or_path)
    if not looks_like_path(name_or_path) and name in builtin_names():
        if path.is_file():
            warnings.warn(
                f"{name!r} is the built-in scenario; the file {name!r} here is not read "
                f"(write ./{name} to read it)",
                stacklevel=2,
            )
        resource = resources.files("formation.scenarios").joinpath(f"{name}.toml")
        return resource.read_text(encoding="utf-8"), f"{name}.toml"
    source = str(path) if str(path).isprintable() else shown(str(path))
    try:  # opened once, without blocking: a FIFO or /dev/stdin is refused, never waited on
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except FileNotFoundError:
        raise ScenarioError(source, "", f"no such file ({_builtins()})") from None
    except OSError as e:
        raise ScenarioError(source, "", f"cannot read: {e.strerror}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise ScenarioError(source, "", f"is a folder, not a scenario file ({_builtins()})")
        raise ScenarioError(source, "", f"is not a regular file but {_kind(mode)}")
    with os.fdopen(fd, encoding="utf-8-sig") as stream:  # a byte-order mark is no TOML
        try:
            return stream.read(), source
        except (OSError, UnicodeDecodeError) as e:
            raise ScenarioError(source, "", f"cannot read: {e}") from None


def _builtins() -> str:
    return f"built-in scenarios: {', '.join(builtin_names())}"


def _kind(mode: int) -> str:
    kinds = {stat.S_ISFIFO: "a FIFO", stat.S_ISCHR: "a character device", stat.S_ISSOCK: "a socket"}
    return next((kind for test, kind in kinds.items() if test(mode)), "a block device")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario file, or a built-in scenario by name (see :func:`builtin_names`)."""
    return loads_scenario(*read_scenario_text(name_or_path))

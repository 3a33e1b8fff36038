"""What determines generated code without generating it: the files of the modules that write
it. A generator module and every module of its package root it imports, transitively (read from
their import statements, not run), and the data files it reads: a change to any of them changes
the digest, so a cache keyed by it is rebuilt; an unchanged one is found without building the
code only to hash it."""

import hashlib
import importlib.util
import re
from collections.abc import Iterable, Iterator
from importlib.machinery import ModuleSpec
from pathlib import Path

_IMPORT = re.compile(
    r"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+([^\n#]*))",
    re.MULTILINE,
)
"""An import statement (a regular expression, not a parse: a twentieth of the time; a line of
a string that reads as one only adds a module, never loses one)."""


def _names(text: str) -> list[str]:
    """The names of an import list: ``a, b as c`` or ``(a,\n b)``."""
    words = (part.split()[:1] for part in text.strip("()\\ \n").split(","))
    return [word[0] for word in words if word]


def _imported(text: str, package: str) -> Iterator[str]:
    """The module names that the source ``text`` of a module of ``package`` may import: each
    ``import`` and ``from`` target, and for ``from X import y`` also ``X.y`` where ``X`` is a
    package (``y`` may be a submodule)."""
    for found in _IMPORT.finditer(text):
        origin, names, plain = found.groups()
        if plain is not None:
            yield from _names(plain)
            continue
        base = origin
        if base.startswith("."):
            try:
                base = importlib.util.resolve_name(base, package)
            except ImportError:
                continue
        yield base
        spec = _spec(base)
        if spec is not None and spec.submodule_search_locations is not None:
            yield from (f"{base}.{name}" for name in _names(names))


def _spec(module: str) -> ModuleSpec | None:
    try:
        return importlib.util.find_spec(module)
    except (ImportError, ValueError, AttributeError):
        return None


def _file(module: str) -> Path | None:
    """The source file of ``module``, or None (not a module, or not from a file)."""
    spec = _spec(module)
    if spec is None or spec.origin is None or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


def module_files(generator: str) -> dict[str, Path]:
    """The source files, by module name, of ``generator`` and of every module of its top-level
    package that it imports, transitively."""
    root = generator.partition(".")[0]
    found: dict[str, Path] = {}
    waiting = [generator]
    while waiting:
        module = waiting.pop()
        path = _file(module)
        if path is None or module in found:
            continue
        found[module] = path
        is_package = path.name == "__init__.py"
        package = module if is_package else module.rpartition(".")[0]
        for name in _imported(path.read_text(), package):
            if (name == root or name.startswith(f"{root}.")) and name not in found:
                waiting.append(name)
    return found


def digest(generator: str, data: Iterable[Path] = ()) -> str:
    """A SHA-256 of the files of :func:`module_files` and of the ``data`` files, each by its
    name and its bytes."""
    hasher = hashlib.sha256()
    files = [(module, path) for module, path in module_files(generator).items()]
    files += [(path.name, path) for path in data]
    for name, path in sorted(files):
        content = path.read_bytes()
        hasher.update(f"{name}\n{len(content)}\n".encode())
        hasher.update(content)
    return hasher.hexdigest()

"""Compiling generated C into shared libraries, cached on disk.

The cache (``$FORMATION_CACHE``, else ``$XDG_CACHE_HOME/formation``, else
``~/.cache/formation``) holds one folder per build, named by a hash of the source, the CasADi
version, the compiler and its flags: the source's files (``<hash>/<name>.c``, or the
translation units it was given, compiled in parallel and linked), ``<hash>/<name>-<token>.so``
and ``<hash>/manifest.json`` (with the library's file name and SHA-256). Each build's library has a
name of its own, so that a rebuild is loaded anew: a process that once loaded a bad library
from a path would be handed that same library again for the same path.

A cache folder is never written in place. A build happens in a folder of its own and is renamed
into place whole; when concurrent runs build the same code, the first rename wins and the
others use its library. Loading verifies the manifest, the library's hash, the symbols it must
export and its version; a corrupt, truncated, foreign or other-version entry is moved aside and
rebuilt, never fatal.

What is found there is not trusted (:mod:`.entry`): only regular files are opened (never through
a symlink, a FIFO or a device), only up to a size, and only those of the user's that no one else
can write, in an entry folder of the same kind, before any read or load. As ssh does with its key
folders, a cache folder that is not the user's own, or that group or others can write, is not
used: the run warns once and builds in a private folder of its own instead (a library planted
there would run its code on load).

The engine's key is made without its source (a :class:`Recipe`): from what determines that
text, so that a cache hit generates nothing.
"""

import atexit
import contextlib
import ctypes
import functools
import hashlib
import json
import os
import re
import secrets
import shlex
import shutil
import signal
import stat
import subprocess
import tempfile
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import casadi as ca

from formation.control.engine.entry import MANIFEST, Version, sha256, verified
from formation.control.engine.entry import read_regular as read_regular  # its home before

FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")


class CompilerError(RuntimeError):
    """No working C compiler, or a build that failed."""


class CompilerConfigError(ValueError):
    """``$CC`` is not a command line (bad input, not a missing compiler)."""


class CacheWarning(UserWarning):
    """The compile cache folder is not safe to load libraries from; a private one is used."""


@dataclass(frozen=True)
class Build:
    """A compiled library: its ``path``, whether this call ``compiled`` it (False: a cache hit),
    the seconds spent compiling, the library, loaded (``handle``), and the open ``descriptor``
    it was checked and loaded from (:class:`.entry.Loaded`)."""

    path: Path
    compiled: bool
    compile_time_s: float
    handle: ctypes.CDLL = field(repr=False, compare=False)
    descriptor: int | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Recipe:
    """C translation units made on demand: ``inputs`` is a digest of everything that
    determines their text (the key is made of it, the compiler and its flags), and ``make``
    writes them, called only when the cache has no build of that key."""

    inputs: str
    make: Callable[[], "Sources"]


def cache_dir() -> Path:
    if "FORMATION_CACHE" in os.environ:
        return Path(os.environ["FORMATION_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "formation"


def compiler() -> list[str]:
    """The C compiler command (``$CC``, else ``cc``); raises CompilerError if none runs and
    CompilerConfigError if ``$CC`` cannot be split into words."""
    text = os.environ.get("CC", "cc")
    try:
        command = shlex.split(text)
    except ValueError as e:
        raise CompilerConfigError(f"$CC = {text!r} is not a command line: {e}") from None
    if not command or shutil.which(command[0]) is None:
        raise CompilerError(f"no C compiler found ({' '.join(command) or '$CC is empty'})")
    return command


Sources = Mapping[str, str]
"""C translation units by file name."""

_UNIT = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*\.c")


def build_key(source: Sources | Recipe, command: list[str], flags: tuple[str, ...]) -> str:
    """The cache key of ``source`` (its text, or a recipe's inputs) for ``command`` and
    ``flags`` under this CasADi."""
    if isinstance(source, Recipe):
        units = ["recipe", source.inputs]
    else:
        units = [f"{file}\n{text}" for file, text in sorted(source.items())]
    text = "\n".join([ca.CasadiMeta.version(), " ".join(command), " ".join(flags), *units])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def trusted(cache: Path) -> bool:
    """Whether ``cache`` (if it exists) is a real folder of the user's that only they can
    write: the condition for loading libraries from it."""
    try:
        info = os.lstat(cache)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return (
        stat.S_ISDIR(info.st_mode)
        and info.st_uid == os.getuid()
        and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    )


@functools.cache
def _private_cache(refused: Path) -> Path:
    """This process's own cache in place of ``refused``, with the one warning."""
    warnings.warn(
        f"not using the compile cache {refused}: it is not yours or others can write it "
        f"(chmod go-w it, or set FORMATION_CACHE); building in a private folder instead",
        CacheWarning,
        stacklevel=4,
    )
    private = Path(tempfile.mkdtemp(prefix="formation-cache-"))
    atexit.register(shutil.rmtree, private, ignore_errors=True)
    return private


def usable_cache() -> Path:
    """The compile cache to use: :func:`cache_dir`, or a private folder if it is untrusted."""
    cache = cache_dir()
    return cache if trusted(cache) else _private_cache(cache)


def _compile(
    folder: Path, sources: Sources, name: str, command: list[str], flags: tuple[str, ...], key: str
) -> float:
    """Build ``name`` into the private ``folder``; the seconds it took. A compiler that writes
    nothing and a cache that cannot be written (a full disk) are CompilerErrors: the run falls
    back to the VM."""
    try:
        return _compile_into(folder, sources, name, command, flags, key)
    except OSError as e:
        raise CompilerError(
            f"cannot write the compile cache {folder.parent}: {e.strerror}"
        ) from None


def _compile_into(
    folder: Path, sources: Sources, name: str, command: list[str], flags: tuple[str, ...], key: str
) -> float:
    for file, text in sources.items():
        (folder / file).write_text(text)
    library = f"{name}-{secrets.token_hex(6)}.so"
    start = time.perf_counter()
    if len(sources) == 1:
        steps = [[[*command, *flags, "-o", library, *sources, "-lm"]]]
    else:
        objects = [f"{Path(file).stem}.o" for file in sources]
        unit = tuple(flag for flag in flags if flag != "-shared")
        pairs = zip(objects, sources, strict=True)
        compiles = [[*command, *unit, "-c", "-o", o, f] for o, f in pairs]
        steps = [compiles, [[*command, *flags, "-o", library, *objects, "-lm"]]]
    for step in steps:
        try:
            done = _run_compilers(step, folder)
        except OSError as e:
            raise CompilerError(f"cannot run {command[0]}: {e.strerror}") from None
        for argv, (returncode, stderr) in zip(step, done, strict=True):
            if returncode != 0:
                first = (stderr.strip().splitlines() or ["(no message)"])[0]
                what = argv[-1] if "-c" in argv else f"{name}.c" if len(sources) == 1 else name
                raise CompilerError(f"compiling {what} failed: {first}")
    if not (folder / library).is_file():
        raise CompilerError(f"{command[0]} exited 0 but wrote no {name} library")
    for file in sources if len(sources) > 1 else ():
        (folder / f"{Path(file).stem}.o").unlink(missing_ok=True)
    seconds = time.perf_counter() - start
    manifest = {
        "name": name,
        "library": library,
        "hash": key,
        "sha256": sha256(folder / library),
        "casadi": ca.CasadiMeta.version(),
        "sources": sorted(sources),
        "compiler": command,
        "flags": list(flags),
        "compile_time_s": seconds,
    }
    (folder / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    # Whatever the umask: an entry that others could write would not be loaded.
    for file in (library, MANIFEST):
        os.chmod(folder / file, 0o600)
    return seconds


def _jobs() -> int:
    """The cores this process may run on."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else os.cpu_count() or 1


def _run_compilers(argvs: list[list[str]], folder: Path) -> list[tuple[int, str]]:
    """Run the compiler commands, as many at once as there are cores, each in a process group
    of its own and all killed whole if this process is interrupted (gcc's cc1 and as would
    otherwise go on, orphaned, and leave files behind): each one's exit status and stderr."""
    waiting = list(enumerate(argvs))
    running: dict[int, tuple[subprocess.Popen[bytes], IO[bytes]]] = {}
    done: dict[int, tuple[int, str]] = {}
    with contextlib.ExitStack() as files:
        try:
            while waiting or running:
                while waiting and len(running) < _jobs():
                    index, argv = waiting.pop(0)
                    stderr = files.enter_context(tempfile.TemporaryFile())
                    process = subprocess.Popen(
                        argv,
                        cwd=folder,
                        stdout=subprocess.DEVNULL,
                        stderr=stderr,
                        start_new_session=True,
                    )
                    running[index] = (process, stderr)
                for index, (process, captured) in list(running.items()):
                    if process.poll() is not None:
                        captured.seek(0)
                        text = captured.read().decode(errors="replace")
                        done[index] = (process.returncode, text)
                        del running[index]
                if running:
                    time.sleep(0.01)
        except BaseException:
            for process, _ in running.values():
                with contextlib.suppress(OSError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            raise
    return [done[index] for index in range(len(argvs))]


def _clean_dead(cache: Path) -> None:
    """Delete the private build and corrupt-entry folders of runs that died."""
    for folder in (*cache.glob(".build-*"), *cache.glob(".corrupt-*")):
        pid_text = folder.name.rsplit("-", 2)[-2]
        if pid_text.isdigit() and not process_alive(int(pid_text)):
            _remove(folder)


def _remove(path: Path) -> None:
    """Delete the folder ``path``, or the link ``path`` itself if it is one (never what it
    points to: ``shutil.rmtree`` refuses a link, which would stay forever)."""
    if path.is_symlink():
        with contextlib.suppress(OSError):
            path.unlink()
    else:
        shutil.rmtree(path, ignore_errors=True)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _private(cache: Path, what: str) -> Path:
    return cache / f".{what}-{os.getpid()}-{secrets.token_hex(6)}"


def _checked_units(source: str | Sources, name: str) -> dict[str, str]:
    sources = {f"{name}.c": source} if isinstance(source, str) else dict(source)
    stems = [Path(file).stem for file in sources]
    if not sources or len(set(stems)) < len(stems) or not all(map(_UNIT.fullmatch, sources)):
        raise ValueError(f"translation units must be distinct plain *.c names: {list(sources)}")
    return sources


def build_shared(
    source: str | Sources | Recipe,
    name: str,
    flags: tuple[str, ...] = FLAGS,
    symbols: Sequence[str] = (),
    version: Version | None = None,
) -> Build:
    """The shared library of C ``source`` (one file, translation units by file name, or a
    recipe that makes them only if they must be compiled) that exports ``symbols`` (and
    whose ``version`` symbol returns its value), from the cache (verified) or freshly compiled
    into it, loaded. Raises CompilerError when it cannot be built."""
    command = compiler()
    given = source if isinstance(source, Recipe) else _checked_units(source, name)
    key = build_key(given, command, flags)
    cache = usable_cache()
    folder = cache / key
    if os.path.lexists(folder):
        found = verified(folder, name, key, symbols, version)
        if found is not None:
            return Build(found.path, False, 0.0, found.handle, found.descriptor)
        aside = _private(cache, f"corrupt-{key}")
        with contextlib.suppress(OSError):  # another run may have moved it already
            os.rename(folder, aside)
        _remove(aside)
    sources = _checked_units(given.make(), name) if isinstance(given, Recipe) else given
    try:
        cache.mkdir(mode=0o700, parents=True, exist_ok=True)
        _clean_dead(cache)
        work = _private(cache, f"build-{key}")
        work.mkdir(mode=0o700)
    except OSError as e:
        raise CompilerError(f"cannot write the compile cache {cache}: {e.strerror}") from None
    try:
        seconds = _compile(work, sources, name, command, flags, key)
        with contextlib.suppress(OSError):  # another run put the same build in place first
            os.rename(work, folder)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    found = verified(folder, name, key, symbols, version)
    if found is None:
        raise CompilerError(f"{name} was built but does not load or lacks {list(symbols)}")
    return Build(found.path, True, seconds, found.handle, found.descriptor)

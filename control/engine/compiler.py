"""Compiling generated C into shared libraries, cached on disk.

The cache (``$FORMATION_CACHE``, else ``$XDG_CACHE_HOME/formation``, else
``~/.cache/formation``) holds one folder per build, named by a hash of the source, the CasADi
version, the compiler and its flags: ``<hash>/<name>.c``, ``<hash>/<name>.so`` and
``<hash>/manifest.json`` (with the library's SHA-256).

A cache folder is never written in place. A build happens in a folder of its own and is renamed
into place whole; when concurrent runs build the same code, the first rename wins and the
others use its library. Loading verifies the manifest, the library's hash and the symbol it must
export; a corrupt, truncated or foreign entry is moved aside and rebuilt, never fatal.
"""

import contextlib
import ctypes
import hashlib
import json
import os
import secrets
import shlex
import shutil
import signal
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")


class CompilerError(RuntimeError):
    """No working C compiler, or a build that failed."""


class CompilerConfigError(ValueError):
    """``$CC`` is not a command line (bad input, not a missing compiler)."""


@dataclass(frozen=True)
class Build:
    """A compiled library: its ``path``, whether this call ``compiled`` it (False: a cache hit)
    and the seconds spent compiling."""

    path: Path
    compiled: bool
    compile_time_s: float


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


def build_key(source: str, command: list[str], flags: tuple[str, ...]) -> str:
    text = "\n".join([ca.CasadiMeta.version(), " ".join(command), " ".join(flags), source])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _verified(folder: Path, name: str, key: str, symbols: Sequence[str]) -> bool:
    """Whether ``folder`` holds a whole build of ``key``: manifest, hash, loadable symbols."""
    library = folder / f"{name}.so"
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
        if manifest.get("hash") != key or manifest.get("sha256") != _sha256(library):
            return False
        loaded = ctypes.CDLL(str(library))
        return all(hasattr(loaded, symbol) for symbol in symbols)
    except (OSError, ValueError, AttributeError):
        return False


def _compile(
    folder: Path, source: str, name: str, command: list[str], flags: tuple[str, ...], key: str
) -> float:
    """Build ``name`` into the private ``folder``; the seconds it took. A compiler that writes
    nothing and a cache that cannot be written (a full disk) are CompilerErrors: the run falls
    back to the VM."""
    try:
        return _compile_into(folder, source, name, command, flags, key)
    except OSError as e:
        raise CompilerError(
            f"cannot write the compile cache {folder.parent}: {e.strerror}"
        ) from None


def _compile_into(
    folder: Path, source: str, name: str, command: list[str], flags: tuple[str, ...], key: str
) -> float:
    (folder / f"{name}.c").write_text(source)
    start = time.perf_counter()
    try:
        done = _run_compiler([*command, *flags, "-o", f"{name}.so", f"{name}.c", "-lm"], folder)
    except OSError as e:
        raise CompilerError(f"cannot run {command[0]}: {e.strerror}") from None
    if done.returncode != 0:
        first = (done.stderr.strip().splitlines() or ["(no message)"])[0]
        raise CompilerError(f"compiling {name}.c failed: {first}")
    if not (folder / f"{name}.so").is_file():
        raise CompilerError(f"{command[0]} exited 0 but wrote no {name}.so")
    seconds = time.perf_counter() - start
    manifest = {
        "name": name,
        "hash": key,
        "sha256": _sha256(folder / f"{name}.so"),
        "casadi": ca.CasadiMeta.version(),
        "compiler": command,
        "flags": list(flags),
        "compile_time_s": seconds,
    }
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return seconds


def _run_compiler(argv: list[str], folder: Path) -> subprocess.CompletedProcess[str]:
    """Run the compiler in a process group of its own, killed whole if this process is
    interrupted (gcc's cc1 and as would otherwise go on, orphaned, and leave files behind)."""
    process = subprocess.Popen(
        argv,
        cwd=folder,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = process.communicate()
    except BaseException:
        with contextlib.suppress(OSError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        raise
    return subprocess.CompletedProcess(argv, process.returncode, out, err)


def _clean_dead(cache: Path) -> None:
    """Delete the private build and corrupt-entry folders of runs that died."""
    for folder in (*cache.glob(".build-*"), *cache.glob(".corrupt-*")):
        pid_text = folder.name.rsplit("-", 2)[-2]
        if pid_text.isdigit() and not process_alive(int(pid_text)):
            shutil.rmtree(folder, ignore_errors=True)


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


def build_shared(
    source: str, name: str, flags: tuple[str, ...] = FLAGS, symbols: Sequence[str] = ()
) -> Build:
    """The shared library of C ``source`` that exports ``symbols``, from the cache (verified)
    or freshly compiled into it. Raises CompilerError when it cannot be built."""
    command = compiler()
    key = build_key(source, command, flags)
    cache = cache_dir()
    folder = cache / key
    if folder.exists():
        if _verified(folder, name, key, symbols):
            return Build(folder / f"{name}.so", compiled=False, compile_time_s=0.0)
        aside = _private(cache, f"corrupt-{key}")
        with contextlib.suppress(OSError):  # another run may have moved it already
            os.rename(folder, aside)
        shutil.rmtree(aside, ignore_errors=True)
    try:
        cache.mkdir(parents=True, exist_ok=True)
        _clean_dead(cache)
        work = _private(cache, f"build-{key}")
        work.mkdir()
    except OSError as e:
        raise CompilerError(f"cannot write the compile cache {cache}: {e.strerror}") from None
    try:
        seconds = _compile(work, source, name, command, flags, key)
        try:
            os.rename(work, folder)
        except OSError:  # another run put the same build in place first: use it
            if not _verified(folder, name, key, symbols):
                raise CompilerError(f"the compile cache {folder} is not usable") from None
            return Build(folder / f"{name}.so", compiled=False, compile_time_s=0.0)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if not _verified(folder, name, key, symbols):
        raise CompilerError(f"{name}.so was built but does not load or lacks {list(symbols)}")
    return Build(folder / f"{name}.so", compiled=True, compile_time_s=seconds)

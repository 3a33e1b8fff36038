"""Compiling generated C into shared libraries, cached on disk.

The cache (``$FORMATION_CACHE``, else ``$XDG_CACHE_HOME/formation``, else
``~/.cache/formation``) holds one folder per build, named by a hash of the source, the CasADi
version, the compiler and its flags: ``<hash>/<name>.c``, ``<hash>/<name>.so`` and
``<hash>/manifest.json``. A build is compiled under a temporary name and renamed into place, so
concurrent runs never see a half-written library, and unchanged code is never rebuilt."""

import hashlib
import json
import os
import shlex
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

FLAGS = ("-O2", "-fPIC", "-shared", "-std=c99")


class CompilerError(RuntimeError):
    """No working C compiler, or a build that failed."""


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
    """The C compiler command (``$CC``, else ``cc``); raises CompilerError if none runs."""
    command = shlex.split(os.environ.get("CC", "cc"))
    if not command or shutil.which(command[0]) is None:
        raise CompilerError(f"no C compiler found ({' '.join(command) or '$CC is empty'})")
    return command


def build_key(source: str, command: list[str], flags: tuple[str, ...]) -> str:
    text = "\n".join([ca.CasadiMeta.version(), " ".join(command), " ".join(flags), source])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def build_shared(source: str, name: str, flags: tuple[str, ...] = FLAGS) -> Build:
    """The shared library of C ``source``, from the cache or freshly compiled into it."""
    command = compiler()
    key = build_key(source, command, flags)
    folder = cache_dir() / key
    library = folder / f"{name}.so"
    if library.exists():
        return Build(library, compiled=False, compile_time_s=0.0)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.c").write_text(source)
    start = time.perf_counter()
    with tempfile.NamedTemporaryFile(dir=folder, suffix=".so.tmp", delete=False) as tmp:
        partial = Path(tmp.name)
    try:
        done = subprocess.run(
            [*command, *flags, "-o", str(partial), str(folder / f"{name}.c"), "-lm"],
            capture_output=True,
            text=True,
            check=False,
        )
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["(no message)"])[0]
            raise CompilerError(f"compiling {name}.c failed: {first}")
        os.replace(partial, library)
    finally:
        partial.unlink(missing_ok=True)
    seconds = time.perf_counter() - start
    manifest = {
        "name": name,
        "hash": key,
        "casadi": ca.CasadiMeta.version(),
        "compiler": command,
        "flags": list(flags),
        "compile_time_s": seconds,
    }
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    return Build(library, compiled=True, compile_time_s=seconds)

"""Reading and loading one compile-cache entry without trusting it.

An entry is a folder of the cache holding a library and its manifest. As ssh does with its key
files, nothing of an entry is opened unless it is the user's own and neither group nor others can
write it: the entry folder, the manifest and the library, each checked on the descriptor it was
opened as (never through a link, a FIFO or a device, and only up to a size), before anything is
read or loaded. The library is loaded from that same descriptor (``/proc/self/fd``), so what was
checked and hashed is what runs: a library planted by someone else would run its code on load,
before any symbol could be checked.
"""

import contextlib
import ctypes
import hashlib
import json
import os
import re
import stat
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

MAX_LIBRARY_BYTES = 256 << 20
MAX_MANIFEST_BYTES = 1 << 20
MANIFEST = "manifest.json"
_FILE_FLAGS = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
_DESCRIPTORS = Path("/proc/self/fd")

Version = tuple[str, int]
"""A symbol ``int f(void)`` a library exports and the value it must return."""


@dataclass(frozen=True)
class Loaded:
    """A verified library: its ``path`` in the cache, its ``handle``, loaded, and the
    ``descriptor`` it was checked and loaded from, kept open (None where the system shows no
    descriptors and it was loaded from ``path``)."""

    path: Path
    handle: ctypes.CDLL
    descriptor: int | None = None


def not_private(info: os.stat_result) -> bool:
    """Whether the file of ``info`` is another user's or group or others can write it."""
    return info.st_uid != os.getuid() or bool(info.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _open_regular(path: Path | str, limit: int, *, dir_fd: int | None, own: bool) -> int:
    """A descriptor of the regular file ``path`` of at most ``limit`` bytes (and, if ``own``,
    the user's and written by no one else); OSError otherwise."""
    fd = os.open(path, _FILE_FLAGS, dir_fd=dir_fd)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise OSError(f"{path} is not a regular file")
        if info.st_size > limit:
            raise OSError(f"{path} is larger than {limit} bytes")
        if own and not_private(info):
            raise OSError(f"{path} is not yours alone")
    except BaseException:
        os.close(fd)
        raise
    return fd


def _read(fd: int, limit: int) -> bytes:
    with os.fdopen(os.dup(fd), "rb") as stream:
        return stream.read(limit + 1)[:limit]


def read_regular(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them: OSError for a
    symlink, a FIFO, a device, a folder or a larger file (nothing blocks or reads forever)."""
    fd = _open_regular(path, limit, dir_fd=None, own=False)
    try:
        return _read(fd, limit)
    finally:
        os.close(fd)


def sha256(path: Path) -> str:
    """The SHA-256 of the regular file ``path`` (as :func:`read_regular`)."""
    return hashlib.sha256(read_regular(path, MAX_LIBRARY_BYTES)).hexdigest()


@contextlib.contextmanager
def _own_folder(folder: Path) -> Iterator[int]:
    """A descriptor of ``folder``, a real folder (not a link) of the user's that no one else
    can write; OSError otherwise."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC)
    try:
        if not_private(os.fstat(fd)):
            raise OSError(f"{folder} is not yours alone")
        yield fd
    finally:
        os.close(fd)


def _load(fd: int, path: Path) -> tuple[ctypes.CDLL, int | None]:
    """The library open at ``fd``, loaded from the descriptor itself where the system shows
    them (``path`` otherwise: its folder is the user's alone, so no one else can swap it).
    Once loaded, the descriptor is never closed: the loader knows a library by its name, and a name
    ``/proc/self/fd/N`` handed to another file would be given this library again. The
    descriptor it was loaded from, or None (loaded from ``path``)."""
    if _DESCRIPTORS.is_dir():
        return ctypes.CDLL(str(_DESCRIPTORS / str(fd))), fd
    return ctypes.CDLL(str(path)), None


def _has(library: ctypes.CDLL, symbols: Sequence[str], version: Version | None) -> bool:
    if not all(hasattr(library, symbol) for symbol in symbols):
        return False
    if version is None:
        return True
    check = getattr(library, version[0])
    check.argtypes, check.restype = [], ctypes.c_int
    return bool(check() == version[1])


def verified(
    folder: Path, name: str, key: str, symbols: Sequence[str], version: Version | None = None
) -> Loaded | None:
    """The library of the entry ``folder``, loaded, if the entry is the user's alone and a
    whole build of ``key``: its manifest, the library's hash, its symbols and its version;
    None otherwise (nothing of an entry that fails a check before the load is loaded)."""
    try:
        with _own_folder(folder) as entry:
            fd = _open_regular(MANIFEST, MAX_MANIFEST_BYTES, dir_fd=entry, own=True)
            try:
                manifest = json.loads(_read(fd, MAX_MANIFEST_BYTES))
            finally:
                os.close(fd)
            file = manifest.get("library")
            if not isinstance(file, str) or not re.fullmatch(
                rf"{re.escape(name)}-[0-9a-f]{{12}}\.so", file
            ):
                return None
            fd = _open_regular(file, MAX_LIBRARY_BYTES, dir_fd=entry, own=True)
            loaded, descriptor = None, None
            try:
                digest = hashlib.sha256(_read(fd, MAX_LIBRARY_BYTES)).hexdigest()
                if manifest.get("hash") == key and manifest.get("sha256") == digest:
                    loaded, descriptor = _load(fd, folder / file)
            finally:
                if loaded is None or descriptor is None:
                    os.close(fd)
        if loaded is None or not _has(loaded, symbols, version):
            return None
        return Loaded(folder / file, loaded, descriptor)
    except (OSError, ValueError, AttributeError):
        return None

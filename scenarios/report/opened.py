"""An output folder read and deleted as opened, never through a symbolic link.

Every name below a folder is reached from the folder's descriptor, one name at a time, each
opened with ``O_NOFOLLOW``: a link planted in the folder, or swapped in for one of its
folders at any moment, is never followed. A file is deleted only if the name still holds the
very file (device and inode) that was opened and checked."""

import contextlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path

_FOLDER = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC
_FILE = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


@contextlib.contextmanager
def opened_folder(path: Path | str, dir_fd: int | None = None) -> Iterator[int]:
    """A descriptor of the folder ``path`` itself (OSError if it is a link or no folder)."""
    fd = os.open(path, _FOLDER, dir_fd=dir_fd)
    try:
        yield fd
    finally:
        os.close(fd)


@contextlib.contextmanager
def parent_of(fd: int, name: str) -> Iterator[tuple[int, str]]:
    """``(descriptor of the folder holding name, its last part)``, each folder on the way
    opened without following a link (OSError ELOOP or ENOTDIR where one is a link)."""
    *holders, leaf = Path(name).parts
    with contextlib.ExitStack() as opened:
        here = fd
        for holder in holders:
            here = opened.enter_context(opened_folder(holder, dir_fd=here))
        yield here, leaf


def lstat_at(fd: int, name: str) -> os.stat_result | None:
    """What ``name`` below ``fd`` is, the link itself for a link; None if it is not there."""
    try:
        with parent_of(fd, name) as (holder, leaf):
            return os.stat(leaf, dir_fd=holder, follow_symlinks=False)
    except FileNotFoundError:
        return None


@contextlib.contextmanager
def opened_file(fd: int, name: str) -> Iterator[tuple[int, int, str]]:
    """``(descriptor of the regular file name, of its folder, its last part)``: OSError if it
    or a folder on the way is a link, or it is no regular file (a FIFO never blocks)."""
    with parent_of(fd, name) as (holder, leaf):
        file = os.open(leaf, _FILE, dir_fd=holder)
        try:
            if not stat.S_ISREG(os.fstat(file).st_mode):
                raise IsADirectoryError(f"{name} is not a regular file")
            yield file, holder, leaf
        finally:
            os.close(file)


def read_at(fd: int, name: str, limit: int) -> bytes:
    """The bytes of the regular file ``name`` below ``fd``, at most ``limit`` + 1 of them."""
    with opened_file(fd, name) as (file, _, _):
        chunks, left = [], limit + 1
        while left > 0 and (chunk := os.read(file, min(left, 1 << 20))):
            chunks.append(chunk)
            left -= len(chunk)
        return b"".join(chunks)


def same_file(file: int, holder: int, leaf: str) -> bool:
    """Whether ``leaf`` in ``holder`` is still the file open as ``file``."""
    now = os.stat(leaf, dir_fd=holder, follow_symlinks=False)
    return os.path.samestat(now, os.fstat(file))


def walk(fd: int) -> list[tuple[str, int]]:
    """Every path below ``fd`` with its mode (a link's own), links never followed."""
    found = []
    for folder, folders, files, here in os.fwalk(".", dir_fd=fd, follow_symlinks=False):
        for name in (*folders, *files):
            relative = os.path.normpath(os.path.join(folder, name))
            found.append((relative, os.stat(name, dir_fd=here, follow_symlinks=False).st_mode))
    return sorted(found)

"""Swapping a finished output folder in for the old one: one atomic exchange of names (two
renames where the file system has none), under a lock of the parent folder, with SIGINT and
SIGTERM held off until it is done."""

import contextlib
import ctypes
import errno
import fcntl
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def parent_lock(parent: Path) -> Iterator[None]:
    """An exclusive lock of the folder ``parent`` (no file is left behind)."""
    fd = os.open(parent, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def interrupts_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block is done, then reach the handler they would have
    reached. (Blocking them in this thread is not enough: with other threads, such as
    OpenBLAS's, the kernel hands a signal to one of those, and Python runs its handler in the
    main thread all the same.) Off the main thread, where no handler can be set, as is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []

    def note(signum: int, frame: object) -> None:
        arrived.append(signum)

    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if arrived:
            first = signal.Signals(arrived[0])
            handler = previous[first]
            if callable(handler):
                handler(first, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(first)


_RENAME_NOREPLACE = 1
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2(src_fd: int, src: Path | str, dst: Path, flags: int) -> bool:
    """``renameat2(src_fd, src, AT_FDCWD, dst, flags)``; False where the system cannot."""
    libc = ctypes.CDLL(None, use_errno=True)  # the C library this process already runs on
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    if renameat2(src_fd, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(dst))


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names ``a`` and ``b`` in one step; False where the system cannot."""
    return _renameat2(_AT_FDCWD, a, b, _RENAME_EXCHANGE)


def move_unless_taken(fd: int, name: str, dst: Path) -> None:
    """Move ``name`` of the folder open as ``fd`` to ``dst`` unless something is there (then
    FileExistsError): never over a file written there between a look and the move."""
    if not _renameat2(fd, name, dst, _RENAME_NOREPLACE):
        if os.path.lexists(dst):
            raise FileExistsError(errno.EEXIST, os.strerror(errno.EEXIST), str(dst))
        os.rename(name, dst, src_dir_fd=fd)


def swap_in(staging: Path, out: Path) -> Path | None:
    """Put ``staging`` at ``out``; the old output's new place (to delete), or None."""
    if not out.exists():
        os.rename(staging, out)
        return None
    if _exchange(staging, out):
        return staging
    old = staging.with_name(staging.name + "-old")
    os.rename(out, old)
    os.rename(staging, out)
    return old

"""Writing a command's output folder all or nothing, without ever deleting what it did not write.

Rules (see the README, *Output folders*):

- A folder that ``formation`` wrote holds a manifest, ``.formation-output.json``: the command
  that wrote it and every file it wrote, each with its size and SHA-256. Only a file that still
  matches its record is ever deleted; one changed since is the user's (the folder is refused).
- A missing or empty ``--out`` is written. An existing folder that holds a previous output of
  the same command is replaced; one of another ``formation`` command only with ``force``; any
  other folder (a file in it that the manifest does not list, or no manifest) never.
- The new output is written in a staging folder beside ``out`` and swapped in by one atomic
  exchange of names (``renameat2(RENAME_EXCHANGE)``, or two renames where the file system has
  no exchange), with interrupts held off; the old output is deleted only after that. An
  interrupt at any moment leaves the old or the new output complete.
- Runs into one folder take turns on a lock of the parent folder, so both succeed.
- Staging folders of runs that were killed are deleted by the next run into the same place.
"""

import contextlib
import ctypes
import enum
import errno
import fcntl
import json
import os
import secrets
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from formation.control.engine.compiler import process_alive
from formation.interrupts import raise_if_interrupted
from formation.scenarios.report.records import changed, inside, matches, record
from formation.scenarios.spec.errors import ScenarioError, shown

MANIFEST = ".formation-output.json"
_STAGING = ".formation-staging"


class Command(enum.Enum):
    """The ``formation`` command that wrote an output folder."""

    RUN = "run"
    PLAN = "plan"
    CODEGEN = "codegen"
    COMPARE = "compare"
    SWEEP = "sweep"
    ANALYZE = "analyze"


def _refuse(out: Path, message: str) -> ScenarioError:
    text = str(out)
    if not text.isprintable() or len(text) > 120:
        text = shown(text)
    return ScenarioError(f"--out {text}", "", message)


def _files(folder: Path) -> list[str]:
    return sorted(
        str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() or p.is_symlink()
    )


def _manifest(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(data, dict)
        and isinstance(data.get("files"), list)
        and all(inside(f) for f in data["files"])
        and isinstance(data.get("records", {}), dict)
    )
    return data if ok else None


NAME_MAX = 255
"""Bytes in one name of a path (Linux's, and most file systems')."""


def _check_names(out: Path) -> None:
    """Refuse a path with a name too long for a file system (its staging name included)."""
    long = [p for p in out.parts if len(os.fsencode(p)) + len(_STAGING) + 32 > NAME_MAX]
    if long:
        raise _refuse(
            out, f"has a name longer than {NAME_MAX - len(_STAGING) - 32} bytes ({shown(long[0])})"
        )


def _check_place(out: Path) -> None:
    """Refuse, before any work, an ``out`` that cannot be made: a file or a broken link on the
    way, or a place where no folder can be made (tried with a probe folder, removed at once)."""
    ancestor = out.parent
    while not ancestor.exists():
        if ancestor.is_symlink():
            raise _refuse(out, f"{ancestor} is a broken or looping symbolic link")
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise _refuse(out, f"{ancestor} is not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".formation-probe-", dir=ancestor))
    except OSError as e:
        raise _refuse(out, f"no folder can be made in {ancestor}: {e.strerror}") from None


def _foreign(out: Path, written: set[str]) -> list[str]:
    """What in ``out`` the manifest does not account for: anything but the regular files and
    symbolic links it lists and the folders that hold them (a folder of the user's, a FIFO, a
    socket, a device), in path order."""
    holders: set[str] = set()
    for name in written:
        holders.update(str(p) for p in Path(name).parents if str(p) != ".")
    found = []
    for folder, folders, files in os.walk(out, followlinks=False):
        for name in (*folders, *files):
            path = Path(folder) / name
            relative = str(path.relative_to(out))
            mode = path.lstat().st_mode
            if stat.S_ISDIR(mode):
                ours = relative in holders
            else:
                ours = relative in written and (stat.S_ISREG(mode) or stat.S_ISLNK(mode))
            if not ours:
                found.append(relative)
    return sorted(found)


def _check_records(out: Path, manifest: dict[str, Any]) -> None:
    """Refuse an old output whose files are no longer what formation wrote."""
    if "records" not in manifest:
        raise _refuse(
            out,
            "was written by an older formation that kept no file hashes; delete it or choose "
            "another folder",
        )
    edited = changed(out, manifest)
    if edited:
        raise _refuse(
            out, f"holds {edited[0]!r}, changed since formation wrote it; nothing was changed"
        )


def check_target(
    out: Path, command: Command, force: bool = False, built: tuple[str, ...] = ()
) -> None:
    """Refuse (ScenarioError) an ``out`` that this command must not replace; with ``force``,
    the files ``built`` from an output of this command (by its Makefile) go with it. Checked
    under the lock that a run swapping its output in holds: unlocked, the check could read
    one run's manifest and the next run's files, and refuse them as changed."""
    with contextlib.ExitStack() as held:
        with contextlib.suppress(OSError):  # no parent yet, or one that cannot be opened
            held.enter_context(_lock(Path(os.path.abspath(out)).parent))
        _check_target(out, command, force, built)


def _check_target(out: Path, command: Command, force: bool, built: tuple[str, ...]) -> None:
    _check_names(out)
    if out.is_symlink():
        raise _refuse(out, "is a symbolic link; give the folder itself")
    if not out.exists():
        _check_place(out)
        return
    if not out.is_dir():
        raise _refuse(out, "exists and is not a folder")
    try:
        empty = not any(out.iterdir())
    except OSError as e:
        raise _refuse(out, f"cannot be read: {e.strerror}") from None
    if empty:
        return
    manifest = _manifest(out)
    if manifest is None:  # refused before walking it: `--out ~` must not read a whole home
        raise _refuse(
            out, "exists and was not written by formation; nothing was changed (choose another)"
        )
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise _refuse(out, "is the working folder or holds it; nothing was changed")
    written = {str(f) for f in manifest["files"]} | {MANIFEST}
    try:
        foreign = _foreign(out, written)
    except OSError as e:
        raise _refuse(out, f"cannot be read: {e.strerror}") from None
    ours = manifest.get("command") == command.value
    made = [f for f in foreign if ours and f in built and (out / f).is_file()]
    if made and not force:
        raise _refuse(out, f"holds {made[0]!r}, which its Makefile built; --force regenerates it")
    foreign = [f for f in foreign if f not in made]
    if foreign:
        raise _refuse(out, f"holds {foreign[0]!r}, which formation did not write; nothing changed")
    _check_records(out, manifest)
    if manifest.get("command") != command.value and not force:
        raise _refuse(
            out,
            f"holds the output of `formation {manifest.get('command')}`; "
            "--force replaces it, or choose another folder",
        )


def _clean_stale(parent: Path, name: str) -> None:
    """Delete staging folders beside ``out`` of runs that died (their process is gone): by
    their manifest, or an empty one (killed before its manifest was written, or after the last
    file of an old output and its manifest were deleted, or while writing its first manifest).
    """
    for folder in parent.glob(f".{name}{_STAGING}-*"):
        stem = folder.name.removesuffix("-old")
        pid_text = stem.rsplit("-", 2)[-2]
        if not pid_text.isdigit() or process_alive(int(pid_text)):
            continue
        if _manifest(folder) is not None:
            _remove_output(folder)
            continue
        with contextlib.suppress(OSError):  # anything else in it: not ours to know, kept
            for name in os.listdir(folder):  # a manifest being written when it was killed
                if name.startswith(f".{MANIFEST}.part-"):
                    (folder / name).unlink()
            folder.rmdir()


def _remove_output(folder: Path, into: Path | None = None, also: tuple[str, ...] = ()) -> None:
    """Delete an output folder of ours: a staging folder whole; an old output only what its
    manifest lists (and ``also``), its manifest last, so one killed midway still has it. What
    else is there (a file written into the old output while the new one was swapped in) moves
    ``into`` the new output where its name is free; anything left keeps the folder."""
    manifest = _manifest(folder)
    if manifest is None:
        return
    if manifest.get("staging"):
        shutil.rmtree(folder, ignore_errors=True)
        return
    listed = {str(f) for f in manifest["files"]} | set(also)
    with contextlib.suppress(OSError):
        foreign = {Path(f).parts[0] for f in _foreign(folder, listed | {MANIFEST})}
        for name in sorted(foreign - {Path(f).parts[0] for f in listed}):
            if into is not None and not os.path.lexists(into / name):
                os.rename(folder / name, into / name)
        extra = set(also)
        for name in sorted(listed, key=lambda f: -len(Path(f).parts)):
            path = folder / name
            if matches(folder, name, manifest) or (name in extra and path.is_file()):
                path.unlink()
        for holder in sorted({str(p) for f in listed for p in Path(f).parents}, reverse=True):
            place = folder / holder
            if (
                holder != "."
                and place.is_dir()
                and not place.is_symlink()
                and not any(place.iterdir())
            ):
                (folder / holder).rmdir()
        if any(p.name != MANIFEST for p in folder.iterdir()):
            return  # something of the user's is still here: the folder stays
        (folder / MANIFEST).unlink()
        folder.rmdir()


@contextlib.contextmanager
def _lock(parent: Path) -> Iterator[None]:
    """An exclusive lock of the folder ``parent`` (no file is left behind)."""
    fd = os.open(parent, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


@contextlib.contextmanager
def _interrupts_held() -> Iterator[None]:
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


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the names ``a`` and ``b`` in one step; False where the system cannot."""
    libc = ctypes.CDLL(None, use_errno=True)  # the C library this process already runs on
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    done = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if done == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _swap_in(staging: Path, out: Path) -> Path | None:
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


def write_folder(
    out: Path,
    write: Callable[[Path], None],
    command: Command,
    *,
    force: bool = False,
    built: tuple[str, ...] = (),
) -> None:
    """Run ``write`` on a staging folder beside ``out`` that then replaces ``out``: all or
    nothing, never deleting a file that ``formation`` did not write (ScenarioError, exit 2),
    but for what it ``built`` from that output, with ``force`` (see :func:`check_target`)."""
    out = Path(os.path.abspath(out))
    check_target(out, command, force, built)
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        _clean_stale(parent, out.name)
    except OSError as e:
        raise _refuse(out, f"cannot write there: {e.strerror}") from None
    staging = parent / f".{out.name}{_STAGING}-{os.getpid()}-{secrets.token_hex(4)}"
    old: Path | None = None
    try:
        staging.mkdir()  # inside: an interrupt just after it still cleans it up
        write_json(staging / MANIFEST, {"command": command.value, "files": [], "staging": True})
        write(staging)
        files = [f for f in _files(staging) if f != MANIFEST]
        records = {f: record(staging / f) for f in files}
        write_json(
            staging / MANIFEST, {"command": command.value, "files": files, "records": records}
        )
        raise_if_interrupted()  # one swallowed inside a library call: keep the old output
        with _interrupts_held(), _lock(parent):
            _check_target(out, command, force, built)  # again: another run may have written it
            old = _swap_in(staging, out)
    except OSError as e:
        raise _refuse(out, f"cannot write there: {e.strerror}") from None
    finally:
        # Interrupts wait for the clean-up too: one in the middle of it (it hashes every file
        # before deleting it) left the old output's remains beside the new one.
        with _interrupts_held():
            if old is not None:  # the old output, swapped out (under the staging name, or -old)
                if old.exists():
                    _remove_output(old, into=out, also=built if force else ())
            elif staging.exists():  # not swapped in: the new output, never shown, ours whole
                shutil.rmtree(staging, ignore_errors=True)  # (its manifest may be unwritten)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Strict JSON (a NaN or infinity is a bug, never written: ValueError), written whole or
    not at all: a process killed while writing leaves the old file, never a truncated one."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    part = path.with_name(f".{path.name}.part-{os.getpid()}")
    try:
        part.write_text(text, encoding="utf-8")
        os.replace(part, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            part.unlink()

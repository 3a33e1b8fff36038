"""Writing a command's output folder all or nothing, without ever deleting what it did not write.

Rules (see the README, *Output folders*):

- A folder that ``formation`` wrote holds a manifest, ``.formation-output.json``: the command
  that wrote it, its scenario, and every file it wrote, each with its size and SHA-256. Only a
  file that still matches its record is ever deleted; one changed since is the user's (the
  folder is refused).
- Nothing is deleted through a symbolic link (:mod:`~formation.scenarios.report.opened`):
  formation writes none, so an old output holding one is refused, and a link of a staging
  folder's name is left alone.
- A missing or empty ``--out`` is written. An existing folder that holds a previous output of
  the same command and scenario is replaced; one of another ``formation`` command or scenario
  only with ``force``; any other folder (a file in it that the manifest does not list, or no
  manifest) never.
- The new output is written in a staging folder beside ``out`` and swapped in by one atomic
  exchange of names (``renameat2(RENAME_EXCHANGE)``, or two renames where the file system has
  no exchange), with interrupts held off; the old output is deleted only after that. An
  interrupt at any moment leaves the old or the new output complete.
- Runs into one folder take turns on a lock of the parent folder, so both succeed.
- Staging folders of runs that were killed are deleted by the next run into the same place.
"""

import contextlib
import enum
import json
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formation.control.engine.compiler import process_alive
from formation.interrupts import raise_if_interrupted
from formation.scenarios.report.opened import lstat_at, opened_folder, parent_of, read_at, walk
from formation.scenarios.report.records import changed, inside, record, unlink_if_matches
from formation.scenarios.report.swap import (
    interrupts_held,
    move_unless_taken,
    parent_lock,
    swap_in,
)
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


_MANIFEST_BYTES = 1 << 26


def _manifest(folder: Path) -> dict[str, Any] | None:
    try:
        with opened_folder(folder) as fd:
            return _manifest_at(fd)
    except OSError:
        return None


def _manifest_at(fd: int) -> dict[str, Any] | None:
    """The manifest of the folder open as ``fd``: never one that is a link, or beyond one."""
    try:
        text = read_at(fd, MANIFEST, _MANIFEST_BYTES)
        data = json.loads(text.decode("utf-8")) if len(text) <= _MANIFEST_BYTES else None
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(data, dict)
        and isinstance(data.get("files"), list)
        and all(inside(f) for f in data["files"])
        and isinstance(data.get("records", {}), dict)
        and isinstance(data.get("scenario"), str | None)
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


def _foreign(fd: int, written: set[str]) -> tuple[list[str], list[str]]:
    """What in the folder open as ``fd`` the manifest does not account for (anything but the
    regular files it lists and the folders that hold them: a folder of the user's, a FIFO, a
    socket, a device), and its symbolic links, listed or not: never formation's."""
    holders: set[str] = set()
    for name in written:
        holders.update(str(p) for p in Path(name).parents if str(p) != ".")
    found, links = [], []
    for relative, mode in walk(fd):
        if stat.S_ISLNK(mode):
            links.append(relative)
            continue
        ours = relative in holders if stat.S_ISDIR(mode) else relative in written
        if not ours or not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
            found.append(relative)
    return found, links


def _check_records(out: Path, fd: int, manifest: dict[str, Any]) -> None:
    """Refuse an old output whose files are no longer what formation wrote."""
    if "records" not in manifest:
        raise _refuse(
            out,
            "was written by an older formation that kept no file hashes; delete it or choose "
            "another folder",
        )
    edited = changed(fd, manifest)
    if edited:
        raise _refuse(
            out,
            f"holds {edited[0]!r}, changed since formation wrote it: an edited file is yours, "
            "never deleted, even with --force; nothing was changed (move the file out of the "
            "folder, or choose another --out)",
        )


def check_target(
    out: Path,
    command: Command,
    force: bool = False,
    built: tuple[str, ...] = (),
    *,
    scenario: str | None = None,
) -> None:
    """Refuse (ScenarioError) an ``out`` that this command must not replace (one of another
    command, or of another ``scenario``, only with ``force``); with ``force``, the files
    ``built`` from an output of this command (by its Makefile) go with it. Checked under the
    lock that a run swapping its output in holds: unlocked, the check could read one run's
    manifest and the next run's files, and refuse them as changed."""
    with contextlib.ExitStack() as held:
        with contextlib.suppress(OSError):  # no parent yet, or one that cannot be opened
            held.enter_context(parent_lock(Path(os.path.abspath(out)).parent))
        _check_target(out, command, force, built, scenario)


def _check_target(
    out: Path, command: Command, force: bool, built: tuple[str, ...], scenario: str | None
) -> None:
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
    try:
        with opened_folder(out) as fd:
            _check_files(out, fd, manifest, command, force, built)
    except OSError as e:
        raise _refuse(out, f"cannot be read: {e.strerror}") from None
    if manifest.get("command") != command.value and not force:
        raise _refuse(
            out,
            f"holds the output of `formation {manifest.get('command')}`; "
            "--force replaces it, or choose another folder",
        )
    other = manifest.get("scenario")
    if None not in (other, scenario) and other != scenario and not force:
        raise _refuse(
            out,
            f"holds the results of scenario {shown(other)}; --force replaces them, or choose "
            "another folder",
        )


def _check_files(
    out: Path,
    fd: int,
    manifest: dict[str, Any],
    command: Command,
    force: bool,
    built: tuple[str, ...],
) -> None:
    """Refuse an old output holding a link, a file it does not list, or one since changed."""
    foreign, links = _foreign(fd, {str(f) for f in manifest["files"]} | {MANIFEST})
    if links:
        raise _refuse(
            out,
            f"holds the symbolic link {shown(links[0])}; formation writes none and deletes "
            "nothing through one (nothing changed)",
        )
    ours = manifest.get("command") == command.value
    made = [f for f in foreign if ours and f in built and stat.S_ISREG(_mode(fd, f))]
    if made and not force:
        raise _refuse(out, f"holds {made[0]!r}, which its Makefile built; --force regenerates it")
    foreign = [f for f in foreign if f not in made]
    if foreign:
        raise _refuse(
            out,
            f"holds {foreign[0]!r}, which formation did not write and never deletes, even with "
            "--force; nothing changed (move it out of the folder, or choose another --out)",
        )
    _check_records(out, fd, manifest)


def _mode(fd: int, name: str) -> int:
    """The mode of ``name`` below ``fd`` as it is (a link's own; 0 if it is not there)."""
    found = lstat_at(fd, name)
    return 0 if found is None else found.st_mode


def _clean_stale(parent: Path, name: str) -> None:
    """Delete staging folders beside ``out`` of runs that died (their process is gone): by
    their manifest, or an empty one (killed before its manifest was written, or after the last
    file of an old output and its manifest were deleted, or while writing its first manifest).
    A link or a file of a staging folder's name is not formation's (it makes only folders):
    left as it is, never followed."""
    for folder in parent.glob(f".{name}{_STAGING}-*"):
        stem = folder.name.removesuffix("-old")
        pid_text = stem.rsplit("-", 2)[-2]
        if not pid_text.isdigit() or process_alive(int(pid_text)):
            continue
        with contextlib.suppress(OSError):  # a link, or anything else in it: not ours, kept
            with opened_folder(folder) as fd:
                if _manifest_at(fd) is not None:
                    _remove_output(folder)
                    continue
                for part in os.listdir(fd):  # a manifest being written when it was killed
                    if part.startswith(f".{MANIFEST}.part-"):
                        os.unlink(part, dir_fd=fd)
            folder.rmdir()


def _remove_output(folder: Path, into: Path | None = None, also: tuple[str, ...] = ()) -> None:
    """Delete an output folder of ours, as opened (never through a link): a staging folder
    whole; an old output only what its manifest lists (and ``also``), its manifest last, so
    one killed midway still has it. What else is there (a file written into the old output
    while the new one was swapped in) moves ``into`` the new output where its name is free;
    anything left keeps the folder."""
    with contextlib.suppress(OSError), opened_folder(folder) as fd:
        manifest = _manifest_at(fd)
        if manifest is None:
            return
        if manifest.get("staging"):
            shutil.rmtree(folder, ignore_errors=True)  # it deletes a link, never follows one
            return
        listed = {str(f) for f in manifest["files"]} | set(also)
        found, links = _foreign(fd, listed | {MANIFEST})
        for name in sorted({Path(f).parts[0] for f in (*found, *links)} - _tops(listed)):
            if into is not None:
                with contextlib.suppress(FileExistsError):  # its name is taken: it stays here
                    move_unless_taken(fd, name, into / name)
        extra = set(also)
        for name in sorted(listed, key=lambda f: -len(Path(f).parts)):
            if not unlink_if_matches(fd, name, manifest) and name in extra:
                _unlink_regular(fd, name)
        for holder in sorted({str(p) for f in listed for p in Path(f).parents}, reverse=True):
            if holder != ".":
                with contextlib.suppress(OSError), parent_of(fd, holder) as (place, leaf):
                    os.rmdir(leaf, dir_fd=place)  # only an empty folder, never a link
        if any(p != MANIFEST for p in os.listdir(fd)):
            return  # something of the user's is still here: the folder stays
        os.unlink(MANIFEST, dir_fd=fd)
        folder.rmdir()


def _tops(names: set[str]) -> set[str]:
    return {Path(f).parts[0] for f in names}


def _unlink_regular(fd: int, name: str) -> None:
    """Delete ``name`` below ``fd`` if it is a regular file, reached through no link."""
    with contextlib.suppress(OSError), parent_of(fd, name) as (holder, leaf):
        if stat.S_ISREG(os.stat(leaf, dir_fd=holder, follow_symlinks=False).st_mode):
            os.unlink(leaf, dir_fd=holder)


def write_folder(
    out: Path,
    write: Callable[[Path], None],
    command: Command,
    *,
    force: bool = False,
    built: tuple[str, ...] = (),
    scenario: str | None = None,
) -> None:
    """Run ``write`` on a staging folder beside ``out`` that then replaces ``out``: all or
    nothing, never deleting a file that ``formation`` did not write (ScenarioError, exit 2),
    but for what it ``built`` from that output, with ``force`` (see :func:`check_target`)."""
    out = Path(os.path.abspath(out))
    check_target(out, command, force, built, scenario=scenario)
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
        head = {"command": command.value, "scenario": scenario}
        write_json(staging / MANIFEST, {**head, "files": [], "staging": True})
        write(staging)
        files = [f for f in _files(staging) if f != MANIFEST]
        records = {f: record(staging / f) for f in files}
        write_json(staging / MANIFEST, {**head, "files": files, "records": records})
        raise_if_interrupted()  # one swallowed inside a library call: keep the old output
        with interrupts_held(), parent_lock(parent):
            # Again: another run may have written it since.
            _check_target(out, command, force, built, scenario)
            old = swap_in(staging, out)
    except OSError as e:
        raise _refuse(out, f"cannot write there: {e.strerror}") from None
    finally:
        # Interrupts wait for the clean-up too: one in the middle of it (it hashes every file
        # before deleting it) left the old output's remains beside the new one.
        with interrupts_held():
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

"""The records of an output folder's manifest: each file formation wrote, with its size and
SHA-256, so that only a file that is still what formation wrote is ever deleted."""

import hashlib
import os
from pathlib import Path
from typing import Any

from formation.scenarios.report.opened import lstat_at, opened_file, same_file


def inside(name: object) -> bool:
    """Whether a manifest's entry names a path inside its folder (no ``..``, not absolute)."""
    if not isinstance(name, str) or not name or name.startswith("/"):
        return False
    return ".." not in Path(name).parts


def record(path: Path) -> list[int | str]:
    """``[size, sha256]`` of a regular file; ``[-1, sha256 of its target]`` of a link."""
    if path.is_symlink():
        return [-1, hashlib.sha256(os.fsencode(os.readlink(path))).hexdigest()]
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return [path.lstat().st_size, digest.hexdigest()]


def _recorded(manifest: dict[str, Any], name: str) -> tuple[int, str] | None:
    """``(size, sha256)`` the manifest recorded for the regular file ``name``, if any."""
    match manifest.get("records", {}).get(name):
        case [int(size), str(digest)] if size >= 0:
            return size, digest
    return None


def opened_match(fd: int, name: str, manifest: dict[str, Any]) -> bool:
    """Whether ``name`` below the folder open as ``fd`` is, as opened, a regular file with the
    size and SHA-256 the manifest recorded (never one beyond a link, nor a link, whatever its
    record; a manifest without records, or with a forged list, matches nothing)."""
    recorded = _recorded(manifest, name)
    if recorded is None:
        return False
    try:
        with opened_file(fd, name) as (file, _, _):
            return _digest(file, recorded[0]) == recorded[1]
    except OSError:
        return False


def unlink_if_matches(fd: int, name: str, manifest: dict[str, Any]) -> bool:
    """Delete ``name`` below ``fd`` if, as opened, it matches its record and is still the file
    opened when it is deleted; whether it was deleted."""
    recorded = _recorded(manifest, name)
    if recorded is None:
        return False
    try:
        with opened_file(fd, name) as (file, holder, leaf):
            if _digest(file, recorded[0]) != recorded[1] or not same_file(file, holder, leaf):
                return False
            os.unlink(leaf, dir_fd=holder)
            return True
    except OSError:
        return False


def _digest(file: int, size: int) -> str | None:
    """The SHA-256 of the open file, or None if its size is not ``size``."""
    if os.fstat(file).st_size != size:
        return None
    digest = hashlib.sha256()
    while block := os.read(file, 1 << 20):
        digest.update(block)
    return digest.hexdigest()


def changed(fd: int, manifest: dict[str, Any]) -> list[str]:
    """The listed files present below ``fd`` that no longer match their records."""
    listed = [str(f) for f in manifest["files"]]
    return [f for f in listed if _present(fd, f) and not opened_match(fd, f, manifest)]


def _present(fd: int, name: str) -> bool:
    try:
        return lstat_at(fd, name) is not None
    except OSError:  # beyond a link or a file: there, and not what formation wrote
        return True

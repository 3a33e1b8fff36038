"""The records of an output folder's manifest: each file formation wrote, with its size and
SHA-256, so that only a file that is still what formation wrote is ever deleted."""

import hashlib
import os
import stat
from pathlib import Path
from typing import Any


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


def matches(folder: Path, name: str, manifest: dict[str, Any]) -> bool:
    """Whether ``name`` in ``folder`` is still the file the manifest recorded (a manifest
    without records, or with a forged list, matches nothing)."""
    recorded = manifest.get("records", {}).get(name)
    path = folder / name
    try:
        if not (path.is_symlink() or stat.S_ISREG(path.lstat().st_mode)):
            return False
        if recorded is None or (path.lstat().st_size != recorded[0] and recorded[0] != -1):
            return False
        return record(path) == list(recorded)
    except (OSError, TypeError, IndexError):
        return False


def changed(folder: Path, manifest: dict[str, Any]) -> list[str]:
    """The listed files present in ``folder`` that no longer match their records."""
    listed = [str(f) for f in manifest["files"]]
    return [f for f in listed if os.path.lexists(folder / f) and not matches(folder, f, manifest)]

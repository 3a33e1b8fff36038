"""Writing a run's outputs all or nothing."""

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from formation.scenarios.errors import ScenarioError


def write_folder(out: Path, write: Callable[[Path], None]) -> None:
    """Run ``write`` on a temporary folder beside ``out`` that then replaces ``out``: all or
    nothing."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(str(out), "", "exists and is not a folder")
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as e:
        raise ScenarioError(str(out), "", f"cannot write: {e.strerror}") from None
    try:
        write(staging)
        if out.exists():
            shutil.rmtree(out)
        os.replace(staging, out)
    finally:
        if staging.exists():
            shutil.rmtree(staging)


def write_json(path: Path, data: dict[str, Any]) -> None:
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")

"""A replay checks its recording whole before any follower steps, and says how far its commands
are from the rollout's: a ``measurements.bin`` not as written (bytes after it, doubled, flipped,
a NaN, another scenario's, cut short) exits 2 with one line; commands beyond the bound exit 1."""

import shutil
import subprocess
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from replay_tools import Objects, commands, export, reported

from formation.control.engine.replay import FORMAT, HEADER

pytestmark = [
    pytest.mark.skipif(shutil.which("make") is None, reason="needs make"),
    pytest.mark.xdist_group("replay"),
]


@pytest.fixture(scope="module")
def replay_folder(tmp_path_factory) -> Path:
    """lines_and_arcs' replay, built: its ``replay`` and ``measurements.bin``."""
    out = export(tmp_path_factory.mktemp("replay"), "lines_and_arcs")
    Objects().make_replay(out)
    return out


def _rows(data: bytes) -> np.ndarray:
    head = HEADER.unpack_from(data)
    return np.frombuffer(data, "<f8", offset=HEADER.size).reshape(head[2], head[5]).copy()


def _rewritten(data: bytes, change: Callable[[np.ndarray], None]) -> bytes:
    """``data`` with its rows changed, its checksum made to match."""
    rows = _rows(data)
    change(rows)
    payload = rows.astype("<f8").tobytes()
    return HEADER.pack(*HEADER.unpack_from(data)[:-1], zlib.crc32(payload)) + payload


def _flipped(data: bytes, at: int) -> bytes:
    return data[:at] + bytes([data[at] ^ 0x10]) + data[at + 1 :]


def _nan(rows: np.ndarray) -> None:
    rows[3, 7] = np.nan


CORRUPTIONS: dict[str, tuple[Callable[[bytes], bytes], str]] = {
    "trailing garbage": (lambda d: d + b"garbage\n", "runs on past its"),
    "doubled": (lambda d: d + d, "runs on past its"),
    "one more row": (lambda d: d + d[-8 * _rows(d).shape[1] :], "runs on past its"),
    "a byte flipped in a row": (lambda d: _flipped(d, len(d) // 2), "is corrupted"),
    "a byte flipped in the checksum": (lambda d: _flipped(d, HEADER.size - 1), "is corrupted"),
    "a NaN": (lambda d: d[:200] + np.array([np.nan]).tobytes() + d[208:], "is corrupted"),
    "a NaN with its checksum": (lambda d: _rewritten(d, _nan), "non-finite number (tick 3"),
    "an infinity with its checksum": (
        lambda d: _rewritten(d, lambda r: r.__setitem__((0, 0), np.inf)),
        "non-finite number (tick 0, value 0)",
    ),
    "a tick short": (lambda d: d[: -8 * _rows(d).shape[1]], "ends at tick"),
    "truncated in a row": (lambda d: d[:-3], "ends at tick"),
    "another scenario's size": (lambda d: _flipped(d, 12), "write both with one codegen"),
    "another format": (lambda d: d[:8] + bytes([FORMAT + 1]) + d[9:], f"is format {FORMAT + 1}"),
    "the rows alone": (lambda d: d[HEADER.size :], "is not a formation replay recording"),
    "a header only": (lambda d: d[: HEADER.size], "ends at tick 0"),
    "empty": (lambda d: b"", "has no header"),
}


@pytest.mark.parametrize("corruption", sorted(CORRUPTIONS))
def test_a_recording_not_as_written_is_refused_in_one_line(tmp_path, replay_folder, corruption):
    """Checked whole before any follower steps: exit 2, one line, no commands.csv."""
    change, reason = CORRUPTIONS[corruption]
    shutil.copy(replay_folder / "replay", tmp_path)
    (tmp_path / "measurements.bin").write_bytes(
        change((replay_folder / "measurements.bin").read_bytes())
    )
    done = subprocess.run(["./replay"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert done.stderr.startswith("replay: measurements.bin ") and reason in done.stderr
    assert done.stderr.count("\n") == 1 and done.stdout == ""
    assert not (tmp_path / "commands.csv").exists()


def test_commands_beyond_the_bound_exit_1_saying_how_far(tmp_path, replay_folder):
    """The rollout's command of one follower at one tick moved by 1 µm/s: the replay commands
    what it did, and says it is 1e-6 from what was expected."""
    shutil.copy(replay_folder / "replay", tmp_path)
    data = (replay_folder / "measurements.bin").read_bytes()
    width = _rows(data).shape[1]

    def moved(rows: np.ndarray) -> None:
        rows[40, width - 2] += 1e-6  # the last follower's v

    (tmp_path / "measurements.bin").write_bytes(_rewritten(data, moved))
    done = subprocess.run(["./replay"], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert done.stdout == "" and done.stderr.count("\n") == 1
    name, rows, largest, bound, beyond = reported(done.stderr)
    assert (name, bound, beyond) == ("commands.csv", 0.0, True)
    assert largest == pytest.approx(1e-6, rel=1e-2)
    assert rows == len(commands(tmp_path / "commands.csv")[0])

"""docs/generated-c.md's embedded tables are measured (benchmarks/results/embedded.json), and
only of the controller ``formation codegen`` exports today: the results file holds the hash of
the source it measured."""

import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import embedded  # noqa: E402


def test_the_embedded_results_measured_todays_export():
    """The table said 13,272 B of text for l_psi_switch_stop, measured before the safety filter
    joined the export (113,576 B since). If this fails, the C changed after the measurement:
    refresh it with embedded.REFRESH (the integrator's step, after the merges; it needs
    arm-none-eabi-gcc and qemu-system-arm), then python docs/embedded_table.py for the rows."""
    measured = json.loads((ROOT / "benchmarks" / "results" / "embedded.json").read_text())
    stale = f"embedded.json measured another controller source: refresh with `{embedded.REFRESH}`"
    assert measured.get("source_sha256") == embedded.current_source_sha256(), stale


def test_the_hash_is_of_the_source_each_precision():
    """A change of either precision's header or source changes the hash."""
    with tempfile.TemporaryDirectory() as scratch:
        folders = {real: Path(scratch) / real for real in ("double", "float")}
        for real, folder in folders.items():
            folder.mkdir()
            for name in embedded.MEASURED:
                (folder / name).write_text(f"{real} {name}\n")
        first = embedded.source_sha256(folders)
        (folders["float"] / "formation_controller.c").write_text("changed\n")
        assert embedded.source_sha256(folders) != first

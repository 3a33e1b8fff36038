"""docs/robustness.md's sweep example and CSV columns: the table is the one the results file
holds (the command's own output, ``benchmarks/sweep_example.py``), printed by today's table code,
and every column ``sweep.csv`` has is named."""

import importlib.util
import json
import re
import sys
from pathlib import Path

from formation.scenarios.sweep.report import outcome_fields

ROOT = Path(__file__).resolve().parent.parent


def _generator():  # type: ignore[no-untyped-def]
    if str(ROOT / "docs") not in sys.path:  # its sibling, measured, as when it runs
        sys.path.insert(0, str(ROOT / "docs"))
    spec = importlib.util.spec_from_file_location(
        "sweep_example_table", ROOT / "docs/sweep_example_table.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_pages_sweep_example_is_the_results_files():
    """It quoted hand-written, stale medians, gaps, labels and a time."""
    from formation.scenarios.sweep.report import table_lines

    made = _generator()
    example = json.loads(made.RESULTS.read_text())
    assert made.page_block(made.PAGE.read_text()) == made.block(example)
    header, *rows = example["table"]
    assert header.split() == table_lines([])[0].split()  # a changed table: rerun the benchmark
    assert len(rows) == 3 and all(r.startswith("sensing.noise_l=") for r in rows)


def test_every_csv_column_is_named_on_the_page():
    """The page's list of sweep.csv's columns lacked ``leader_cost``."""
    text = (ROOT / "docs" / "robustness.md").read_text()
    named = set(re.findall(r"`(\w+)`", text[text.index("**Sweeps.**") :]))
    assert {"seed", *outcome_fields()} - named == set()

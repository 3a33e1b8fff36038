"""Numbers quoted in the docs are the ones their results files hold."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs"))

import embedded_table  # noqa: E402


def test_the_embedded_controllers_table_is_its_benchmarks():
    result = json.loads(embedded_table.RESULTS.read_text())
    page = (ROOT / "docs" / "generated-c.md").read_text()
    for row in embedded_table.rows(result):
        assert row in page.splitlines(), row
    assert result["double"]["host"]["max_abs_difference"] == 0.0
    assert result["double"]["arm"]["max_abs_difference"] <= 1e-9

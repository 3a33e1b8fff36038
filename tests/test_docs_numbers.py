"""Numbers quoted in the docs are the ones their results files hold."""

import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs"))

import embedded_table  # noqa: E402

from formation.control.engine.replay import Target, replay_bound  # noqa: E402


def test_the_embedded_controllers_table_is_its_benchmarks():
    result = json.loads(embedded_table.RESULTS.read_text())
    page = (ROOT / "docs" / "generated-c.md").read_text()
    for row in embedded_table.rows(result):
        assert row in page.splitlines(), row
    assert result["double"]["host"]["max_abs_difference"] == 0.0
    bound = replay_bound("double", Target.CORTEX_M4F)
    assert result["double"]["arm"]["max_abs_difference"] <= bound


def test_the_readme_measured_section_is_its_results_files():
    import measured

    assert measured.readme_section(measured.README.read_text()) == measured.section()


def test_the_compare_table_of_the_planner_page_is_compare_json():
    import measured

    page = measured.PLANNER.read_text()
    assert measured.between(page, measured.TABLE_BEGIN, measured.TABLE_END) == (
        measured.compare_table()
    )


def test_the_replanning_table_of_the_planner_page_is_replan_montecarlo_json():
    import measured

    page = measured.PLANNER.read_text()
    assert measured.between(page, measured.REPLAN_BEGIN, measured.REPLAN_END) == (
        measured.replan_table()
    )


def test_the_readme_sample_output_is_what_the_command_prints():
    import sample_output

    quoted = sample_output.readme_block(sample_output.README.read_text())
    made = sample_output.block(sample_output.run_output())
    assert sample_output.without_seconds(quoted) == sample_output.without_seconds(made)


QUOTE = re.compile(r"([-\d.,]+)<!-- (\w+\.json) ([\w.]+) (\S+) -->")
"""A quoted number in the docs, marked with the results file, key path and format it is
``format(value, spec)`` of: ``11.0<!-- replanning.json warm.median_s ms.1f -->`` (a spec that
starts with ``ms`` shows seconds as milliseconds)."""


def _value(data: object, path: str) -> float:
    for part in path.split("."):
        data = data[int(part)] if isinstance(data, list) else data[part]  # type: ignore[index]
    return float(data)  # type: ignore[arg-type]


def _quotes() -> list[tuple[str, str, str, str, str]]:
    found = []
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for quoted, file, path, spec in QUOTE.findall(page.read_text()):
            found.append((page.name, quoted, file, path, spec))
    return found


def test_every_marked_number_in_the_docs_is_its_results_file():
    quotes = _quotes()
    assert len(quotes) >= 8
    for page, quoted, file, path, spec in quotes:
        value = _value(json.loads((ROOT / "benchmarks" / "results" / file).read_text()), path)
        if spec.startswith("ms"):
            value, spec = 1e3 * value, spec[2:]
        assert quoted == format(value, spec), (page, file, path)


def test_the_sample_output_check_ignores_the_compile_line():
    """Whether ``formation run`` says it compiled the rollout depends on the compile cache,
    which other tests of the same session may have filled first: the README's block passed
    or failed by the order xdist ran the tests in."""
    import sample_output

    compiled = "formation: plan: x\nformation: compiled the rollout in 1.20 s\nformation: done\n"
    cached = "formation: plan: x\nformation: done\n"
    assert sample_output.without_seconds(compiled) == sample_output.without_seconds(cached)
    planner = "formation: compiled the planner's fatrop functions in 1.40 s\n" + cached
    assert sample_output.without_seconds(planner) == sample_output.without_seconds(cached)
    assert sample_output.without_seconds("a 0.25 s") == sample_output.without_seconds("a 9.5 s")


def test_the_suite_bullet_says_the_measured_duration():
    """How long the suite took is said from suite.json's numbers, in minutes."""
    import measured

    suite = {
        "command": "python -m pytest",
        "wall_s": 162.0,
        "cpu_s": 300.0,
        "cores": 2,
        "load_average_start": 0.3,
        "load_average_end": 1.5,
        "tests": {"passed": 1234, "skipped": 2},
    }
    bullet = measured.suite_bullet(suite)
    assert "`python -m pytest`, 1,234 tests" in bullet
    assert "takes 2.7 min, 5.0 min of CPU, on 2 cores at a load average of 0.3" in bullet


def test_the_readme_says_how_long_the_suite_takes():
    """Once benchmarks/suite_time.py has written suite.json, the README's Measured says it."""
    import measured

    if not (measured.RESULTS / measured.SUITE).exists():
        pytest.skip(
            "not measured yet: python benchmarks/suite_time.py --out "
            "benchmarks/results/suite.json && python docs/measured.py --write"
        )
    suite = json.loads((measured.RESULTS / measured.SUITE).read_text())
    bullet = measured.suite_bullet(suite)
    section = " ".join(measured.readme_section(measured.README.read_text()).split())
    assert bullet in section

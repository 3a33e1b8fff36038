"""What a run writes says what it ran, and the docs say what it writes: summary.json's loop and
limits against the scenario and the README's claim, every key of summary.json and every array
of trajectory.npz documented, and one name per law across the code, the docs and the CLI."""

import argparse
import dataclasses
import json
import re
import types
import typing
from pathlib import Path

import numpy as np
import pytest
from fixtures import SMALL_SCENARIO

from formation.control.model.formation import LLaw, LObstacleLaw, LPsiLaw, TrailLaw
from formation.control.model.modes import MODE_LABELS, Mode
from formation.scenarios import builtin_names, load_scenario, loads_scenario
from formation.scenarios.cli import main
from formation.scenarios.cli.arguments import parser
from formation.scenarios.plots.drawing import LAW_COLOURS
from formation.scenarios.report.summary import Limits, Loop, Summary
from formation.scenarios.spec.load import builtin_summary
from formation.scenarios.spec.sections import FOLLOWER_KEYS

ROOT = Path(__file__).parent.parent
README = ROOT / "README.md"
OUTPUTS = ROOT / "docs" / "scenarios.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
RENAMED = {"from_": "from"}
"""Fields that summary.json spells otherwise (``Summary.to_dict``)."""
PER_ROBOT = "<robot>"
"""How the docs write a robot's name as a key (``motion.<robot>.max_abs_v``)."""


@pytest.fixture(scope="module")
def obstacle_line(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``formation run obstacle_line --no-plots``'s folder: R2 and R4 switch near the disc."""
    out = tmp_path_factory.mktemp("outputs") / "obstacle_line"
    assert main(["run", "obstacle_line", "--out", str(out), "--no-plots"]) == 0
    return out


def test_summary_says_the_rate_step_duration_and_limits_it_ran_at(obstacle_line):
    summary = json.loads((obstacle_line / "summary.json").read_text())
    scenario = load_scenario("obstacle_line")
    robot = scenario.robot
    assert summary["loop"] == {
        "rate_hz": robot.rate,
        "tick_s": pytest.approx(1 / robot.rate),
        "dt_s": scenario.dt,
        "duration_s": scenario.duration,
    }
    assert robot.v_max is not None and robot.v_min is None
    assert summary["limits"] == {
        "v_min_m_per_s": -robot.v_max,  # by default as fast back as forward
        "v_max_m_per_s": robot.v_max,
        "w_max_rad_per_s": robot.w_max,
        "a_max_m_per_s2": robot.a_max,
        "alpha_max_rad_per_s2": robot.alpha_max,
    }
    assert summary["loop"] == dataclasses.asdict(Loop.of(scenario))
    assert summary["limits"] == dataclasses.asdict(Limits.of(scenario))


def test_a_set_v_min_and_continuous_time_are_said_as_set():
    assert Limits.of(load_scenario("obstacle_optimal")).v_min_m_per_s == -0.1
    small = loads_scenario(SMALL_SCENARIO)
    assert Loop.of(small) == Loop(rate_hz=None, tick_s=small.dt, dt_s=0.02, duration_s=2.0)
    assert Limits.of(small) == Limits(None, None, None, None, None)


def _claim() -> tuple[float, float, float]:
    """The README's ``every robot ticks at R Hz within A m/s² and B rad/s²``."""
    found = re.search(
        r"every robot\s+ticks at ([\d.]+) Hz within ([\d.]+) m/s² and ([\d.]+) rad/s²",
        README.read_text(),
    )
    assert found is not None, "the README no longer says the rate and acceleration limits"
    rate, a_max, alpha_max = (float(g) for g in found.groups())
    return rate, a_max, alpha_max


@pytest.mark.parametrize("name", builtin_names())
def test_the_readme_rate_and_limits_are_every_builtins_summary(name):
    """What summary.json's ``loop`` and ``limits`` say of each built-in (the records the run
    writes, made from the scenario alone) is what the README claims of them all."""
    rate, a_max, alpha_max = _claim()
    scenario = load_scenario(name)
    loop, limits = Loop.of(scenario), Limits.of(scenario)
    assert loop.rate_hz == rate
    assert loop.tick_s == pytest.approx(1 / rate)
    assert limits.a_max_m_per_s2 is not None and limits.a_max_m_per_s2 <= a_max
    assert limits.alpha_max_rad_per_s2 is not None and limits.alpha_max_rad_per_s2 <= alpha_max


def _section(page: Path, heading: str) -> str:
    text = page.read_text()
    start = text.index(f"\n{heading}\n")
    following = re.search(r"\n#{1,3} ", text[start + len(heading) + 2 :])
    end = len(text) if following is None else start + len(heading) + 2 + following.start()
    return text[start:end]


def _documented(page: Path, heading: str) -> list[str]:
    """The keys in the first column of the table under ``heading``."""
    keys = []
    for line in _section(page, heading).splitlines():
        if line.startswith("| `"):
            keys += re.findall(r"`([^`]+)`", line.split(" | ")[0])
    return keys


def _inner(hint: object) -> object:
    """The type a field holds when it is not None."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        (held,) = [a for a in typing.get_args(hint) if a is not type(None)]
        return held
    return hint


def _key_paths(record: type, prefix: str = "") -> list[str]:
    """Every key path of a record written as JSON: ``a.b`` inside a record, ``a[].b`` in a list
    of records, ``a.<robot>.b`` in a dict of them; other values are leaves."""
    paths = []
    hints = typing.get_type_hints(record)
    for f in dataclasses.fields(record):
        path = prefix + RENAMED.get(f.name, f.name)
        paths.append(path)
        held = _inner(hints[f.name])
        origin, args = typing.get_origin(held), typing.get_args(held)
        if dataclasses.is_dataclass(held):
            paths += _key_paths(typing.cast(type, held), f"{path}.")
        elif origin is list and dataclasses.is_dataclass(args[0]):
            paths += _key_paths(args[0], f"{path}[].")
        elif origin is dict and dataclasses.is_dataclass(args[1]):
            paths += _key_paths(args[1], f"{path}.{PER_ROBOT}.")
    return paths


def _written_paths(data: dict[str, object], prefix: str = "") -> set[str]:
    """The key paths of written JSON, in the docs' notation."""
    found = set()
    for key, value in data.items():
        path = prefix + key
        found.add(path)
        if key in ("motion", "robots") and isinstance(value, dict):
            for table in value.values():
                found |= _written_paths(table, f"{path}.{PER_ROBOT}.")
        elif isinstance(value, dict) and key != "replan_time_s":
            found |= _written_paths(value, f"{path}.")
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            for item in value:
                found |= _written_paths(item, f"{path}[].")
    return found


def test_every_key_of_summary_json_is_documented_once(obstacle_line):
    documented = _documented(OUTPUTS, "### summary.json")
    assert len(documented) == len(set(documented)), "a key documented twice"
    assert set(documented) == set(_key_paths(Summary))
    written = _written_paths(json.loads((obstacle_line / "summary.json").read_text()))
    assert {"loop.rate_hz", "switches[].from", "motion.<robot>.max_abs_alpha"} <= written
    assert written <= set(documented), sorted(written - set(documented))


def test_every_array_of_trajectory_npz_is_documented(obstacle_line):
    documented = _documented(OUTPUTS, "### trajectory.npz")
    with np.load(obstacle_line / "trajectory.npz") as data:
        assert sorted(documented) == sorted(data.files)
        written_names = [str(n) for n in data["mode_names"]]
    listed = _section(OUTPUTS, "### trajectory.npz")
    names = listed[listed.index("<!-- mode names -->") : listed.index("<!-- end of mode names")]
    assert re.findall(r"`([^`]+)`", names) == list(MODE_LABELS) == written_names


def test_one_name_per_law_in_the_code():
    """Mode's labels are the names: of the laws' kinds, the scenario file's laws, the figures'
    colours (and so their legends)."""
    assert len(set(MODE_LABELS)) == len(MODE_LABELS)
    assert all(Mode.from_label(m.label) is m for m in Mode)
    kinds = {
        LPsiLaw: Mode.L_PSI,
        TrailLaw: Mode.TRAIL,
        LLaw: Mode.L_L,
        LObstacleLaw: Mode.L_OBSTACLE,
    }
    for law, mode in kinds.items():
        assert law.kind == mode.label
    assert set(FOLLOWER_KEYS) <= set(MODE_LABELS)
    assert set(LAW_COLOURS) == set(MODE_LABELS)


def _listing(capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["scenarios"]) == 0
    return capsys.readouterr().out


SWITCHED_TO = re.compile(r"switch(?:es|ed|ing)? to\s+(`[^`]+`|l[-–][^\s,;.)]+)")
"""A switch of law named in prose: ``switch to `l-obstacle```, or a bare ``switches to l–l``."""


def test_the_docs_and_the_listing_name_a_switch_by_its_law(obstacle_line, capsys):
    """Wherever the README, the docs or ``formation scenarios`` say a robot switches to a law,
    they name it as summary.json and the figures do; obstacle_line's summary has that switch."""
    quoted = [(page.name, m) for page in PAGES for m in SWITCHED_TO.findall(page.read_text())]
    assert quoted, "no switch named in the docs"
    for page, name in quoted:
        assert name.strip("`") in MODE_LABELS and name.startswith("`"), (page, name)
    listing = _listing(capsys)
    bare = SWITCHED_TO.findall(listing)
    assert bare and all(name in MODE_LABELS for name in bare), bare
    row = next(line for line in README.read_text().splitlines() if "| `obstacle_line`" in line)
    said = {n.strip("`") for n in SWITCHED_TO.findall(row + builtin_summary("obstacle_line"))}
    summary = json.loads((obstacle_line / "summary.json").read_text())
    assert said == {Mode.L_OBSTACLE.label} <= {s["to"] for s in summary["switches"]}


def test_every_list_of_the_laws_lists_them_all():
    """A list of laws in the docs (`l-psi`, `l-l`, ...) is every law, so none is left out as
    `trail` was."""
    labels = "|".join(re.escape(label) for label in MODE_LABELS)
    series = re.compile(rf"`(?:{labels})`(?:,\s+`(?:{labels})`){{3,}}")
    lists = [(page.name, s) for page in PAGES for s in series.findall(page.read_text())]
    assert len(lists) >= 2
    for page, found in lists:
        assert set(re.findall(r"`([^`]+)`", found)) == set(MODE_LABELS), (page, found)


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    top = parser()
    (commands,) = [a for a in top._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(commands.choices)


def test_the_command_table_lists_every_option():
    rows = [line for line in README.read_text().splitlines() if line.startswith("| `formation ")]
    for name, command in _subcommands().items():
        (row,) = [r for r in rows if r.startswith(f"| `formation {name}")]
        usage = row.split(" | ")[0]
        for action in command._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help", "--force"):
                    assert option in usage, (name, option)

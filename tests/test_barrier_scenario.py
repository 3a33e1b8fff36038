"""``[safety_filter]`` in a scenario: on by default, validated key by key (exit 2, one line),
and what the filters did in summary.json."""

import json
from importlib import resources

import numpy as np
import pytest
from fixtures import USER_SCENARIO

from formation.control.engine.trajectory import Trajectory
from formation.control.laws.barrier import SafetyFilter, Status
from formation.control.model.modes import Mode
from formation.scenarios.cli import main
from formation.scenarios.report.findings import switches
from formation.scenarios.report.summary import Acted, Intervention
from formation.scenarios.spec.load import loads_scenario

BAD = [
    ("[safety_filter]\nmargin = -0.1\n", "safety_filter.margin", "negative"),
    ("[safety_filter]\ngain = 0\n", "safety_filter.gain", "positive"),
    ("[safety_filter]\nprojection = -1\n", "safety_filter.projection", "positive"),
    ("[safety_filter]\nturn = 0\n", "safety_filter.turn", "positive"),
    ("[safety_filter]\nenabled = 1\n", "safety_filter.enabled", "true or false"),
    ("[safety_filter]\nrange = 2.0\n", "safety_filter.range", "[sensing] range"),
    ("[safety_filter]\nreach = 2.0\n", "safety_filter.reach", "unknown key"),
]


@pytest.mark.parametrize(("section", "key", "words"), BAD)
def test_a_bad_safety_filter_is_one_line_and_exit_2(tmp_path, capsys, section, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(USER_SCENARIO + "\n" + section)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert f": {key}: " in err[0] and words in err[0], err[0]


def test_the_filter_is_on_by_default_and_senses_within_the_sensing_range():
    plain = loads_scenario(USER_SCENARIO)
    assert plain.loop_settings.barrier == SafetyFilter()
    ranged = loads_scenario(
        USER_SCENARIO + "\n[sensing]\nrange = 2.5\n[safety_filter]\nmargin = 0.1\ngain = 3.0\n"
    )
    assert ranged.loop_settings.barrier == SafetyFilter(margin=0.1, gain=3.0, range=2.5)
    off = loads_scenario(USER_SCENARIO + "\n[safety_filter]\nenabled = false\n")
    assert not off.loop_settings.barrier.enabled


def test_the_summary_names_the_largest_change_and_when():
    t = np.arange(5) * 0.1
    nominal = np.zeros((5, 2, 2))
    control = nominal.copy()
    filtered = np.zeros((5, 2))
    control[1, 1] = [-0.1, 0.0]
    control[3, 0] = [0.0, 1.0]  # 0.3 in the filter's measure: the larger
    filtered[1, 1], filtered[3, 0] = Status.CHANGED, Status.BRAKING
    trajectory = Trajectory(
        t=t,
        pose=np.zeros((5, 2, 3)),
        control=control,
        sin_gap=np.zeros((5, 2)),
        mode=np.zeros((5, 2), dtype=np.int64),
        obstacle=np.zeros((5, 2), dtype=np.int64),
        names=("A", "B"),
        nominal=nominal,
        filtered=filtered,
    )
    control[4, 1] = [0.05, 0.0]  # B's second change: smaller than its first
    filtered[4, 1] = Status.CHANGED
    found = Intervention.of(trajectory, SafetyFilter())
    robots = {
        "A": Acted(1, 0.3, 0.3, 0.3, 0.0, 1.0, 1, 0.3, 0.3),  # braked at 0.3 s
        "B": Acted(2, 0.1, 0.4, 0.1, -0.1, 0.0),
    }
    assert t[3] != 0.3  # 0.30000000000000004: the summary says the step's time
    assert found == Intervention(True, 3, 1, 0.1, 0.4, "A", 0.3, 0.0, 1.0, robots)


def test_summary_json_says_what_the_filter_did(tmp_path):
    out = tmp_path / "out"
    assert main(["run", "crossing", "--out", str(out), "--no-plots"]) == 0
    said = json.loads((out / "summary.json").read_text())["safety_filter"]
    assert said["enabled"] is True
    assert said["samples"] >= 0
    for acted in said["robots"].values():
        assert set(acted) == {
            "samples",
            "first_t",
            "last_t",
            "t",
            "dv",
            "dw",
            "braking_samples",
            "braking_first_t",
            "braking_last_t",
        }
    assert set(said) == {
        "enabled",
        "samples",
        "braking_samples",
        "first_t",
        "last_t",
        "robot",
        "t",
        "dv",
        "dw",
        "robots",
    }


def test_a_formation_change_that_collides_without_the_filter_touches_nobody_with_it():
    """test_formations' R4 asked to take R5's place: contacts with the filter off, none on."""
    from formation.scenarios import load_scenario, run

    text = load_scenario("formation_change").source
    toml = resources.files("formation.scenarios").joinpath(text).read_text()
    bad = toml.replace("l = 0.7\npsi = 3.1416", "l = 1.7\npsi = 3.1416")
    summary = run(loads_scenario(bad, "collides.toml")).summary
    assert summary.collisions == 0
    assert summary.min_clearance.robot_robot > 0
    assert summary.safety_filter is not None and summary.safety_filter.samples > 0


def test_v_turns_touches_nobody_with_the_filter_and_collides_without():
    """The built-in v_turns: the V's laws alone bring R3 and R5 into contact; filtered, every
    robot stays clear by more than the filter's margin and the V re-forms."""
    from formation.scenarios import load_scenario, run

    scenario = load_scenario("v_turns")
    summary = run(scenario).summary
    assert summary.collisions == 0
    assert summary.min_clearance.between_samples is not None
    assert summary.min_clearance.between_samples > scenario.safety_filter.margin
    assert summary.final_shape_error < 1e-2
    assert summary.safety_filter is not None and summary.safety_filter.samples > 0
    text = resources.files("formation.scenarios").joinpath(scenario.source).read_text()
    off = run(loads_scenario(text + "\n[safety_filter]\nenabled = false\n", "off.toml")).summary
    assert off.collisions > 0
    assert any({c.a, c.b} == {"R3", "R5"} for c in off.contacts)


def test_without_switching_the_filter_keeps_the_bent_corridor_s_tail_off_the_wall():
    """test_transitions' corridor_bend without switching: R3 touches the outer wall with the
    filter off; with it on, nobody touches anything. The run is phased (transitions): its
    summary still says what the filter did (a phased run recorded nothing of it)."""
    from formation.scenarios import run
    from formation.scenarios.spec.load import read_scenario_text

    text, _ = read_scenario_text("corridor_bend")
    start, stop = text.index("[switching]"), text.index("# The inner side")
    result = run(loads_scenario(text[:start] + text[stop:], "no_switching.toml"))
    assert result.summary.collisions == 0
    acted = result.summary.safety_filter
    assert len(result.phases) > 1 and acted is not None and "R3" in acted.robots
    assert acted.robots["R3"].samples > 0 and acted.first_t is not None


def test_switch_times_are_the_steps_times_without_float_noise():
    t = np.arange(5) * 0.1
    mode = np.zeros((5, 1), dtype=np.int64)
    mode[3:, 0] = Mode.L_L
    trajectory = Trajectory(
        t=t,
        pose=np.zeros((5, 1, 3)),
        control=np.zeros((5, 1, 2)),
        sin_gap=np.zeros((5, 1)),
        mode=mode,
        obstacle=np.full((5, 1), -1, dtype=np.int64),
        names=("A",),
    )
    found = switches(trajectory)
    assert t[3] != 0.3  # 0.30000000000000004
    assert [s.t for s in found] == [0.3]


def test_the_planned_once_crossings_the_filter_braked_into_contact_touch_nobody():
    """benchmarks/replan_montecarlo.py's walks 7 and 19, the leader planned once: the filter
    braked a follower to rest where it found no safe command and the walking disc walked into
    it (gaps −0.05 and −0.25 m); getting away from it in time, nobody touches anything."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from replan_montecarlo import SCENARIO, crossings

    from formation.scenarios.spec.load import parse_toml

    base = parse_toml(SCENARIO.read_text(), str(SCENARIO))
    for run in crossings(base, 0.0, [7, 19]):
        assert run.outcome.collisions == 0, run.seed
        assert run.outcome.min_robot_obstacle_m > 0.1, run.seed

"""A scenario file's top level: its keys, its name, and the sections in the order they depend
on each other (:mod:`formation.scenarios.spec.sections` parses each)."""

from typing import Any

from formation.control.events.faults import check_faults
from formation.control.events.transitions import check_transition
from formation.control.laws.sensing import Sensing
from formation.control.laws.switching import Switching
from formation.control.model.formation import Formation
from formation.control.model.graph import FormationError
from formation.control.model.leader import control_ticks
from formation.control.model.obstacles import Wall
from formation.control.model.validation import FieldError
from formation.planner.prediction import Prediction, Predictor
from formation.scenarios.spec import barrier, discs, sections
from formation.scenarios.spec.errors import ScenarioError, shown
from formation.scenarios.spec.fields import build, check_fields, keys_of
from formation.scenarios.spec.limits import check_size
from formation.scenarios.spec.reader import TableReader
from formation.scenarios.spec.scenario import Pose, Robot, Scenario

TOP_KEYS = (
    "name",
    "duration",
    "dt",
    "robot",
    "leader",
    "planner",
    "obstacles",
    "switching",
    "safety",
    "sensing",
    "followers",
    "changes",
    "faults",
    "walls",
    "transitions",
    "prediction",
    "safety_filter",
)

LEADER_KEYS = ("name", "start", "v", "w", "segments", "goal")

MEASURING = tuple(k for k in keys_of(Sensing) if k != "seed")
"""Keys of ``[sensing]`` that make followers measure imperfectly (``seed`` and ``range`` do
not)."""


def _prediction(table: TableReader, dt: float) -> Prediction:
    """``[prediction]``, its ``window`` at least a step ``dt`` (s), as ``[planner] replan``:
    two measurements closer than a step are one, and their difference is rounding."""
    prediction = build(Prediction, table)
    if prediction.window < dt * (1 - 1e-9):
        raise table.error(
            "window", f"must be at least a step, dt = {dt:g} s (got {prediction.window:g})"
        )
    return prediction


def scenario_name(top: TableReader) -> str:
    """The scenario's ``name``, which names its default output folder: no path, so refused
    with a separator, ``..`` or a leading dot."""
    name = top.string("name")
    if "/" in name or "\\" in name or ".." in name or name.startswith(".") or name != name.strip():
        raise top.error(
            "name",
            f"must be a plain name, not a path (no /, \\, .. or leading dot; got {shown(name)})",
        )
    return name


def _time_grid(top: TableReader) -> tuple[float, float, int]:
    """``(duration, dt, steps)``, the duration a whole number of steps."""
    duration = top.number("duration", positive=True)
    dt = top.number("dt", positive=True)
    if not duration / dt < 1e12:  # beyond any limit of check_size, and a float to round
        raise top.error("dt", f"{dt:g} s makes more than 1e12 steps of the duration")
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise top.error("duration", f"{duration:g} s is not a whole number of steps dt = {dt:g} s")
    return duration, dt, steps


def _robot(table: TableReader, dt: float, steps: int) -> Robot:
    """The robot, its control tick a whole number of steps within the run."""
    robot = build(Robot, table)
    try:
        ticks = control_ticks(robot.rate, dt)
    except FieldError as e:
        raise table.error(e.field, e.message) from None
    if ticks > steps:
        raise table.error("rate", f"its period 1/rate = {ticks * dt:g} s is longer than the run")
    return robot


def parse_scenario(data: dict[str, Any], source: str) -> Scenario:
    """Validate a scenario file's TOML ``data``; raises ScenarioError naming the bad key."""
    top = TableReader(data, "", source)
    top.check_keys(TOP_KEYS)
    name = scenario_name(top)
    duration, dt, steps = _time_grid(top)
    robots = 1 + len(top.tables("followers"))
    check_size(source, robots, steps, len(top.tables("obstacles")) + len(top.tables("walls")))
    robot = _robot(top.table("robot"), dt, steps)

    leader_t = top.table("leader")
    leader_t.check_keys(LEADER_KEYS)
    leader_name = leader_t.string("name")
    leader_start = sections.pose(leader_t.vector("start", 3))
    motion = sections.leader_motion(leader_t, duration)

    walls = tuple(build(Wall, t) for t in top.tables("walls"))
    obstacles = tuple(discs.disc(t, duration) for t in top.tables("obstacles"))

    planner_t = top.table("planner", required=False)
    planning, replanning, prediction = None, None, None
    if isinstance(motion, tuple):
        prediction = _prediction(top.table("prediction", required=False), dt)
        # The leader plans among the discs as it predicts them at the start, never the truth.
        seen = Predictor(obstacles, prediction).predict(0.0, leader_start).discs
        planning = sections.planning(planner_t, leader_start, motion, duration, robot, seen, walls)
        replanning = sections.replanning(planner_t, planning, dt)
    else:
        for table in ("planner", "prediction"):
            if top.has(table):
                raise top.error(table, "only for a planned leader (give leader.goal)")

    tables = top.tables("followers")
    parsed = [sections.follower(t) for t in tables]
    followers = tuple(f for f, _ in parsed)
    if robot.rate is not None:
        for given, follower in zip(tables, followers, strict=True):
            _held_gains(given, follower.gains, robot.rate)
    try:
        formation = Formation(
            leader_name,
            followers,
            robot.d,
            robot.v_max,
            robot.w_max,
            v_min=robot.v_min,
            a_max=robot.a_max,
            alpha_max=robot.alpha_max,
        )
    except FormationError as e:
        # A repeated name is the fault of its last use; anything else of the robot's only one.
        named = [i for i, f in enumerate(followers) if f.name == e.follower]
        index = (named[-1] if e.key == "name" else named[0]) if named else None
        if index is None:
            raise ScenarioError(source, sections.formation_key(e, None), e.message) from None
        key = sections.formation_key(e, followers[index])
        raise tables[index].error(key, e.message) from None

    switching = build(Switching, top.table("switching")) if top.has("switching") else None
    safety = sections.safety(top.table("safety", required=False))
    sensing_table = top.table("sensing", required=False)
    sensing_range = sensing_table.optional_number("range", positive=True)
    measuring = any(sensing_table.has(k) for k in MEASURING)
    sensing = sections.sensing(sensing_table, steps) if measuring else None
    if not measuring:
        check_fields(sensing_table, Sensing, also=sections.SENSING_ALSO)
    safety_filter = barrier.safety_filter(top.table("safety_filter", required=False), sensing_range)
    changes = tuple(sections.change(t, formation, robot.d, duration) for t in top.tables("changes"))
    transitions = []
    after = formation
    for t in top.tables("transitions"):
        transitions.append(sections.transition(t, after, duration))
        after = check_transition(after, transitions[-1])
    transitions_t = tuple(transitions)
    fault_tables = top.tables("faults")
    faults = tuple(sections.fault(t, formation, duration) for t in fault_tables)
    try:
        check_faults(formation, faults)
    except FormationError as e:
        named = [i for i, f in enumerate(faults) if f.robot == e.follower]
        raise fault_tables[named[-1]].error(e.key, e.message) from None

    starts: dict[str, Pose] = {leader_name: leader_start}
    for j in formation.order:
        follower, start = parsed[j]
        if start is None:
            start = sections.default_start(follower, starts[follower.law.leaders[0]], robot.d)
        starts[follower.name] = start
    start_poses = tuple(starts[n] for n in formation.names)
    sections.check_transition_geometry(
        top, formation, transitions_t, start_poses, robot, sensing_range
    )
    return Scenario(
        name=name,
        duration=duration,
        dt=dt,
        robot=robot,
        formation=formation,
        motion=None if isinstance(motion, tuple) else motion,
        planning=planning,
        obstacles=obstacles,
        switching=switching,
        safety=safety,
        sensing=sensing,
        changes=changes,
        faults=faults,
        walls=walls,
        transitions=transitions_t,
        sensing_range=sensing_range,
        start=start_poses,
        source=source,
        replanning=replanning,
        prediction=prediction,
        safety_filter=safety_filter,
    )


__all__ = ["Robot", "Scenario", "parse_scenario"]


def _held_gains(table: TableReader, gains: tuple[float, float], rate: float) -> None:
    """A gain ``α`` held over a tick ``1/rate`` maps the shape error ``e`` to ``(1 − α/rate) e``
    a tick: ``α/rate ≥ 2`` diverges (a run ends far off its shape, and nothing said why)."""
    for alpha in gains:
        if alpha / rate >= 2:
            raise table.error(
                "gains",
                f"gain {alpha:g} at robot.rate = {rate:g} Hz diverges (gain/rate = "
                f"{alpha / rate:g} >= 2 turns each tick's error over); keep it below "
                f"{2 * rate:g}, or raise robot.rate",
            ) from None

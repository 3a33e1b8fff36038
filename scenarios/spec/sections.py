"""Parsing a scenario file, one function per TOML section: each reads its table, and the
domain objects check their own ranges (see :mod:`formation.scenarios.spec.fields`)."""

import math
from typing import TYPE_CHECKING

import numpy as np

from formation.control.events.faults import Fault
from formation.control.events.ordering import plan_order
from formation.control.events.shape_change import ShapeChange
from formation.control.events.transitions import Transition, check_transition
from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.model.formation import (
    DEFAULT_GAINS,
    Follower,
    Formation,
    LLaw,
    LPsiLaw,
    TrailLaw,
)
from formation.control.model.graph import FormationError
from formation.control.model.leader import SegmentMotion
from formation.control.model.obstacles import Disc, Wall
from formation.control.model.validation import FieldError
from formation.planner.problem import MAX_DEGREE, MAX_INTERVALS, Cost, Mesh, PlanningProblem, Points
from formation.scenarios.spec.errors import ScenarioError, shown
from formation.scenarios.spec.fields import build, check_fields
from formation.scenarios.spec.limits import MAX_REPLANS
from formation.scenarios.spec.reader import TableReader
from formation.scenarios.spec.scenario import Pose, Robot

if TYPE_CHECKING:  # a scenario that does not replan imports none of the planner's solving modules
    from formation.planner.receding import Replanning

FOLLOWER_KEYS = {
    "l-psi": ("name", "law", "leader", "l", "psi", "gains", "start"),
    "trail": ("name", "law", "leader", "l", "psi", "gains", "start"),
    "l-l": ("name", "law", "leaders", "l", "gains", "start"),
}
FAULT_KEYS = ("robot", "at", "kind")
TRANSITION_KEYS = ("at", "region", "over", "followers")
CHANGE_KEYS = ("robot", "at", "over", "l", "psi")
PLANNER_KEYS = (
    "cost",
    "intervals",
    "degree",
    "points",
    "free_time",
    "time_weight",
    "margin",
    "replan",
    "horizon",
)


def pose(values: tuple[float, ...]) -> Pose:
    return (values[0], values[1], values[2])


def leader_motion(leader: TableReader, duration: float) -> SegmentMotion | Pose:
    """The given motion, or the goal pose to plan to."""
    given = [k for k in ("segments", "goal") if leader.has(k)]
    if leader.has("v") or leader.has("w"):
        given.insert(0, "v")
    if len(given) != 1:
        what = "both " + " and ".join(given) if given else "none"
        raise leader.error("", f"give exactly one of v (with w), segments or goal (got {what})")
    if given[0] == "goal":
        return pose(leader.vector("goal", 3))
    if given[0] == "v":
        return SegmentMotion.constant(leader.number("v"), leader.number("w", 0.0), duration)
    rows = leader.rows("segments", 3)
    for i, row in enumerate(rows):
        if not row[0] > 0:
            raise leader.error(f"segments[{i}]", f"duration must be positive (got {row[0]:g})")
    motion = SegmentMotion(tuple((r[0], r[1], r[2]) for r in rows))
    if motion.duration < duration * (1 - 1e-9):
        raise leader.error(
            "segments",
            f"last {motion.duration:g} s in all, shorter than the duration {duration:g} s",
        )
    return motion


def follower(table: TableReader, needs_start: bool = True) -> tuple[Follower, Pose | None]:
    law = table.string("law")
    if law not in FOLLOWER_KEYS:
        raise table.error("law", f"must be one of {', '.join(FOLLOWER_KEYS)} (got {shown(law)})")
    table.check_keys(FOLLOWER_KEYS[law], f"an {law} follower")
    name = table.string("name")
    gains_given = table.vector("gains", 2) if table.has("gains") else DEFAULT_GAINS
    gains = (gains_given[0], gains_given[1])
    start = pose(table.vector("start", 3)) if table.has("start") else None
    if law in ("l-psi", "trail"):
        bearing = TrailLaw if law == "trail" else LPsiLaw
        leader = table.string("leader")
        shape: LPsiLaw | LLaw = bearing(leader, table.number("l"), bearing_angle(table))
    else:
        l1, l2 = table.vector("l", 2)
        a, b = table.strings("leaders", 2)
        shape = LLaw((a, b), (l1, l2))
        if start is None and needs_start:
            raise table.error("start", "required for an l-l follower")
    return Follower(name, shape, gains), start


PSI_SLACK = 1e-3
"""rad: how far past π a bearing may be written (π to four digits, 3.1416, is one)."""


def bearing_angle(table: TableReader) -> float:
    """``psi`` (rad), within [−π, π]: beyond it, most likely degrees, refused with a hint."""
    psi = table.number("psi")
    if abs(psi) <= math.pi + PSI_SLACK:
        return psi
    if abs(psi) <= math.tau:
        hint = f"; the same bearing is {math.remainder(psi, math.tau):.2f}"
    else:
        hint = f"; did you mean {math.radians(psi):.2f}?" if abs(psi) <= 360 else ""
    raise table.error("psi", f"must lie in [-π, π]: ψ is in radians (got {psi:g}){hint}")


def replanning(table: TableReader, problem: PlanningProblem, dt: float) -> "Replanning | None":
    """``[planner] replan`` (s, at least a step ``dt``; 0 or absent: plan once) and
    ``horizon`` (s) as a :class:`Replanning`, or None."""
    every = table.number("replan", 0.0)
    if every < 0:
        raise table.error("replan", f"must be positive, or 0 to plan once (got {every:g})")
    if every == 0:
        if table.has("horizon"):
            raise table.error("horizon", "only with replan")
        return None
    if every < dt * (1 - 1e-9):
        raise table.error("replan", f"must be at least a step, dt = {dt:g} s (got {every:g})")
    if problem.duration / every > MAX_REPLANS:
        raise table.error(
            "replan",
            f"{problem.duration / every:.3g} re-solves in {problem.duration:g} s; "
            f"at most {MAX_REPLANS:,} (replan less often)",
        )
    if problem.cost != "velocity" or problem.free_time:
        raise table.error("replan", 'needs cost = "velocity" and a fixed time')
    horizon = table.number("horizon") if table.has("horizon") else None
    if horizon is not None and not horizon > 0:
        raise table.error("horizon", f"must be positive (got {horizon:g})")
    from formation.planner.receding import Replanning

    return Replanning(every, horizon)


def planning(
    table: TableReader,
    start: Pose,
    goal: Pose,
    duration: float,
    robot: Robot,
    obstacles: tuple[Disc, ...],
    walls: tuple[Wall, ...],
) -> PlanningProblem:
    table.check_keys(PLANNER_KEYS)
    costs: dict[str, Cost] = {"velocity": "velocity", "effort": "effort"}
    cost = table.string("cost", "velocity")
    if cost not in costs:
        raise table.error("cost", f"must be velocity or effort (got {shown(cost)})")
    schemes: dict[str, Points] = {"legendre": "legendre", "radau": "radau"}
    points = table.string("points", "legendre")
    if points not in schemes:
        raise table.error("points", f"must be legendre or radau (got {shown(points)})")
    mesh = Mesh(
        table.integer("intervals", 50, 1, MAX_INTERVALS),
        table.integer("degree", 3, 1, MAX_DEGREE),
        schemes[points],
    )
    margin = table.number("margin", 0.0)
    if margin < 0:
        raise table.error("margin", f"must not be negative (got {margin:g})")
    weight = table.number("time_weight", 0.0)
    if weight < 0:
        raise table.error("time_weight", f"must not be negative (got {weight:g})")
    free_time = table.boolean("free_time", False)
    if free_time and weight == 0 and table.has("free_time"):
        raise table.error("time_weight", "must be positive with free_time = true")
    try:
        return PlanningProblem(
            start=start,
            goal=goal,
            duration=duration,
            obstacles=obstacles,
            robot_radius=robot.radius,
            margin=margin,
            v_max=robot.v_max,
            w_max=robot.w_max,
            cost=costs[cost],
            free_time=free_time,
            time_weight=weight,
            mesh=mesh,
            walls=walls,
        )
    except FieldError as e:
        key = PLANNED_KEYS.get(e.field, table.path(e.field))
        raise ScenarioError(table.source, key, e.message) from None


PLANNED_KEYS = {
    "start": "leader.start",
    "goal": "leader.goal",
    "duration": "duration",
    "robot_radius": "robot.radius",
    "v_max": "robot.v_max",
    "w_max": "robot.w_max",
}
"""The scenario's key of each planning problem's field that the [planner] table does not hold."""


def safety(table: TableReader) -> Safety | None:
    """``[safety]``: the Safety fields and ``enabled`` (true by default)."""
    check_fields(table, Safety, also=("enabled",))
    if not table.boolean("enabled", True):
        return None
    return build(Safety, table, also=("enabled",))


SENSING_ALSO = ("range",)
"""``[sensing]`` keys beside the Sensing fields: ``range`` is the graph's, not the
measurement's."""


def sensing(table: TableReader, steps: int) -> Sensing:
    """``[sensing]``'s Sensing fields, the delay fewer than the run's ``steps``."""
    sensing = build(Sensing, table, also=SENSING_ALSO)
    if sensing.delay >= steps:
        raise table.error("delay", f"must be fewer than the {steps} steps (got {sensing.delay})")
    return sensing


def transition(table: TableReader, formation: Formation, duration: float) -> Transition:
    table.check_keys(TRANSITION_KEYS)
    triggers = [k for k in ("at", "region") if table.has(k)]
    if len(triggers) != 1:
        got = " and ".join(triggers) if triggers else "neither"
        raise table.error("", f"give exactly one trigger, at or region (got {got})")
    at = region = None
    if table.has("at"):
        at = table.number("at")
        if not 0 <= at < duration:
            raise table.error("at", f"must lie in [0, duration = {duration:g}) (got {at:g})")
    else:
        x0, y0, x1, y1 = table.vector("region", 4)
        if not (x0 < x1 and y0 < y1):
            raise table.error("region", "must be [x_min, y_min, x_max, y_max] with min < max")
        region = (x0, y0, x1, y1)
    over = table.optional_number("over", positive=True)
    tables = table.tables("followers")
    if not tables:
        raise table.error("followers", "missing: the followers whose laws change")
    targets = []
    for t in tables:
        if t.has("start"):
            raise t.error("start", "a transition changes laws, not poses")
        targets.append(follower(t, needs_start=False)[0])
    transition = Transition(tuple(targets), over, at, region)
    try:
        check_transition(formation, transition)
    except FormationError as e:
        named = [i for i, f in enumerate(targets) if f.name == e.follower]
        where = tables[named[0]] if named else table
        raise where.error(
            formation_key(e, targets[named[0]] if named else None), e.message
        ) from None
    return transition


def check_transition_geometry(
    top: TableReader,
    formation: Formation,
    transitions: tuple[Transition, ...],
    start: tuple[Pose, ...],
    robot: Robot,
    sensing_range: float | None,
) -> None:
    """Refuse, before anything runs, a transition whose changes cannot be ordered on the
    formation's geometry (sensing range, robots too close on a move); the run orders them
    again on the robots as they are when it triggers."""
    at = {n: np.asarray(p, dtype=float) for n, p in zip(formation.names, start, strict=True)}
    tables = top.tables("transitions")
    current = formation
    for i, transition in enumerate(transitions):
        # plan_order places every robot by the laws in force; the poses give the leader's
        # place and the side of each l-l follower.
        pose = np.array([at[n] for n in current.names])
        try:
            plan_order(current, transition.targets, pose, robot.radius, sensing_range)
        except FormationError as e:
            raise tables[i].error("", e.message) from None
        current = check_transition(current, transition)


def fault(table: TableReader, formation: Formation, duration: float) -> Fault:
    table.check_keys(FAULT_KEYS)
    robot = table.string("robot")
    if robot not in formation.names:
        raise table.error("robot", f"no robot named {robot!r}")
    at = table.number("at")
    if not 0 <= at < duration:
        raise table.error("at", f"must lie in [0, duration = {duration:g}) (got {at:g})")
    kind = table.string("kind", "remove")
    if kind == "remove":
        if robot == formation.leader:
            raise table.error("robot", "the lead robot cannot be removed (no one is above it)")
        return Fault(robot, at, "remove")
    if kind == "stop":
        if robot != formation.leader:
            raise table.error("kind", "only the lead robot can stop (remove a follower)")
        return Fault(robot, at, "stop")
    raise table.error("kind", f"must be remove or stop (got {shown(kind)})")


def change(table: TableReader, formation: Formation, d: float, duration: float) -> ShapeChange:
    table.check_keys(CHANGE_KEYS)
    robot = table.string("robot")
    follower = next((f for f in formation.followers if f.name == robot), None)
    if follower is None:
        raise table.error("robot", f"no follower named {robot!r}")
    at = table.number("at")
    if not 0 <= at < duration:
        raise table.error("at", f"must lie in [0, duration = {duration:g}) (got {at:g})")
    over = table.number("over", positive=True)
    if isinstance(follower.law, LLaw):
        if table.has("psi"):
            raise table.error("psi", "not a shape variable of an l-l follower")
        target = table.vector("l", 2)
    else:
        target = (table.number("l"), bearing_angle(table))
    lengths = target if isinstance(follower.law, LLaw) else target[:1]
    for value in lengths:
        if not value > d:
            raise table.error("l", f"must be greater than d = {d:g} (got {value:g})")
    return ShapeChange(robot, at, over, (target[0], target[1]))


def formation_key(error: FormationError, follower: Follower | None) -> str:
    if follower is None:
        return "robot.d" if error.key == "d" else error.key
    if error.key == "leaders" and isinstance(follower.law, LPsiLaw):
        return "leader"
    return error.key


def default_start(follower: Follower, lead: Pose, d: float) -> Pose:
    law = follower.law
    assert isinstance(law, LPsiLaw)
    bearing = lead[2] + law.psi
    cx = lead[0] + law.l * math.cos(bearing)
    cy = lead[1] + law.l * math.sin(bearing)
    return (cx - d * math.cos(lead[2]), cy - d * math.sin(lead[2]), lead[2])

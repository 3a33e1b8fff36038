"""The scenario: what a scenario file holds, parsed and validated into typed objects."""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from formation.control.faults import Fault, check_faults
from formation.control.formation import DEFAULT_GAINS, Follower, Formation, LLaw, LPsiLaw
from formation.control.graph import FormationError
from formation.control.leader import SegmentMotion
from formation.control.obstacles import Disc, Wall
from formation.control.safety import Safety
from formation.control.sensing import Sensing
from formation.control.shape_change import ShapeChange
from formation.control.switching import Switching
from formation.control.transitions import Transition, check_transition, plan_order
from formation.planner.problem import Cost, Mesh, PlanningProblem, Points
from formation.scenarios.errors import ScenarioError
from formation.scenarios.limits import MAX_DEGREE, MAX_INTERVALS, check_size
from formation.scenarios.reader import TableReader
from numpy.typing import NDArray

Pose = tuple[float, float, float]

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
)
FAULT_KEYS = ("robot", "at", "kind")
WALL_KEYS = ("center", "size", "angle")
TRANSITION_KEYS = ("at", "region", "over", "followers")
SAFETY_KEYS = ("enabled", "stop_speed", "dwell", "singular_enter", "singular_exit")
SENSING_KEYS = (
    "noise_l",
    "noise_psi",
    "noise_v",
    "noise_w",
    "delay",
    "estimate_velocity",
    "window",
    "seed",
    "range",
)
MEASURING = SENSING_KEYS[:7]
"""Keys of ``[sensing]`` that make followers measure imperfectly (``seed`` and ``range`` do
not)."""
SWITCHING_KEYS = ("distance", "hysteresis", "clearance")
CHANGE_KEYS = ("robot", "at", "over", "l", "psi")
PLANNER_KEYS = ("cost", "intervals", "degree", "points", "free_time", "time_weight", "margin")
ROBOT_KEYS = ("d", "radius", "v_max", "w_max")
LEADER_KEYS = ("name", "start", "v", "w", "segments", "goal")
OBSTACLE_KEYS = ("center", "radius")
FOLLOWER_KEYS = {
    "l-psi": ("name", "law", "leader", "l", "psi", "gains", "start"),
    "l-l": ("name", "law", "leaders", "l", "gains", "start"),
}


@dataclass(frozen=True)
class Robot:
    """Physical parameters shared by every robot: castor offset ``d`` (m), collision disc
    ``radius`` (m), and optional limits ``v_max`` (m/s) and ``w_max`` (rad/s)."""

    d: float
    radius: float
    v_max: float | None = None
    w_max: float | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``start`` holds every robot's initial pose, leader first. The
    leader's motion is given (``motion``) or planned (``planning``): exactly one is set.
    ``safety`` is on unless the file turns it off; ``sensing`` is None for exact sensing."""

    name: str
    duration: float
    dt: float
    robot: Robot
    formation: Formation
    motion: SegmentMotion | None
    planning: PlanningProblem | None
    obstacles: tuple[Disc, ...]
    switching: Switching | None
    safety: Safety | None
    sensing: Sensing | None
    changes: tuple[ShapeChange, ...]
    faults: tuple[Fault, ...]
    walls: tuple[Wall, ...]
    transitions: tuple[Transition, ...]
    sensing_range: float | None
    start: tuple[Pose, ...]
    source: str

    @property
    def steps(self) -> int:
        return round(self.duration / self.dt)

    def initial_poses(self) -> NDArray[np.float64]:
        return np.array(self.start, dtype=float)


def _pose(values: tuple[float, ...]) -> Pose:
    return (values[0], values[1], values[2])


def _motion(leader: TableReader, duration: float) -> SegmentMotion | Pose:
    """The given motion, or the goal pose to plan to."""
    given = [k for k in ("segments", "goal") if leader.has(k)]
    if leader.has("v") or leader.has("w"):
        given.insert(0, "v")
    if len(given) != 1:
        what = "both " + " and ".join(given) if given else "none"
        raise leader.error("", f"give exactly one of v (with w), segments or goal (got {what})")
    if given[0] == "goal":
        return _pose(leader.vector("goal", 3))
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


def _follower(table: TableReader, needs_start: bool = True) -> tuple[Follower, Pose | None]:
    law = table.string("law")
    if law not in FOLLOWER_KEYS:
        raise table.error("law", f"must be one of {', '.join(FOLLOWER_KEYS)} (got {law!r})")
    table.check_keys(FOLLOWER_KEYS[law], f"an {law} follower")
    name = table.string("name")
    gains_given = table.vector("gains", 2) if table.has("gains") else DEFAULT_GAINS
    gains = (gains_given[0], gains_given[1])
    start = _pose(table.vector("start", 3)) if table.has("start") else None
    if law == "l-psi":
        leader = table.string("leader")
        shape: LPsiLaw | LLaw = LPsiLaw(leader, table.number("l"), table.number("psi"))
    else:
        l1, l2 = table.vector("l", 2)
        a, b = table.strings("leaders", 2)
        shape = LLaw((a, b), (l1, l2))
        if start is None and needs_start:
            raise table.error("start", "required for an l-l follower")
    return Follower(name, shape, gains), start


def _planning(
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
        raise table.error("cost", f"must be velocity or effort (got {cost!r})")
    schemes: dict[str, Points] = {"legendre": "legendre", "radau": "radau"}
    points = table.string("points", "legendre")
    if points not in schemes:
        raise table.error("points", f"must be legendre or radau (got {points!r})")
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


def _switching(table: TableReader) -> Switching:
    table.check_keys(SWITCHING_KEYS)
    distance = table.number("distance", positive=True)
    hysteresis = table.number("hysteresis", 0.2)
    if not hysteresis > 0:
        raise table.error("hysteresis", f"must be positive (got {hysteresis:g})")
    clearance = table.optional_number("clearance", positive=True)
    if clearance is not None and not clearance > distance + hysteresis:
        raise table.error(
            "clearance",
            f"must exceed distance + hysteresis = {distance + hysteresis:g} (got {clearance:g})",
        )
    return Switching(distance, hysteresis, clearance)


def _safety(table: TableReader) -> Safety | None:
    table.check_keys(SAFETY_KEYS)
    if not table.boolean("enabled", True):
        return None
    default = Safety()
    stop_speed = table.number("stop_speed", default.stop_speed, positive=True)
    dwell = table.number("dwell", default.dwell)
    if dwell < 0:
        raise table.error("dwell", f"must not be negative (got {dwell:g})")
    enter = table.number("singular_enter", default.singular_enter, positive=True)
    leave = table.number("singular_exit", default.singular_exit, positive=True)
    if not leave < 1:
        raise table.error("singular_exit", f"must be below 1 (got {leave:g})")
    if not enter < leave:
        raise table.error(
            "singular_enter", f"must be below singular_exit = {leave:g} (got {enter:g})"
        )
    return Safety(stop_speed, dwell, enter, leave)


def _sensing(table: TableReader, steps: int) -> Sensing:
    table.check_keys(SENSING_KEYS)
    noise = []
    for name in SENSING_KEYS[:4]:
        value = table.number(name, 0.0)
        if value < 0:
            raise table.error(name, f"must not be negative (got {value:g})")
        noise.append(value)
    delay = table.integer("delay", 0, 0)
    if delay >= steps:
        raise table.error("delay", f"must be fewer than the {steps} steps (got {delay})")
    seed = table.integer("seed", 0, 0)
    return Sensing(
        noise_l=noise[0],
        noise_psi=noise[1],
        noise_v=noise[2],
        noise_w=noise[3],
        delay=delay,
        estimate_velocity=table.boolean("estimate_velocity", False),
        window=table.integer("window", 10, 1, steps),
        seed=seed,
    )


def _wall(table: TableReader) -> Wall:
    table.check_keys(WALL_KEYS)
    cx, cy = table.vector("center", 2)
    length, width = table.vector("size", 2)
    for value, what in ((length, "length"), (width, "width")):
        if not value > 0:
            raise table.error("size", f"{what} must be positive (got {value:g})")
    return Wall((cx, cy), (length, width), table.number("angle", 0.0))


def _transition(table: TableReader, formation: Formation, duration: float) -> Transition:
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
    over = table.number("over", 3.0, positive=True)
    tables = table.tables("followers")
    if not tables:
        raise table.error("followers", "missing: the followers whose laws change")
    targets = []
    for t in tables:
        if t.has("start"):
            raise t.error("start", "a transition changes laws, not poses")
        targets.append(_follower(t, needs_start=False)[0])
    transition = Transition(tuple(targets), over, at, region)
    try:
        check_transition(formation, transition)
    except FormationError as e:
        named = [i for i, f in enumerate(targets) if f.name == e.follower]
        where = tables[named[0]] if named else table
        raise where.error(
            _formation_key(e, targets[named[0]] if named else None), e.message
        ) from None
    return transition


def _check_transition_geometry(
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


def _fault(table: TableReader, formation: Formation, duration: float) -> Fault:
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
    raise table.error("kind", f"must be remove or stop (got {kind!r})")


def _change(table: TableReader, formation: Formation, d: float, duration: float) -> ShapeChange:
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
        target = (table.number("l"), table.number("psi"))
    lengths = target if isinstance(follower.law, LLaw) else target[:1]
    for value in lengths:
        if not value > d:
            raise table.error("l", f"must be greater than d = {d:g} (got {value:g})")
    return ShapeChange(robot, at, over, (target[0], target[1]))


def _formation_key(error: FormationError, follower: Follower | None) -> str:
    if follower is None:
        return "robot.d" if error.key == "d" else error.key
    if error.key == "leaders" and isinstance(follower.law, LPsiLaw):
        return "leader"
    return error.key


def _default_start(follower: Follower, lead: Pose, d: float) -> Pose:
    law = follower.law
    assert isinstance(law, LPsiLaw)
    bearing = lead[2] + law.psi
    cx = lead[0] + law.l * math.cos(bearing)
    cy = lead[1] + law.l * math.sin(bearing)
    return (cx - d * math.cos(lead[2]), cy - d * math.sin(lead[2]), lead[2])


def scenario_name(top: TableReader) -> str:
    """The scenario's ``name``, which names its default output folder: no path, so refused
    with a separator, ``..`` or a leading dot."""
    name = top.string("name")
    if "/" in name or "\\" in name or ".." in name or name.startswith(".") or name != name.strip():
        raise top.error(
            "name", f"must be a plain name, not a path (no /, \\, .. or leading dot; got {name!r})"
        )
    return name


def parse_scenario(data: dict[str, Any], source: str) -> Scenario:
    """Validate a scenario file's TOML ``data``; raises ScenarioError naming the bad key."""
    top = TableReader(data, "", source)
    top.check_keys(TOP_KEYS)
    name = scenario_name(top)
    duration = top.number("duration", positive=True)
    dt = top.number("dt", positive=True)
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(duration, 1.0):
        raise top.error("duration", f"{duration:g} s is not a whole number of steps dt = {dt:g} s")
    robots = 1 + len(top.tables("followers"))
    check_size(source, robots, steps, len(top.tables("obstacles")) + len(top.tables("walls")))

    robot_t = top.table("robot")
    robot_t.check_keys(ROBOT_KEYS)
    robot = Robot(
        d=robot_t.number("d", positive=True),
        radius=robot_t.number("radius", positive=True),
        v_max=robot_t.optional_number("v_max", positive=True),
        w_max=robot_t.optional_number("w_max", positive=True),
    )

    leader_t = top.table("leader")
    leader_t.check_keys(LEADER_KEYS)
    leader_name = leader_t.string("name")
    leader_start = _pose(leader_t.vector("start", 3))
    motion = _motion(leader_t, duration)

    walls = tuple(_wall(t) for t in top.tables("walls"))
    discs = []
    for o in top.tables("obstacles"):
        o.check_keys(OBSTACLE_KEYS)
        cx, cy = o.vector("center", 2)
        discs.append(Disc((cx, cy), o.number("radius", positive=True)))
    obstacles = tuple(discs)

    planner_t = top.table("planner", required=False)
    planning = None
    if isinstance(motion, tuple):
        planning = _planning(planner_t, leader_start, motion, duration, robot, obstacles, walls)
    elif top.has("planner"):
        raise top.error("planner", "only for a planned leader (give leader.goal)")

    tables = top.tables("followers")
    parsed = [_follower(t) for t in tables]
    followers = tuple(f for f, _ in parsed)
    try:
        formation = Formation(leader_name, followers, robot.d, robot.v_max, robot.w_max)
    except FormationError as e:
        # A repeated name is the fault of its last use; anything else of the robot's only one.
        named = [i for i, f in enumerate(followers) if f.name == e.follower]
        index = (named[-1] if e.key == "name" else named[0]) if named else None
        if index is None:
            raise ScenarioError(source, _formation_key(e, None), e.message) from None
        key = _formation_key(e, followers[index])
        raise tables[index].error(key, e.message) from None

    switching = _switching(top.table("switching")) if top.has("switching") else None
    safety = _safety(top.table("safety", required=False))
    sensing_table = top.table("sensing", required=False)
    sensing_range = sensing_table.optional_number("range", positive=True)
    measuring = any(sensing_table.has(k) for k in MEASURING)
    sensing = _sensing(sensing_table, steps) if measuring else None
    if not measuring:
        sensing_table.check_keys(SENSING_KEYS)
    changes = tuple(_change(t, formation, robot.d, duration) for t in top.tables("changes"))
    transitions = []
    after = formation
    for t in top.tables("transitions"):
        transitions.append(_transition(t, after, duration))
        after = check_transition(after, transitions[-1])
    transitions_t = tuple(transitions)
    fault_tables = top.tables("faults")
    faults = tuple(_fault(t, formation, duration) for t in fault_tables)
    try:
        check_faults(formation, faults)
    except FormationError as e:
        named = [i for i, f in enumerate(faults) if f.robot == e.follower]
        raise fault_tables[named[-1]].error(e.key, e.message) from None

    starts: dict[str, Pose] = {leader_name: leader_start}
    for j in formation.order:
        follower, start = parsed[j]
        if start is None:
            start = _default_start(follower, starts[follower.law.leaders[0]], robot.d)
        starts[follower.name] = start
    start_poses = tuple(starts[n] for n in formation.names)
    _check_transition_geometry(top, formation, transitions_t, start_poses, robot, sensing_range)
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
    )

"""Receding-horizon planning: the leader's problem re-solved every ``every`` seconds from where
it then is, towards the goal, among the discs as it then predicts them, each solve
warm-started from the last feasible plan shifted in time and, where a disc is near, also from
either side of it (:mod:`.passing`: the cheapest plan is kept). A re-solve that finds no plan
(a disc within the margin of where the leader is, or none among the discs as now predicted)
is counted and recorded (``braked``), never fatal, and the margin is never narrowed for it:
the leader brakes along its last feasible plan at ``a_max`` (:mod:`.braking`) until a
re-solve finds a plan again.

Where the leader is and what it predicts come from an :data:`Observer` (the scenario pipeline
gives the driven leader's own integrated pose and :mod:`.prediction`'s constant-velocity
prediction from measured centres). Without one, the plan's own pose and the discs' known
constant velocities are used: the case of a future known exactly."""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.obstacles import Disc
from formation.interrupts import raise_if_interrupted
from formation.planner.braking import Braking, braking
from formation.planner.footprint import FootprintPlanner, Place
from formation.planner.passing import COMPARE_S, near_disc, solve_on_merit
from formation.planner.polynomials import counting
from formation.planner.problem import PlanningProblem, Pose
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner

ARRIVAL_SLACK_S = 0.5
"""s: how long after a disc is predicted to leave the goal a lengthened horizon ends."""
REACH = 1.5
"""A horizon is at least this many times the time the goal's distance takes at ``v_max``."""
LONGEST_ARRIVAL_S = 60.0
"""s: a horizon is lengthened for a disc crossing the goal by at most this."""


@dataclass(frozen=True)
class Replanning:
    """Re-solve every ``every`` s over ``horizon`` s (None: the time left)."""

    every: float
    horizon: float | None = None


@dataclass(frozen=True)
class Braked:
    """At ``t`` (s) a re-solve found no plan (``status``, the solver's words): the leader
    braked along its last feasible plan (or, already braking, braked on)."""

    t: float
    status: str


InForce = PlanResult | Braking


@dataclass(frozen=True)
class RecedingPlan:
    """The motions in force, each from its start time ``starts[i]`` (s) until the next: plans,
    and where a re-solve failed the braking along the last; the number of re-solves, how many
    failed, and each re-solve's time (s). A ``LeaderMotion``."""

    plans: tuple[InForce, ...]
    starts: tuple[float, ...]
    replans: int
    failures: int
    solve_times: tuple[float, ...]
    prediction_errors: tuple[float, ...] = ()
    """At each re-solve, how far (m) the discs were from where the last prediction had them."""
    predictions: tuple[tuple[Disc, ...], ...] = ()
    """The discs each of ``plans`` was planned among, as predicted at its start (each disc's
    own time 0 is the plan's start)."""
    braked: tuple[Braked, ...] = ()
    """The re-solves that found no plan, the leader braking."""
    compared: int = 0
    """Re-solves that solved both sides of a disc near the plan in force (at most one every
    :data:`~.passing.COMPARE_S`; none where the other side cannot be cheaper)."""
    later: int = 0
    """Re-solves whose horizon was lengthened, a disc being predicted at the goal
    (:func:`arriving_clear`)."""
    cpu_times: tuple[float, ...] = ()
    """Each re-solve's CPU time (s, the process's), beside its wall-clock ``solve_times``."""

    @property
    def first(self) -> PlanResult:
        first = self.plans[0]
        assert isinstance(first, PlanResult)  # the first plan is solved, or there is none
        return first

    def _in_force(
        self, t: ArrayLike, at: Callable[[InForce, NDArray[np.float64]], NDArray[np.float64]]
    ) -> NDArray[np.float64]:
        """``at(plan, t − start)`` of the plan in force at each of the times ``t`` (the plans
        in force at none of them not evaluated: a receding plan at 10 Hz has hundreds)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        starts = self.starts
        if len(times) and times.min() >= starts[-1]:  # all in the last: no pass over the plans
            return np.array(at(self.plans[-1], times - starts[-1]), order="C")
        which = np.searchsorted(np.asarray(starts), times, side="right") - 1
        out: NDArray[np.float64] | None = None
        for i in np.unique(which[which >= 0]):
            mask = which == i
            values = at(self.plans[i], times[mask] - self.starts[i])
            if out is None:
                out = np.zeros((len(times), values.shape[1]))
            out[mask] = values
        if out is None:  # no times, or all before the first plan
            return np.zeros((len(times), at(self.plans[0], np.zeros(1)).shape[1]))
        return out

    def velocity_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """The leader's ``[v, ω]`` at ``t`` (s), from the plan in force then."""
        return self._in_force(t, lambda plan, at: plan.velocity_at(at))

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]:
        return self._in_force(t, lambda plan, at: plan.pose_at(at))

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        """The leader's ``[v, ω]`` at the RK4 stage times (the rollout's ``LeaderMotion``)."""
        starts = np.arange(steps) * dt
        times = (starts[:, None] + np.array([0.0, 0.5, 1.0]) * dt).ravel()
        return self.velocity_at(times).reshape(steps, 3, 2)


def _shifted(
    planner: Planner, plan: PlanResult, offset: float, problem: PlanningProblem
) -> PlanResult:
    """``plan`` seen from ``offset`` s on, on ``problem``'s horizon: its states and inputs at
    the new mesh's times, as a warm start (the multipliers are the previous ones)."""
    tr, s = planner.transcription, planner.structure
    h = problem.duration / s.intervals
    w = np.array(plan.solution, dtype=float)
    node_t = offset + counting(s.intervals + 1) * h
    point_t = offset + tr.point_steps * h
    w[tr.node_index] = plan.state_at(node_t)
    w[tr.input_index] = plan.input_at(point_t.ravel()).reshape(s.intervals, s.degree, -1)
    return replace(plan, solution=w)


@dataclass(frozen=True)
class Observation:
    """What the leader knows at a re-solve: its own ``pose``, the ``discs`` as it predicts
    them (each from its centre now), how far (m) the discs are from where its last
    prediction had them (``prediction_error``), and the ``time`` (s) all this holds at, where
    it is not the time asked (an observer that samples on its own clock: the plan made from
    it is in force from there; None: the time asked)."""

    pose: Pose
    discs: tuple[Disc, ...]
    prediction_error: float = 0.0
    time: float | None = None


Observer = Callable[[float, RecedingPlan], Observation]
"""What the leader observes at time ``t`` (s), the plans made so far in force until then."""


def _known(problem: PlanningProblem) -> Observer:
    """The plan's own pose and the discs' known constant velocities."""

    def observe(t: float, so_far: RecedingPlan) -> Observation:
        pose = so_far.pose_at([t])[0]
        moved = tuple(o.at(t) for o in problem.obstacles)
        return Observation((float(pose[0]), float(pose[1]), float(pose[2])), moved)

    return observe


def _within(point: NDArray[np.float64], disc: Disc, grown: float) -> tuple[float, float] | None:
    """When (s, from the problem's start) ``disc`` is within ``grown`` of ``point``, as its
    constant-velocity prediction has it; None if never, or if it stands (always or never)."""
    offset = point - np.asarray(disc.center, dtype=float)
    drift = np.asarray(disc.velocity, dtype=float)
    speed2 = float(drift @ drift)
    if speed2 == 0.0:
        return None
    along = float(offset @ drift) / speed2  # when it passes nearest the point
    room = grown**2 - (float(offset @ offset) - along**2 * speed2)
    if room <= 0.0:
        return None
    half = math.sqrt(room / speed2)
    return along - half, along + half


def arriving_clear(problem: PlanningProblem, places: tuple[Place, ...] = ()) -> PlanningProblem:
    """``problem`` with its horizon lengthened, where a disc is predicted within its grown
    radius of the goal, or of a follower's place (``places``, in the leader's frame) at the
    goal, at the horizon's end, until that disc is predicted to have left it
    (:data:`ARRIVAL_SLACK_S` after): a constant-velocity prediction crosses the goal for a
    while, and arriving later, not a narrower margin, is what lets the leader plan to it. A
    disc that stays (too slow to leave within :data:`LONGEST_ARRIVAL_S`) is left for the solve
    to fail on. Lengthened too, to :data:`REACH` times the goal's distance at ``v_max``: a
    leader held up reaches the goal later rather than never."""
    duration = problem.duration
    if problem.v_max is not None:
        far = math.dist(problem.start[:2], problem.goal[:2])
        duration = max(duration, REACH * far / problem.v_max)
    x, y, theta = problem.goal
    c, s = math.cos(theta), math.sin(theta)
    points = [np.array([x + ox * c - oy * s, y + ox * s + oy * c]) for ox, oy in places]
    spans = [
        span
        for o in problem.obstacles
        for point in [np.array([x, y]), *points]
        if (span := _within(point, o, problem.grown_radius(o))) is not None
    ]
    moved = True
    while moved:  # leaving one point's span may enter another's
        moved = False
        for enter, leave in spans:
            if enter < duration < leave:
                duration, moved = leave + ARRIVAL_SLACK_S, True
    if duration == problem.duration or duration > problem.duration + LONGEST_ARRIVAL_S:
        return problem
    return replace(problem, duration=duration)


def plan_receding(
    planner: Planner,
    problem: PlanningProblem,
    replanning: Replanning,
    end: float,
    *,
    observe: Observer | None = None,
    a_max: float | None = None,
) -> RecedingPlan:
    """Plan from ``problem``, then re-solve every ``replanning.every`` s until ``end`` (s) from
    what the leader ``observe``s; a failed re-solve brakes along the last feasible plan at
    ``a_max`` (m/s², None: at once). Raises PlanError only if the first solve fails."""
    observe = observe or _known(problem)
    places = planner.footprint.places if isinstance(planner, FootprintPlanner) else ()
    first = planner.solve(problem)
    plans: list[InForce] = [first]
    starts = [0.0]
    feasible, since = first, 0.0  # the last feasible plan and its start
    predictions = [problem.obstacles]
    times: list[float] = []
    cpu_times: list[float] = []
    errors: list[float] = []
    braked: list[Braked] = []
    compared = later = 0
    last_compared = -math.inf
    rival: tuple[PlanResult, float] | None = None  # the other side's last plan and its start
    t = replanning.every
    while t < end - 1e-9:
        so_far = RecedingPlan(tuple(plans), tuple(starts), len(times), len(braked), tuple(times))
        seen = observe(t, so_far)
        now = t if seen.time is None else seen.time
        errors.append(seen.prediction_error)
        left = max(end - now, 1e-3)
        horizon = left if replanning.horizon is None else min(replanning.horizon, left)
        wanted = replace(problem, start=seen.pose, duration=horizon, obstacles=seen.discs)
        sub = arriving_clear(wanted, places)
        later += sub is not wanted
        clock, cpu = time.perf_counter(), time.process_time()
        try:
            warm = _shifted(planner, feasible, now - since, sub)
            due = now - last_compared >= COMPARE_S - 1e-9
            near = near_disc(feasible, now - since, sub) if due else None
            start = None  # the other side's last plan, shifted where a disc is near
            if near is not None and rival is not None:
                start = _shifted(planner, rival[0], now - rival[1], sub)
            chosen = solve_on_merit(planner, sub, warm, near, start)
            if near is not None:
                compared, last_compared = compared + (chosen.solved > 1), now
            if due:
                rival = None if chosen.rival is None else (chosen.rival, now)
            feasible, since = chosen.plan, now
            plans.append(chosen.plan)
            starts.append(now)
            predictions.append(seen.discs)
        except PlanError as e:
            raise_if_interrupted()  # Ipopt reports Ctrl-C as a failed solve: not a failure
            braked.append(Braked(now, e.status))
            if not isinstance(plans[-1], Braking):
                plans.append(braking(feasible, now - since, a_max))
                starts.append(now)
                predictions.append(seen.discs)
        times.append(time.perf_counter() - clock)
        cpu_times.append(time.process_time() - cpu)
        t += replanning.every
    return RecedingPlan(
        tuple(plans),
        tuple(starts),
        len(times),
        len(braked),
        tuple(times),
        tuple(errors),
        tuple(predictions),
        tuple(braked),
        compared,
        later,
        tuple(cpu_times),
    )


def median_max(values: tuple[float, ...]) -> tuple[float, float]:
    """The median and the largest of ``values`` (NaN, NaN when empty)."""
    if not values:
        return math.nan, math.nan
    return float(np.median(values)), float(max(values))

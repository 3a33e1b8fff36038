"""Receding-horizon planning: the leader's problem re-solved every ``every`` seconds from where
it then is, towards the goal, among the discs as it then predicts them, each solve
warm-started from the previous plan shifted in time. A failed re-solve keeps the plan in force
(it is counted, never fatal): the leader drives on along its last plan, which was feasible
among the discs as last predicted. A disc that has come within the margin (or is predicted
within it of the goal) does not make the re-solve fail: the margin, and the disc itself if
need be, is narrowed for that re-solve to the room the leader has (less :data:`ROOM_SLACK`), so
it plans from where it is and keeps at least that room (counted in ``narrowed``).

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
from formation.planner.problem import PlanningProblem, Pose
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner

ROOM_SLACK = 1e-3
"""m: how much closer to a disc inside the margin than it now is a narrowed re-solve may plan.
A leader that hugs a narrowed disc can come this much closer at each re-solve. With none (a
start exactly on the grown disc) 2 of 9 re-solves of ``tests/test_replanning.py``'s disc
beside the leader were infeasible; with 1 mm, 1 cm or 5 cm none was."""
LEAST_RADIUS = 1e-3
"""m: a disc narrowed to make room is never smaller (the leader then already touches it)."""


@dataclass(frozen=True)
class Replanning:
    """Re-solve every ``every`` s over ``horizon`` s (None: the time left)."""

    every: float
    horizon: float | None = None


@dataclass(frozen=True)
class RecedingPlan:
    """The plans in force, each from its start time ``starts[i]`` (s) until the next; the
    number of re-solves, how many failed, and each re-solve's time (s). A ``LeaderMotion``."""

    plans: tuple[PlanResult, ...]
    starts: tuple[float, ...]
    replans: int
    failures: int
    solve_times: tuple[float, ...]
    prediction_errors: tuple[float, ...] = ()
    """At each re-solve, how far (m) the discs were from where the last prediction had them."""
    predictions: tuple[tuple[Disc, ...], ...] = ()
    """The discs each of ``plans`` was planned among, as predicted at its start (each disc's
    own time 0 is the plan's start)."""
    narrowed: int = 0
    """Re-solves planned with the margin narrowed, a disc having come within it."""

    @property
    def first(self) -> PlanResult:
        return self.plans[0]

    def _in_force(
        self, t: ArrayLike, at: Callable[[PlanResult, NDArray[np.float64]], NDArray[np.float64]]
    ) -> NDArray[np.float64]:
        """``at(plan, t − start)`` of the plan in force at each of the times ``t``."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        which = np.searchsorted(np.asarray(self.starts), times, side="right") - 1
        parts = [
            (mask, at(plan, times[mask] - start))
            for plan, start, mask in zip(
                self.plans, self.starts, (which == i for i in range(len(self.plans))), strict=True
            )
            if mask.any()
        ]
        if not parts:  # no times, or all before the first plan
            return np.zeros((len(times), at(self.plans[0], np.zeros(1)).shape[1]))
        out = np.zeros((len(times), parts[0][1].shape[1]))
        for mask, values in parts:
            out[mask] = values
        return out

    def velocity_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """The leader's ``[v, ω]`` at ``t`` (s), from the plan in force then."""
        return self._in_force(t, PlanResult.velocity_at)

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]:
        return self._in_force(t, PlanResult.pose_at)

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
    tau = tr.scheme.tau
    w = np.array(plan.solution, dtype=float)
    node_t = offset + np.arange(s.intervals + 1) * h
    point_t = offset + (np.arange(s.intervals)[:, None] + tau[None, 1:]) * h
    w[tr.node_index] = plan.state_at(node_t)
    w[tr.input_index] = plan.input_at(point_t.ravel()).reshape(s.intervals, s.degree, -1)
    return replace(plan, solution=w)


@dataclass(frozen=True)
class Observation:
    """What the leader knows at a re-solve: its own ``pose``, the ``discs`` as it predicts
    them (each from its centre now), and how far (m) the discs are from where its last
    prediction had them (``prediction_error``)."""

    pose: Pose
    discs: tuple[Disc, ...]
    prediction_error: float = 0.0


Observer = Callable[[float, RecedingPlan], Observation]
"""What the leader observes at time ``t`` (s), the plans made so far in force until then."""


def _known(problem: PlanningProblem) -> Observer:
    """The plan's own pose and the discs' known constant velocities."""

    def observe(t: float, so_far: RecedingPlan) -> Observation:
        pose = so_far.pose_at([t])[0]
        moved = tuple(o.at(t) for o in problem.obstacles)
        return Observation((float(pose[0]), float(pose[1]), float(pose[2])), moved)

    return observe


def with_room(problem: PlanningProblem) -> PlanningProblem:
    """``problem`` itself if its start and goal are outside every grown disc (the disc where it
    is predicted then); else with its margin narrowed, and a disc with it if even no margin
    would do, to put them :data:`ROOM_SLACK` outside. The margin is one for all obstacles, so
    the walls' clearance narrows with it for that re-solve."""
    room = [  # per disc, what the start and the goal leave of the grown radius
        min(
            math.dist(problem.start[:2], o.center_at(0.0)),
            math.dist(problem.goal[:2], o.center_at(problem.duration)),
        )
        - problem.robot_radius
        for o in problem.obstacles
    ]
    discs = problem.obstacles
    if all(r >= o.radius + problem.margin for r, o in zip(room, discs, strict=True)):
        return problem
    room = [r - ROOM_SLACK for r in room]
    spare = [r - o.radius for r, o in zip(room, discs, strict=True)]
    margin = max(min([problem.margin, *spare]), 0.0)
    narrowed = tuple(
        replace(o, radius=max(min(o.radius, r - margin), LEAST_RADIUS))
        for o, r in zip(discs, room, strict=True)
    )
    return replace(problem, margin=margin, obstacles=narrowed)


def plan_receding(
    planner: Planner,
    problem: PlanningProblem,
    replanning: Replanning,
    end: float,
    *,
    observe: Observer | None = None,
) -> RecedingPlan:
    """Plan from ``problem``, then re-solve every ``replanning.every`` s until ``end`` (s) from
    what the leader ``observe``s. Raises PlanError only if the first solve fails."""
    observe = observe or _known(problem)
    first = planner.solve(problem)
    plans, starts = [first], [0.0]
    predictions = [problem.obstacles]
    times: list[float] = []
    errors: list[float] = []
    failures = narrowed = 0
    t = replanning.every
    while t < end - 1e-9:
        so_far = RecedingPlan(tuple(plans), tuple(starts), len(times), failures, tuple(times))
        seen = observe(t, so_far)
        errors.append(seen.prediction_error)
        left = max(end - t, 1e-3)
        horizon = left if replanning.horizon is None else min(replanning.horizon, left)
        wanted = replace(problem, start=seen.pose, duration=horizon, obstacles=seen.discs)
        sub = with_room(wanted)
        narrowed += sub is not wanted
        clock = time.perf_counter()
        try:
            warm = _shifted(planner, plans[-1], t - starts[-1], sub)
            plans.append(planner.solve(sub, warm=warm))
            starts.append(t)
            predictions.append(seen.discs)
        except PlanError:
            raise_if_interrupted()  # Ipopt reports Ctrl-C as a failed solve: not a failure
            failures += 1
        times.append(time.perf_counter() - clock)
        t += replanning.every
    return RecedingPlan(
        tuple(plans),
        tuple(starts),
        len(times),
        failures,
        tuple(times),
        tuple(errors),
        tuple(predictions),
        narrowed,
    )


def median_max(values: tuple[float, ...]) -> tuple[float, float]:
    """The median and the largest of ``values`` (NaN, NaN when empty)."""
    if not values:
        return math.nan, math.nan
    return float(np.median(values)), float(max(values))

"""Receding-horizon planning: the leader's problem re-solved every ``every`` seconds from where
it then is, towards the goal, among the discs where they will be along the new horizon, each
solve warm-started from the previous plan shifted in time. A failed re-solve keeps the plan in
force (it is counted, never fatal)."""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.interrupts import raise_if_interrupted
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner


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
    w[tr.point_index] = plan.state_at(point_t.ravel()).reshape(s.intervals, s.degree, -1)
    w[tr.input_index] = plan.input_at(point_t.ravel()).reshape(s.intervals, s.degree, -1)
    tr.planes_for(w, problem)
    return replace(plan, solution=w)


def plan_receding(
    planner: Planner, problem: PlanningProblem, replanning: Replanning, end: float
) -> RecedingPlan:
    """Plan from ``problem`` (its discs moving as their velocities say), then re-solve every
    ``replanning.every`` s until ``end`` (s). Raises PlanError only if the first solve fails."""
    first = planner.solve(problem)
    plans, starts, times = [first], [0.0], []
    failures = 0
    t = replanning.every
    while t < end - 1e-9:
        current, since = plans[-1], starts[-1]
        pose = current.state_at([t - since])[0]
        left = max(end - t, 1e-3)
        horizon = left if replanning.horizon is None else min(replanning.horizon, left)
        moved = tuple(o.at(t) for o in problem.obstacles)
        sub = replace(
            problem,
            start=(float(pose[0]), float(pose[1]), float(pose[2])),
            duration=horizon,
            obstacles=moved,
        )
        clock = time.perf_counter()
        try:
            warm = _shifted(planner, current, t - since, sub)
            plans.append(planner.solve(sub, warm=warm))
            starts.append(t)
        except PlanError:
            raise_if_interrupted()  # Ipopt reports Ctrl-C as a failed solve: not a failure
            failures += 1
        times.append(time.perf_counter() - clock)
        t += replanning.every
    return RecedingPlan(tuple(plans), tuple(starts), len(times), failures, tuple(times))


def median_max(values: tuple[float, ...]) -> tuple[float, float]:
    """The median and the largest of ``values`` (NaN, NaN when empty)."""
    if not values:
        return math.nan, math.nan
    return float(np.median(values)), float(max(values))

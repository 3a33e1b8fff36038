"""The passing side chosen on merit: where a disc ahead comes near the plan in force, a
re-solve is solved from the warm start (the side the leader is on) and from a guess round the
disc's other side, and the cheaper feasible plan is kept, so a side taken on a first estimate
of the disc is not kept for that alone."""

from dataclasses import dataclass, replace

import numpy as np

from formation.interrupts import raise_if_interrupted
from formation.planner.guess import initial_states, passing
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.solve import PlanError, Planner

NEAR_M = 1.0
"""m: a disc whose prediction comes within this of the plan in force (beyond its grown radius)
over the horizon has both its sides solved."""
SAMPLES = 200
"""Times at which the plan in force is compared with the discs' predictions."""
COMPARE_S = 1.0
"""s: both sides are solved at most this often (a guess's solve costs several warm ones)."""
KEEP = 1e-3
"""A plan on another side than the warm start's is kept only if cheaper by this fraction (its
cost equal within the solvers' tolerances, the side would flip between re-solves)."""


@dataclass(frozen=True)
class Chosen:
    """The plan kept, how many plans were solved for it, and whether it came from a guess
    (``side``: +1 left, −1 right of the way to the goal) rather than the warm start (0)."""

    plan: PlanResult
    solved: int
    side: float


@dataclass(frozen=True)
class Near:
    """Disc ``index`` comes near the plan in force ahead of the leader, which passes it on
    ``side`` (+1: to the left of the way from start to goal, −1: to its right)."""

    index: int
    side: float


def near_disc(in_force: PlanResult, offset: float, problem: PlanningProblem) -> Near | None:
    """The disc whose prediction comes nearest the plan in force from ``offset`` s into it
    over ``problem``'s horizon, if within :data:`NEAR_M` of its grown radius and not yet
    passed (nearest after now: a disc passed or chasing leaves no side to choose)."""
    if not problem.obstacles:
        return None
    t = np.linspace(0.0, problem.duration, SAMPLES)
    xy = in_force.pose_at(offset + t)[:, :2]
    gaps = [
        np.linalg.norm(xy - o.center_at(t), axis=1) - problem.grown_radius(o)
        for o in problem.obstacles
    ]
    nearest = int(np.argmin([g.min() for g in gaps]))
    when = int(np.argmin(gaps[nearest]))
    if gaps[nearest][when] >= NEAR_M or when == 0:
        return None
    way = np.asarray(problem.goal[:2], float) - np.asarray(problem.start[:2], float)
    off = xy[when] - problem.obstacles[nearest].center_at(t[when])
    return Near(nearest, 1.0 if way[0] * off[1] - way[1] * off[0] >= 0 else -1.0)


def guessed(
    planner: Planner, problem: PlanningProblem, template: PlanResult, path: np.ndarray
) -> PlanResult:
    """A start for ``planner`` along the polyline ``path`` (``template``'s shape, no
    multipliers)."""
    tr, s = planner.transcription, planner.structure
    h = problem.duration / s.intervals
    node_t = np.arange(s.intervals + 1, dtype=float) * h
    point_t = (np.arange(s.intervals, dtype=float)[:, None] + tr.scheme.tau[None, 1:]) * h
    w = np.zeros(tr.size)
    w[tr.node_index], _ = initial_states(problem, node_t, s.model.states, path)
    _, velocity = initial_states(problem, point_t.ravel(), s.model.states, path)
    if s.model.states == 3:
        w[tr.input_index] = velocity.reshape(s.intervals, s.degree, 2)
    if tr.time_index is not None:
        w[tr.time_index] = problem.duration
    return replace(
        template,
        solution=w,
        multipliers_x=np.zeros_like(template.multipliers_x),
        multipliers_g=np.zeros_like(template.multipliers_g),
    )


def solve_on_merit(
    planner: Planner,
    problem: PlanningProblem,
    warm: PlanResult,
    near: Near | None,
) -> Chosen:
    """``problem`` solved from ``warm`` and, with a disc ``near``, from a guess round its
    other side: the cheaper feasible plan. Raises PlanError when neither is found."""
    found: list[tuple[float, PlanResult, float]] = []
    error: PlanError | None = None
    starts = [(0.0, warm)]
    if near is not None:
        other = -near.side
        path = passing(problem, near.index, other)
        starts.append((other, guessed(planner, problem, warm, path)))
    for side, start in starts:
        try:
            plan = planner.solve(problem, warm=start)
        except PlanError as e:
            raise_if_interrupted()  # Ipopt reports Ctrl-C as a failed solve
            error = error or e
            continue
        found.append((plan.cost * (1.0 if side == 0.0 else 1.0 + KEEP), plan, side))
    if not found:
        assert error is not None
        raise error
    _, best, side = min(found, key=lambda f: f[0])
    return Chosen(best, len(starts), side)

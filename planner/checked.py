"""A solver's output made a plan and checked: how far its path reaches into each grown disc
and wall (exactly, from its collocation polynomials) and its command's exact range over every
interval, which the solve tightens against until they hold."""

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from formation.planner.clearance import monomials, point_distance, wall_distance
from formation.planner.collocation import lagrange_basis
from formation.planner.limits import command_range
from formation.planner.polynomials import spaced
from formation.planner.problem import PlanningProblem
from formation.planner.result import PlanResult
from formation.planner.solvers import Solver
from formation.planner.transcription import Transcription

DENSE_SAMPLES = 16
"""Points per interval at which the path is tested for lying inside a wall."""
_DENSE = np.linspace(0.0, 1.0, DENSE_SAMPLES + 1)


def dense(result: PlanResult) -> NDArray[np.float64]:
    """The path's positions ``(N·(DENSE_SAMPLES+1), 2)`` at :data:`DENSE_SAMPLES` steps of
    each interval."""
    basis = lagrange_basis(result.tau, _DENSE)
    positions: NDArray[np.float64] = np.einsum("mj,kjx->kmx", basis, result.state_nodes[..., :2])
    return positions.reshape(-1, 2)


def shortfall(problem: PlanningProblem, result: PlanResult) -> NDArray[np.float64] | None:
    """Per disc, then per wall, how far the planned path reaches into the grown obstacle
    (≤ 0: clear), exactly: the minimum of its collocation polynomials (``clearance``)."""
    if not problem.obstacles and not problem.walls:
        return None
    path = monomials(result.tau, result.state_nodes[:, :, :2])
    h = result.duration / result.intervals
    discs = [
        problem.grown_radius(o)
        - point_distance(path, np.asarray(o.center), np.asarray(o.velocity), h)
        for o in problem.obstacles
    ]
    xy = dense(result) if problem.walls else None  # inside a wall, or outside
    walls = []
    for wall in problem.walls:
        assert xy is not None
        inside = float(wall.distance(xy).min())
        gap = wall_distance(path, wall) if inside > 0 else inside
        walls.append(problem.wall_clearance - gap)
    return np.array(discs + walls)


def checked(
    tr: Transcription,
    problem: PlanningProblem,
    out: dict[str, NDArray[np.float64]],
    p: NDArray[np.float64],
    solved: tuple[Solver, str],
    iterations: int,
    seconds: float,
) -> tuple[PlanResult, NDArray[np.float64] | None, NDArray[np.float64]]:
    """The plan of the unknowns ``out["x"]`` (parameters ``p``), solved by ``solved`` (the
    solver and its status in words) in ``iterations`` and ``seconds``; its
    :func:`shortfall`; and its command's range per interval (``limits.command_range``)."""
    s = tr.structure
    w = np.asarray(out["x"]).ravel()
    duration = tr.horizon(w, problem)
    nodes = w[tr.node_index]
    points = tr.point_values(w, p)
    t = spaced(duration, s.intervals + 1)
    partial = PlanResult(
        t=t,
        state=nodes,
        velocity=np.zeros((len(t), 2)),
        tau=tr.scheme.tau,
        state_nodes=np.concatenate([nodes[:-1, None, :], points], axis=1),
        input_nodes=w[tr.input_index],
        duration=duration,
        cost=float(out["f"][0]),
        status=solved[1],
        iterations=iterations,
        solver=solved[0],
        solve_time_s=seconds,
        clearance=None,
        model=s.model,
        solution=w,
        multipliers_x=np.asarray(out["lam_x"]).ravel(),
        multipliers_g=np.asarray(out["lam_g"]).ravel(),
    )
    reach = shortfall(problem, partial)
    extent = command_range(partial)
    whole = np.empty((2, 2))  # per component, its least and greatest over every interval
    extent[..., 0].min(axis=0, out=whole[:, 0])
    extent[..., 1].max(axis=0, out=whole[:, 1])
    result = replace(
        partial,
        velocity=partial.velocity_at(np.minimum(t, duration * (1 - 1e-12))),
        clearance=None if reach is None else float(-reach.max()),
        command_range=whole,
    )
    return result, reach, extent

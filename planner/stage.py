"""One stage of the collocation NLP as a function of its own unknowns: every stage's rows and
cost are this one function's, applied to its slice of the unknowns (the NLP's rows are never
written twice, and a solver's derivatives can be taken of one stage, not of the whole)."""

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.planner.avoidance import stage_avoidance
from formation.planner.collocation import Collocation
from formation.planner.models import Model


def point_states(
    model: Model,
    start: ca.SX,
    inputs: list[ca.SX],
    scheme: Collocation,
    h: ca.SX,
    *,
    check: bool = True,
) -> list[ca.SX]:
    """The states at an interval's collocation points from its ``start`` state and its
    ``inputs`` there: the collocation equations ``x_j = x_0 + h Σ_l A[j, l] f(x_l, u_l)``
    (``A``: :attr:`Collocation.integral`) solved exactly, one state at a time in the model's
    ``solve_order``, whose rates depend only on what is solved before them (``check``
    verifies that, once per model and scheme is enough)."""
    degree = len(inputs)
    pending = [ca.SX.sym("pending", model.states) for _ in range(degree)]
    parts = [[pending[j][i] for i in range(model.states)] for j in range(degree)]
    integral = ca.DM(scheme.integral)
    for i in model.solve_order:
        rates = ca.vertcat(*(model.rhs(ca.vertcat(*parts[j]), inputs[j])[i] for j in range(degree)))
        if check and ca.depends_on(rates, ca.vertcat(*pending)):
            raise ValueError(f"state {i} of model {model.name} is not solved in order")
        solved = start[i] + h * ca.mtimes(integral, rates)
        for j in range(degree):
            parts[j][i] = solved[j]
    return [ca.vertcat(*parts[j]) for j in range(degree)]


def interval_function(model: Model, scheme: Collocation) -> ca.Function:
    """``(x0, u, h) -> (points (nx, d), end (nx), cost)`` of one interval of length ``h`` from
    its start state and its inputs at the points (``u``: (d·nu), point by point)."""
    degree, nu = scheme.degree, model.inputs
    start, u, h = ca.SX.sym("x0", model.states), ca.SX.sym("u", degree * nu), ca.SX.sym("h")
    inputs = [u[j * nu : (j + 1) * nu] for j in range(degree)]
    points = point_states(model, start, inputs, scheme, h)
    cost = sum(
        float(scheme.weights[j + 1]) * h * model.running_cost(points[j], inputs[j])
        for j in range(degree)
    )
    end = ca.mtimes(ca.horzcat(start, *points), ca.DM(scheme.end))
    return ca.Function("interval", [start, u, h], [ca.horzcat(*points), end, cost])


@dataclass(frozen=True)
class Stage:
    """``function``: ``(z, next, t0, h, shared, lines) -> (cost, rows)`` of the interval from
    ``t0`` of length ``h`` whose start state and inputs are ``z`` (nx, then d·nu) and whose
    next start is ``next``; ``shared`` the parameters every stage reads (the NLP's first
    :attr:`shared` ones), ``lines`` the stage's walls' lines. Its rows: the continuity (``next``
    less the interval's end), then per position (its points, then its end) its disc
    clearances and wall margins, then per point its velocity states (:attr:`bounded`, their
    offsets in the rows: (d, bounded states)), then the rows a transcription adds
    (:class:`Positions`, ≥ 0 where they hold)."""

    function: ca.Function
    shared: int
    continuity: int
    avoidance: int
    bounded: NDArray[np.int64]

    @property
    def rows(self) -> int:
        return int(self.function.size1_out(1))

    def lower_upper(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The rows' bounds, the velocity states' unbounded (the problem's bounds fill them)."""
        added = self.rows - self.continuity - self.avoidance - self.bounded.size
        lower = np.concatenate(
            [
                np.zeros(self.continuity + self.avoidance),
                np.full(self.bounded.size, -np.inf),
                np.zeros(added),
            ]
        )
        upper = np.concatenate(
            [np.zeros(self.continuity), np.full(self.rows - self.continuity, np.inf)]
        )
        return lower, upper


@dataclass(frozen=True)
class Positions:
    """What a stage's added rows may read: the ``states`` (nx, d + 1) at its positions (its
    points, then its end) and their ``times``, the ``discs`` ((x, y, grown radius) each) and
    their ``velocities`` ((vx, vy) each)."""

    states: ca.SX
    times: ca.SX
    discs: ca.SX
    velocities: ca.SX


AddedRows = Callable[[Positions], list[ca.SX]]


def stage_of(
    model: Model,
    scheme: Collocation,
    obstacles: int,
    walls: int,
    added: AddedRows | None = None,
) -> Stage:
    """The stage of ``model`` under ``scheme`` among ``obstacles`` discs and ``walls`` walls,
    with the rows ``added`` makes of its positions; ``shared = [T, time_weight, (x, y, grown
    radius) per disc, clearance per wall, (vx, vy) per disc]``."""
    nx, d = model.states, scheme.degree
    per = d + 1
    z = ca.SX.sym("z", nx + d * model.inputs)
    following, t0, h = ca.SX.sym("next", nx), ca.SX.sym("t0"), ca.SX.sym("h")
    first = 2 + 3 * obstacles
    shared = ca.SX.sym("shared", first + walls + 2 * obstacles)
    lines = ca.SX.sym("lines", 3 * walls * per)
    points, end, cost = interval_function(model, scheme)(z[:nx], z[nx:], h)
    at = ca.horzcat(points, end)
    times = t0 + h * ca.DM([*scheme.tau[1:], 1.0])
    avoid = stage_avoidance(obstacles, walls, per)
    discs, clearances = shared[2:first], shared[first : first + walls]
    velocities = shared[first + walls :]
    rows = [following - end, avoid(at[:2, :], times, discs, velocities, clearances, lines)]
    rows += [at[i, j] for j in range(d) for i in model.bounded_states]
    if added is not None:
        rows += added(Positions(at, times, discs, velocities))
    avoidance = per * (obstacles + walls)
    count = len(model.bounded_states)
    bounded = nx + avoidance + np.arange(d * count, dtype=np.int64).reshape(d, count)
    function = ca.Function(
        "stage",
        [z, following, t0, h, shared, lines],
        [cost, ca.vertcat(*rows)],
        ["z", "next", "t0", "h", "shared", "lines"],
        ["cost", "rows"],
    )
    return Stage(function, shared.numel(), nx, avoidance, bounded)

"""Direct collocation of the leader's problem as one NLP, built once per structure (model, mesh,
number of obstacles, free or fixed time); everything else — start, goal, bounds, obstacle
positions and sizes, the horizon — enters as bounds or parameters, so re-solves reuse it."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.planner.avoidance import WALL_PARAMS, disc_clearances, wall_corners, wall_separations
from formation.planner.collocation import Collocation
from formation.planner.models import Model, model_for
from formation.planner.problem import PlanningProblem

FREE_TIME_RANGE = (0.1, 10.0)
"""Bounds on a free final time, as multiples of the problem's ``duration``."""


@dataclass(frozen=True)
class Structure:
    """What the NLP's shape depends on."""

    model: Model
    intervals: int
    degree: int
    points: str
    obstacles: int
    free_time: bool
    walls: int = 0

    @classmethod
    def of(cls, problem: PlanningProblem) -> "Structure":
        mesh = problem.mesh
        return cls(
            model_for(problem),
            mesh.intervals,
            mesh.degree,
            mesh.points,
            len(problem.obstacles),
            problem.free_time,
            len(problem.walls),
        )


@dataclass(frozen=True)
class Layout:
    """Where one robot's unknowns sit in the decision vector: its states at the interval starts
    ``nodes`` (N+1, nx) and its inputs at the collocation points ``inputs`` (N, d, nu). Its
    states at the collocation points are not unknowns: they follow from the interval's start
    and inputs (:func:`point_states`)."""

    nodes: NDArray[np.int64]
    inputs: NDArray[np.int64]

    @classmethod
    def at(cls, offset: int, structure: Structure) -> "Layout":
        """The nodes, then the inputs, from ``offset`` on."""
        nx, nu = structure.model.states, structure.model.inputs
        n, d = structure.intervals, structure.degree
        sizes = np.cumsum([offset, (n + 1) * nx, n * d * nu])
        return cls(
            np.arange(sizes[0], sizes[1]).reshape(n + 1, nx),
            np.arange(sizes[1], sizes[2]).reshape(n, d, nu),
        )

    @property
    def end(self) -> int:
        return int(max(self.nodes.max(), self.inputs.max())) + 1


@dataclass(frozen=True)
class Collocated:
    """One robot's continuity ``gaps`` (one per interval: the next node less ``ends``, the
    interval's state polynomial at its end), its ``cost`` by the collocation quadrature, and
    its ``states`` at every node and collocation point in time order."""

    gaps: list[ca.SX]
    ends: list[ca.SX]
    cost: ca.SX
    states: list[ca.SX]


def _at(w: ca.SX, index: NDArray[np.int64]) -> ca.SX:
    return w[[int(i) for i in index]]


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


def collocate(w: ca.SX, layout: Layout, model: Model, scheme: Collocation, h: ca.SX) -> Collocated:
    """The direct-collocation equations of one robot whose unknowns sit at ``layout`` in ``w``."""
    intervals, degree = layout.inputs.shape[:2]
    c = scheme
    cost = ca.SX(0)
    gaps: list[ca.SX] = []
    ends: list[ca.SX] = []
    ordered = [_at(w, layout.nodes[0])]
    for k in range(intervals):
        inputs = [_at(w, layout.inputs[k, j]) for j in range(degree)]
        first = _at(w, layout.nodes[k])
        states = [first, *point_states(model, first, inputs, c, h, check=k == 0)]
        for j in range(1, degree + 1):
            cost += float(c.weights[j]) * h * model.running_cost(states[j], inputs[j - 1])
            ordered.append(states[j])
        end = ca.mtimes(ca.horzcat(*states), ca.DM(c.end))
        nxt = _at(w, layout.nodes[k + 1])
        gaps.append(nxt - end)
        ends.append(end)
        ordered.append(nxt)
    return Collocated(gaps, ends, cost, ordered)


def fill_bounds(
    lbx: NDArray[np.float64],
    ubx: NDArray[np.float64],
    layout: Layout,
    model: Model,
    problem: PlanningProblem,
) -> None:
    """State bounds at the nodes and input bounds of one robot, its start and goal pinned (the
    states at the collocation points are bounded by constraints)."""
    x_lo, x_hi, u_lo, u_hi = model.bounds(problem)
    lbx[layout.nodes], ubx[layout.nodes] = x_lo, x_hi
    lbx[layout.inputs], ubx[layout.inputs] = u_lo, u_hi
    rest = [0.0, 0.0] if model.rest_at_ends else []
    for k, pose in ((0, problem.start), (-1, problem.goal)):
        lbx[layout.nodes[k]] = ubx[layout.nodes[k]] = np.array([*pose, *rest])


@dataclass(frozen=True)
class Stages:
    """The NLP's stage structure, for a solver that exploits it (Fatrop): per stage ``k`` the
    states ``nx[k]`` and other unknowns ``nu[k]`` it owns in ``w``, in that order, and its
    ``ng[k]`` constraints after the ``nx[k + 1]`` continuity rows into the next stage that
    lead it."""

    nx: list[int]
    nu: list[int]
    ng: list[int]

    @property
    def count(self) -> int:
        return len(self.nx) - 1


class Transcription:
    """The NLP ``min f(w; p) s.t. lbg ≤ g(w; p) ≤ ubg, lbx ≤ w ≤ ubx``, in stages.

    Stage ``k < N`` of ``w`` holds the state at the start of interval ``k`` (nx), the inputs
    at its collocation points (d, nu) and per wall a separating line ``[n_x, n_y, c]`` for
    each of its positions: its points, then its end (the start of the next interval, whose
    position the interval's polynomial gives: a stage's constraints may only depend on its
    own unknowns; the start of the first is pinned). Stage ``N`` holds the final state. With
    free time the final time comes last. The states at the collocation points are the
    collocation equations solved (:func:`point_states`). ``g`` holds per stage the
    continuity out of it (the next stage's start less the polynomial's end), then the disc
    clearances and wall separations of its positions and the bounds of its points' velocity
    states. ``p = [T, time_weight, (x, y, grown radius) per obstacle, (x, y, half-length,
    half-width, angle, clearance) per wall, (vx, vy) per obstacle]``: a disc moves at its
    velocity from its centre at t = 0."""

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        s = structure
        self.scheme = Collocation.of(s.degree, s.points)
        n, d, nx, nu = s.intervals, s.degree, s.model.states, s.model.inputs
        self.positions = n * (d + 1)
        nodes = np.empty((n + 1, nx), dtype=np.int64)
        inputs = np.empty((n, d, nu), dtype=np.int64)
        planes = np.empty((s.walls, self.positions, 3), dtype=np.int64)
        at = 0
        for k in range(n + 1):
            nodes[k] = np.arange(at, at + nx)
            at += nx
            if k < n:
                inputs[k] = np.arange(at, at + d * nu).reshape(d, nu)
                at += d * nu
            for q in self._stage_positions(k):
                for i in range(s.walls):
                    planes[i, q] = np.arange(at, at + 3)
                    at += 3
        self.layout = Layout(nodes, inputs)
        self.node_index = nodes
        self.input_index = inputs
        self.plane_index = planes
        self.time_index = at if s.free_time else None
        self.size = at + (1 if s.free_time else 0)
        self.n_params = 2 + 3 * s.obstacles + WALL_PARAMS * s.walls + 2 * s.obstacles
        self.nlp, self.lbg, self.ubg = self._build()

    def _stage_positions(self, k: int) -> range:
        """The positions (in time order) of stage ``k``: its interval's points and end (the
        final stage has none)."""
        d = self.structure.degree
        return range(k * (d + 1), (k + 1) * (d + 1) if k < self.structure.intervals else 0)

    def _fractions(self) -> list[float]:
        """The time of every position, as a fraction of the horizon."""
        n = self.structure.intervals
        return [(k + float(t)) / n for k in range(n) for t in [*self.scheme.tau[1:], 1.0]]

    def _build(self) -> tuple[dict[str, ca.SX], NDArray[np.float64], NDArray[np.float64]]:
        s = self.structure
        w = ca.SX.sym("w", self.size)
        p = ca.SX.sym("p", self.n_params)
        horizon = w[self.time_index] if self.time_index is not None else p[0]
        robot = collocate(w, self.layout, s.model, self.scheme, horizon / s.intervals)
        cost = robot.cost + (p[1] * horizon if s.free_time else 0)
        times = [horizon * fraction for fraction in self._fractions()]
        velocities = p[self.n_params - 2 * s.obstacles :]
        first = 2 + 3 * s.obstacles
        walls = [
            wall_corners(p[first + WALL_PARAMS * i : first + WALL_PARAMS * (i + 1)])
            for i in range(s.walls)
        ]
        rows: list[ca.SX] = []
        lbg: list[float] = []
        ubg: list[float] = []
        ng: list[int] = []
        bounded = s.model.bounded_states
        bound_rows = np.empty((s.intervals, s.degree, len(bounded)), dtype=np.int64)
        for k in range(s.intervals + 1):
            if k < s.intervals:
                rows.append(robot.gaps[k])
                lbg += [0.0] * s.model.states
                ubg += [0.0] * s.model.states
            count = len(lbg)
            for q in self._stage_positions(k):
                j = q % (s.degree + 1)
                at = robot.ends[k] if j == s.degree else robot.states[q + 1]
                xy, t = at[:2], times[q]
                rows += disc_clearances([xy], p, s.obstacles, ([t], velocities))
                for i, (corners, clearance) in enumerate(walls):
                    plane = _at(w, self.plane_index[i, q])
                    rows += wall_separations([xy], [plane], corners, clearance)
                lbg += [0.0] * (s.obstacles + 6 * s.walls)
                ubg += [np.inf] * (s.obstacles + 6 * s.walls)
            if k < s.intervals:
                for j in range(s.degree):
                    state = robot.states[k * (s.degree + 1) + 1 + j]
                    bound_rows[k, j] = len(lbg) + np.arange(len(bounded))
                    rows += [state[i] for i in bounded]
                    lbg += [-np.inf] * len(bounded)
                    ubg += [np.inf] * len(bounded)
            ng.append(len(lbg) - count)
        self.bound_rows = bound_rows
        self.equality = np.array(lbg) == np.array(ubg)
        nx = [s.model.states] * (s.intervals + 1)
        nu = [s.degree * s.model.inputs + 3 * s.walls * (s.degree + 1)] * s.intervals
        self.stages = Stages(nx, [*nu, 0], ng)
        g = ca.vertcat(*rows)
        path = ca.horzcat(*[x for q, x in enumerate(robot.states) if q % (s.degree + 1)])
        self.points = ca.Function("points", [w, p], [path])
        return {"x": w, "p": p, "f": cost, "g": g}, np.array(lbg), np.array(ubg)

    def point_values(self, w: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        """The states at the collocation points ``(N, d, nx)`` of the unknowns ``w``."""
        s = self.structure
        values = np.asarray(self.points(w, p)).T
        return values.reshape(s.intervals, s.degree, s.model.states)

    def in_time_order(
        self, nodes: NDArray[np.float64], points: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Node states ``(N+1, nx)`` and point states ``(N, d, nx)`` as the ``(P, nx)`` states
        of the positions in time order (each interval's points, then its end)."""
        staged = np.concatenate([points, nodes[1:, None, :]], axis=1)
        return staged.reshape(-1, nodes.shape[1])

    def params(
        self, problem: PlanningProblem, extra: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """``p`` for ``problem``; ``extra`` (per disc, then per wall, m) grows the obstacles
        further."""
        discs, walls = len(problem.obstacles), len(problem.walls)
        grow = np.zeros(discs + walls) if extra is None else extra
        values = [problem.duration, problem.time_weight]
        for obstacle, more in zip(problem.obstacles, grow[:discs], strict=True):
            if obstacle.path:
                raise ValueError(
                    "the planner plans among discs of constant velocity (a prediction, see "
                    "planner.prediction), not a disc on a path"
                )
            values += [*obstacle.center, problem.grown_radius(obstacle) + more]
        for wall, more in zip(problem.walls, grow[discs:], strict=True):
            half = wall.half
            values += [*wall.center, *half, wall.angle, problem.wall_clearance + more]
        for obstacle in problem.obstacles:
            values += [*obstacle.velocity]
        return np.asarray(values, dtype=float)

    def planes_for(
        self, w: NDArray[np.float64], problem: PlanningProblem, xy: NDArray[np.float64]
    ) -> None:
        """Fill ``w``'s separating lines from the path's positions ``xy`` (P, 2) in time
        order: each the line through the wall's nearest point, normal to the way to the
        position (from the centre where it is inside)."""
        for i, wall in enumerate(problem.walls):
            local = wall.local(xy)
            half = np.asarray(wall.half)
            nearest = np.clip(local, -half, half)
            away = local - nearest
            inside = np.linalg.norm(away, axis=1) < 1e-9
            if inside.any():
                deep = local[inside]
                slack = half - np.abs(deep)
                across = slack[:, 1] <= slack[:, 0]
                way = np.zeros_like(deep)
                way[~across, 0] = np.where(deep[~across, 0] >= 0, 1.0, -1.0)
                way[across, 1] = np.where(deep[across, 1] >= 0, 1.0, -1.0)
                away[inside] = way
            normal_local = away / np.linalg.norm(away, axis=1, keepdims=True)
            c, s = np.cos(wall.angle), np.sin(wall.angle)
            normal = normal_local @ np.array([[c, s], [-s, c]])
            support = np.abs(normal_local) @ half + normal @ np.asarray(wall.center)
            w[self.plane_index[i, :, 0]] = normal[:, 0]
            w[self.plane_index[i, :, 1]] = normal[:, 1]
            w[self.plane_index[i, :, 2]] = support

    def bounds(self, problem: PlanningProblem) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbx, ubx)``: state and input bounds, start and goal pinned, free-time range."""
        lbx, ubx = np.empty(self.size), np.empty(self.size)
        fill_bounds(lbx, ubx, self.layout, self.structure.model, problem)
        lbx[self.plane_index], ubx[self.plane_index] = -np.inf, np.inf
        lbx[self.plane_index[..., :2]], ubx[self.plane_index[..., :2]] = -1.0, 1.0
        if self.time_index is not None:
            lbx[self.time_index] = FREE_TIME_RANGE[0] * problem.duration
            ubx[self.time_index] = FREE_TIME_RANGE[1] * problem.duration
        return lbx, ubx

    def constraint_bounds(
        self, problem: PlanningProblem
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbg, ubg)``: :attr:`lbg` and :attr:`ubg` with the velocity states at the
        collocation points bounded as at the nodes."""
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        x_lo, x_hi, _, _ = self.structure.model.bounds(problem)
        bounded = list(self.structure.model.bounded_states)
        lbg[self.bound_rows], ubg[self.bound_rows] = x_lo[bounded], x_hi[bounded]
        return lbg, ubg

    def horizon(self, w: NDArray[np.float64], problem: PlanningProblem) -> float:
        return float(w[self.time_index]) if self.time_index is not None else problem.duration

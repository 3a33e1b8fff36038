"""Direct collocation of the leader's problem as one NLP, built once per structure (model, mesh,
number of obstacles, free or fixed time); everything else — start, goal, bounds, obstacle
positions and sizes, the horizon — enters as bounds or parameters, so re-solves reuse it."""

import threading
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.planner.buffered import Buffered
from formation.planner.collocation import Collocation
from formation.planner.models import Model, model_for
from formation.planner.problem import PlanningProblem
from formation.planner.stage import Positions, Stage, interval_function, stage_of
from formation.planner.stage import point_states as point_states  # its home before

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

    def transcribe(self) -> "Transcription":
        return Transcription(self)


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


def collocate(w: ca.SX, layout: Layout, model: Model, scheme: Collocation, h: ca.SX) -> Collocated:
    """The direct-collocation equations of one robot whose unknowns sit at ``layout`` in ``w``
    (each interval one call of :func:`interval_function`, which CasADi inlines)."""
    intervals, degree = layout.inputs.shape[:2]
    interval = interval_function(model, scheme)
    cost = ca.SX(0)
    gaps: list[ca.SX] = []
    ends: list[ca.SX] = []
    ordered = [_at(w, layout.nodes[0])]
    for k in range(intervals):
        first = _at(w, layout.nodes[k])
        points, end, piece = interval(first, _at(w, layout.inputs[k].ravel()), h)
        cost += piece
        ordered += [points[:, j] for j in range(degree)]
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
    pin_ends(lbx, ubx, layout, model, problem)


def pin_ends(
    lbx: NDArray[np.float64],
    ubx: NDArray[np.float64],
    layout: Layout,
    model: Model,
    problem: PlanningProblem,
) -> None:
    """The start and goal states of one robot pinned (at rest, where its model says)."""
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

    Stage ``k < N`` of ``w`` holds the state at the start of interval ``k`` (nx) and the
    inputs at its collocation points (d, nu); stage ``N`` the final state; with free time the
    final time comes last. The states at the collocation points are the collocation equations
    solved (:func:`point_states`). A stage's positions are its points, then its end: the
    start of the next interval, where the interval's polynomial puts it (a stage's
    constraints may depend on its own unknowns only; the first start is pinned). ``g`` holds
    per stage the continuity out of it (the next start less the polynomial's end), then per
    position its disc clearances and wall margins, then its points' velocity states (bounded
    by ``lbg``/``ubg``, as the nodes' are by ``lbx``/``ubx``).

    ``p = [T, time_weight, (x, y, grown radius) per disc, clearance per wall, (vx, vy) per
    disc, the walls' lines (walls, P, 3)]``: a disc moves at its velocity from its centre at
    t = 0; a position keeps beyond its line to each wall (:func:`~.avoidance.wall_margin`)."""

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        s = structure
        self.scheme = Collocation.of(s.degree, s.points)
        n, d, nx, nu = s.intervals, s.degree, s.model.states, s.model.inputs
        self.position_count = n * (d + 1)
        nodes = np.empty((n + 1, nx), dtype=np.int64)
        inputs = np.empty((n, d, nu), dtype=np.int64)
        at = 0
        for k in range(n + 1):
            nodes[k] = np.arange(at, at + nx)
            at += nx
            if k < n:
                inputs[k] = np.arange(at, at + d * nu).reshape(d, nu)
                at += d * nu
        self.layout = Layout(nodes, inputs)
        self.node_index = nodes
        self.input_index = inputs
        self.time_index = at if s.free_time else None
        self.size = at + (1 if s.free_time else 0)
        first = 2 + 3 * s.obstacles + s.walls + 2 * s.obstacles
        count = 3 * s.walls * self.position_count
        shape = (s.walls, self.position_count, 3)
        self.plane_index = np.arange(first, first + count).reshape(shape)
        self.n_params = first + count
        steps = np.arange(n)[:, None]
        self.point_steps = steps + self.scheme.tau[None, 1:]
        """``(N, d)``: each collocation point's time in intervals from the start."""
        self._position_steps = (steps + np.append(self.scheme.tau[1:], 1.0)[None, :]).ravel()
        self.point_steps.flags.writeable = self._position_steps.flags.writeable = False
        self._limits: dict[tuple[float, float | None, float | None], tuple[Any, ...]] = {}
        self.stage: Stage = stage_of(s.model, self.scheme, s.obstacles, s.walls, self.added_rows)
        self.nlp, self.lbg, self.ubg = self._build()

    def _build(self) -> tuple[dict[str, ca.SX], NDArray[np.float64], NDArray[np.float64]]:
        s = self.structure
        w = ca.SX.sym("w", self.size)
        p = ca.SX.sym("p", self.n_params)
        horizon = w[self.time_index] if self.time_index is not None else p[0]
        h = horizon / s.intervals
        stage = self.stage
        shared = p[: stage.shared]
        per = s.degree + 1
        costs: list[ca.SX] = []
        rows: list[ca.SX] = []
        for k in range(s.intervals):
            lines = _at(p, self.plane_index[:, k * per : (k + 1) * per].transpose(1, 0, 2).ravel())
            z = _at(w, self.stage_index[k])
            cost, g = stage.function(z, _at(w, self.node_index[k + 1]), k * h, h, shared, lines)
            costs.append(cost)
            rows.append(g)
        lower, upper = stage.lower_upper()
        self.bound_rows = stage.rows * np.arange(s.intervals)[:, None, None] + stage.bounded
        lbg, ubg = np.tile(lower, s.intervals), np.tile(upper, s.intervals)
        self.equality = lbg == ubg
        nx = [s.model.states] * (s.intervals + 1)
        nu = [s.degree * s.model.inputs] * s.intervals
        ng = [stage.rows - stage.continuity] * s.intervals
        self.stages = Stages(nx, [*nu, 0], [*ng, 0])
        robot = collocate(w, self.layout, s.model, self.scheme, h)
        path = ca.horzcat(*[x for q, x in enumerate(robot.states) if q % (s.degree + 1)])
        self.points = ca.Function("points", [w, p], [path])
        # Called on arrays in place where its output is dense (a third of a millisecond a
        # call saved, of converting to DM and back), under a lock: transcriptions are shared.
        self._points = Buffered(self.points) if self.points.sparsity_out(0).is_dense() else None
        self._points_lock = threading.Lock()
        cost = ca.SX(0)
        for piece in costs:
            cost += piece
        cost += p[1] * horizon if s.free_time else 0
        return {"x": w, "p": p, "f": cost, "g": ca.vertcat(*rows)}, lbg, ubg

    def added_rows(self, at: Positions) -> list[ca.SX]:
        """Rows each stage adds after its own (≥ 0 where they hold), of its positions: none
        here; a subclass's (:class:`~formation.planner.stage.Positions`)."""
        return []

    @property
    def stage_index(self) -> NDArray[np.int64]:
        """``(N, nx + d·nu)``: where each stage's start state and inputs sit in ``w``."""
        n = self.structure.intervals
        return np.concatenate([self.node_index[:n], self.input_index.reshape(n, -1)], axis=1)

    def point_values(self, w: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
        """The states at the collocation points ``(N, d, nx)`` of the unknowns ``w``."""
        s = self.structure
        if self._points is None:
            values = np.asarray(self.points(w, p)).T
        else:
            with self._points_lock:
                values = self._points.values(i0=w, i1=p)["o0"]
        return values.reshape(s.intervals, s.degree, s.model.states)

    def in_time_order(
        self, nodes: NDArray[np.float64], points: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Node states ``(N+1, nx)`` and point states ``(N, d, nx)`` as the ``(P, nx)`` states
        of the positions in time order (each interval's points, then its end)."""
        staged = np.concatenate([points, nodes[1:, None, :]], axis=1)
        return staged.reshape(-1, nodes.shape[1])

    def position_times(self, duration: float) -> NDArray[np.float64]:
        """The times (P,) of the positions in time order over a horizon of ``duration`` s."""
        return np.asarray(self._position_steps * duration / self.structure.intervals)

    def params(
        self,
        problem: PlanningProblem,
        extra: NDArray[np.float64] | None = None,
        planes: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``p`` for ``problem``; ``extra`` (per disc, then per wall, m) grows the obstacles
        further; ``planes`` (walls, P, 3) are the walls' lines (:meth:`planes_for`), needed
        when there are walls."""
        discs, walls = len(problem.obstacles), len(problem.walls)
        if walls and planes is None:
            raise ValueError("a problem with walls needs their lines: see planes_for")
        grow = np.zeros(discs + walls) if extra is None else extra
        values = [problem.duration, problem.time_weight]
        for obstacle, more in zip(problem.obstacles, grow[:discs], strict=True):
            if obstacle.path:
                raise ValueError(
                    "the planner plans among discs of constant velocity (a prediction, see "
                    "planner.prediction), not a disc on a path"
                )
            values += [*obstacle.center, problem.grown_radius(obstacle) + more]
        values += [problem.wall_clearance + more for more in grow[discs:]]
        for obstacle in problem.obstacles:
            values += [*obstacle.velocity]
        lines = [] if planes is None or not walls else list(np.asarray(planes).ravel())
        return np.asarray(values + lines, dtype=float)

    def planes_for(self, problem: PlanningProblem, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """The walls' lines ``(walls, P, 3)`` for the path's positions ``xy`` (P, 2) in time
        order: per position a unit normal ``n`` and the wall's support ``c = max n·v`` over
        its corners, the line through the wall's nearest point, normal to the way to the
        position (from the centre where it is inside)."""
        planes = np.empty((len(problem.walls), len(xy), 3))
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
            planes[i] = np.column_stack([normal, support])
        return planes

    def positions(self, w: NDArray[np.float64], problem: PlanningProblem) -> NDArray[np.float64]:
        """The positions ``(P, 2)`` in time order of the unknowns ``w``."""
        p = np.zeros(self.n_params)
        p[0] = problem.duration
        points = self.point_values(w, p)
        return self.in_time_order(w[self.node_index], points)[:, :2]

    def bounds(self, problem: PlanningProblem) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbx, ubx)``: state and input bounds, start and goal pinned, free-time range."""
        lower, upper, _, _ = self._limits_of(problem)
        lbx, ubx = lower.copy(), upper.copy()
        pin_ends(lbx, ubx, self.layout, self.structure.model, problem)
        if self.time_index is not None:
            lbx[self.time_index] = FREE_TIME_RANGE[0] * problem.duration
            ubx[self.time_index] = FREE_TIME_RANGE[1] * problem.duration
        return lbx, ubx

    def constraint_bounds(
        self, problem: PlanningProblem
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbg, ubg)``: :attr:`lbg` and :attr:`ubg` with the velocity states at the
        collocation points bounded as at the nodes."""
        _, _, lbg, ubg = self._limits_of(problem)
        return lbg.copy(), ubg.copy()

    def _limits_of(self, problem: PlanningProblem) -> tuple[NDArray[np.float64], ...]:
        """``(lbx, ubx, lbg, ubg)`` of ``problem``'s velocity bounds, its start and goal not
        pinned: made once per bounds (the model's depend on these three only), not per solve
        (a fifth of a re-solve's set-up)."""
        key = (problem.v_min, problem.v_max, problem.w_max)
        found = self._limits.get(key)
        if found is None:
            lbx, ubx = np.empty(self.size), np.empty(self.size)
            fill_bounds(lbx, ubx, self.layout, self.structure.model, problem)
            lbg, ubg = self.lbg.copy(), self.ubg.copy()
            x_lo, x_hi, _, _ = self.structure.model.bounds(problem)
            bounded = list(self.structure.model.bounded_states)
            lbg[self.bound_rows], ubg[self.bound_rows] = x_lo[bounded], x_hi[bounded]
            if len(self._limits) >= 16:
                self._limits.clear()
            found = self._limits[key] = (lbx, ubx, lbg, ubg)
        return found

    def horizon(self, w: NDArray[np.float64], problem: PlanningProblem) -> float:
        return float(w[self.time_index]) if self.time_index is not None else problem.duration

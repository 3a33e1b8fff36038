"""Direct collocation of the leader's problem as one NLP, built once per structure (model, mesh,
number of obstacles, free or fixed time); everything else — start, goal, bounds, obstacle
positions and sizes, the horizon — enters as bounds or parameters, so re-solves reuse it."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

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
    ``nodes`` (N+1, nx), at the collocation points ``points`` (N, d, nx), and its inputs at the
    collocation points ``inputs`` (N, d, nu)."""

    nodes: NDArray[np.int64]
    points: NDArray[np.int64]
    inputs: NDArray[np.int64]

    @classmethod
    def at(cls, offset: int, structure: Structure) -> "Layout":
        nx, nu = structure.model.states, structure.model.inputs
        n, d = structure.intervals, structure.degree
        sizes = np.cumsum([offset, (n + 1) * nx, n * d * nx, n * d * nu])
        return cls(
            np.arange(sizes[0], sizes[1]).reshape(n + 1, nx),
            np.arange(sizes[1], sizes[2]).reshape(n, d, nx),
            np.arange(sizes[2], sizes[3]).reshape(n, d, nu),
        )

    @property
    def end(self) -> int:
        return int(self.inputs.ravel()[-1]) + 1


@dataclass(frozen=True)
class Collocated:
    """One robot's collocation and continuity ``equalities``, its ``cost`` by the collocation
    quadrature, and its ``states`` at every node and collocation point in time order."""

    equalities: list[ca.SX]
    cost: ca.SX
    states: list[ca.SX]


def _at(w: ca.SX, index: NDArray[np.int64]) -> ca.SX:
    return ca.vertcat(*(w[int(i)] for i in index))


def collocate(w: ca.SX, layout: Layout, model: Model, scheme: Collocation, h: ca.SX) -> Collocated:
    """The direct-collocation equations of one robot whose unknowns sit at ``layout`` in ``w``."""
    intervals, degree = layout.points.shape[:2]
    c = scheme
    cost = ca.SX(0)
    equalities: list[ca.SX] = []
    ordered = [_at(w, layout.nodes[0])]
    for k in range(intervals):
        states = [_at(w, layout.nodes[k])]
        states += [_at(w, layout.points[k, j]) for j in range(degree)]
        for j in range(1, degree + 1):
            u = _at(w, layout.inputs[k, j - 1])
            slope = sum(c.derivative[r, j] * states[r] for r in range(degree + 1))
            equalities.append(h * model.rhs(states[j], u) - slope)
            cost += c.weights[j] * h * model.running_cost(states[j], u)
            ordered.append(states[j])
        end = sum(c.end[r] * states[r] for r in range(degree + 1))
        nxt = _at(w, layout.nodes[k + 1])
        equalities.append(end - nxt)
        ordered.append(nxt)
    return Collocated(equalities, cost, ordered)


def fill_bounds(
    lbx: NDArray[np.float64],
    ubx: NDArray[np.float64],
    layout: Layout,
    model: Model,
    problem: PlanningProblem,
) -> None:
    """State and input bounds of one robot, its start and goal pinned."""
    x_lo, x_hi, u_lo, u_hi = model.bounds(problem)
    lbx[layout.nodes], ubx[layout.nodes] = x_lo, x_hi
    lbx[layout.points], ubx[layout.points] = x_lo, x_hi
    lbx[layout.inputs], ubx[layout.inputs] = u_lo, u_hi
    rest = [0.0, 0.0] if model.rest_at_ends else []
    for k, pose in ((0, problem.start), (-1, problem.goal)):
        lbx[layout.nodes[k]] = ubx[layout.nodes[k]] = np.array([*pose, *rest])


WALL_PARAMS = 6
"""Per wall in ``p``: centre x, y, half-length, half-width, angle, clearance."""


def wall_separations(positions: list[ca.SX], planes: list[ca.SX], wall: ca.SX) -> list[ca.SX]:
    """Separating lines (≥ 0 when they hold) between each position and a wall: a normal ``n``
    with ``|n| ≤ 1`` and an offset ``c`` per position (``planes[k] = [n_x, n_y, c]``) with the
    wall's corners on one side (``n·v ≤ c``) and the position at least the clearance beyond
    (``n·q − c ≥ clearance``, so its distance to the line, ``(n·q − c)/|n|``, is too). Such a
    line exists exactly when the position is that far from the rectangle."""
    cx, cy, a, b, angle, clearance = (wall[i] for i in range(WALL_PARAMS))
    c, s = ca.cos(angle), ca.sin(angle)
    corners = [
        ca.vertcat(cx + c * u - s * v, cy + s * u + c * v)
        for u, v in ((a, b), (-a, b), (-a, -b), (a, -b))
    ]
    found = []
    for q, plane in zip(positions, planes, strict=True):
        n, offset = plane[:2], plane[2]
        found.append(ca.dot(n, q) - offset - clearance)
        found += [offset - ca.dot(n, corner) for corner in corners]
        found.append(1 - ca.sumsqr(n))
    return found


def disc_clearances(
    positions: list[ca.SX],
    p: ca.SX,
    obstacles: int,
    moving: tuple[list[ca.SX], ca.SX] | None = None,
) -> list[ca.SX]:
    """``|q − centre|² − grown²`` (≥ 0 outside) of every position and obstacle ``i`` whose
    ``(x, y, grown radius)`` is ``p[2 + 3i : 5 + 3i]``; with ``moving = (times, velocities)``
    the centre moves at ``velocities[2i : 2i + 2]`` and position ``k`` is at ``times[k]``."""
    clearances = []
    for i in range(obstacles):
        centre, grown = p[2 + 3 * i : 4 + 3 * i], p[4 + 3 * i]
        if moving is None:
            clearances += [ca.sumsqr(q - centre) - grown**2 for q in positions]
            continue
        times, velocities = moving
        drift = velocities[2 * i : 2 * i + 2]
        clearances += [
            ca.sumsqr(q - (centre + t * drift)) - grown**2
            for q, t in zip(positions, times, strict=True)
        ]
    return clearances


class Transcription:
    """The NLP ``min f(w; p) s.t. lbg ≤ g(w; p) ≤ ubg, lbx ≤ w ≤ ubx``.

    ``w`` holds the states at the interval starts (N+1, nx), the states at the collocation
    points (N, d, nx), the inputs at the collocation points (N, d, nu), with free time the
    final time, and per wall a separating line ``[n_x, n_y, c]`` for each of the path's
    positions (nodes and collocation points in time order). ``p = [T, time_weight,
    (x, y, grown radius) per obstacle, (x, y, half-length, half-width, angle, clearance) per
    wall, (vx, vy) per obstacle]``: a disc moves at its velocity from its centre at t = 0."""

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        s = structure
        self.scheme = Collocation.of(s.degree, s.points)
        self.layout = Layout.at(0, s)
        self.node_index = self.layout.nodes
        self.point_index = self.layout.points
        self.input_index = self.layout.inputs
        self.time_index = self.layout.end if s.free_time else None
        start = self.layout.end + (1 if s.free_time else 0)
        self.position_index = self._positions()
        count = len(self.position_index)
        self.plane_index = np.arange(start, start + 3 * count * s.walls).reshape(s.walls, count, 3)
        self.size = start + 3 * count * s.walls
        self.n_params = 2 + 3 * s.obstacles + WALL_PARAMS * s.walls + 2 * s.obstacles
        self.nlp, self.lbg, self.ubg = self._build()

    def _positions(self) -> NDArray[np.int64]:
        """``(P, 2)`` indices of x and y of every node and collocation point in time order."""
        rows = [self.node_index[0, :2]]
        for k in range(self.structure.intervals):
            rows += [self.point_index[k, j, :2] for j in range(self.structure.degree)]
            rows.append(self.node_index[k + 1, :2])
        return np.array(rows)

    def _fractions(self) -> list[float]:
        """The time of every position of :meth:`_positions`, as a fraction of the horizon."""
        tau = self.scheme.tau
        n = self.structure.intervals
        found = [0.0]
        for k in range(n):
            found += [(k + float(t)) / n for t in tau[1:]]
            found.append((k + 1) / n)
        return found

    def _build(self) -> tuple[dict[str, ca.SX], NDArray[np.float64], NDArray[np.float64]]:
        s, c = self.structure, self.scheme
        w = ca.SX.sym("w", self.size)
        p = ca.SX.sym("p", self.n_params)
        horizon = w[self.time_index] if self.time_index is not None else p[0]
        h = horizon / s.intervals
        robot = collocate(w, self.layout, s.model, c, h)
        cost, equalities = robot.cost, robot.equalities
        positions = [x[:2] for x in robot.states]
        times = [horizon * fraction for fraction in self._fractions()]
        velocities = p[self.n_params - 2 * s.obstacles :]
        clearances = disc_clearances(positions, p, s.obstacles, (times, velocities))
        first = 2 + 3 * s.obstacles
        for i in range(s.walls):
            planes = [_at(w, self.plane_index[i, k]) for k in range(len(positions))]
            wall = p[first + WALL_PARAMS * i : first + WALL_PARAMS * (i + 1)]
            clearances += wall_separations(positions, planes, wall)
        if s.free_time:
            cost += p[1] * horizon
        g = ca.vertcat(*equalities, *clearances)
        n_eq = sum(e.numel() for e in equalities)
        lbg = np.concatenate([np.zeros(n_eq), np.zeros(len(clearances))])
        ubg = np.concatenate([np.zeros(n_eq), np.full(len(clearances), np.inf)])
        return {"x": w, "p": p, "f": cost, "g": g}, lbg, ubg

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

    def planes_for(self, w: NDArray[np.float64], problem: PlanningProblem) -> None:
        """Fill ``w``'s separating lines from its path: each the line through the wall's
        nearest point, normal to the way to the position (from the centre where it is inside).
        """
        xy = w[self.position_index]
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

    def horizon(self, w: NDArray[np.float64], problem: PlanningProblem) -> float:
        return float(w[self.time_index]) if self.time_index is not None else problem.duration

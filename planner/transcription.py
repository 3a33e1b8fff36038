"""Direct collocation of the leader's problem as one NLP, built once per structure (model, mesh,
number of obstacles, free or fixed time); everything else — start, goal, bounds, obstacle
positions and sizes, the horizon — enters as bounds or parameters, so re-solves reuse it."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from planner.collocation import Collocation
from planner.models import Model, model_for
from planner.problem import PlanningProblem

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
        )


class Transcription:
    """The NLP ``min f(w; p) s.t. lbg ≤ g(w; p) ≤ ubg, lbx ≤ w ≤ ubx``.

    ``w`` holds the states at the interval starts (N+1, nx), the states at the collocation
    points (N, d, nx), the inputs at the collocation points (N, d, nu) and, with free time, the
    final time. ``p = [T, time_weight, (x, y, grown radius) per obstacle]``."""

    def __init__(self, structure: Structure) -> None:
        self.structure = structure
        s = structure
        self.scheme = Collocation.of(s.degree, s.points)
        nx, nu, n, d = s.model.states, s.model.inputs, s.intervals, s.degree
        sizes = [(n + 1) * nx, n * d * nx, n * d * nu, 1 if s.free_time else 0]
        offsets = np.cumsum([0, *sizes])
        self.size = int(offsets[-1])
        self.node_index = np.arange(offsets[0], offsets[1]).reshape(n + 1, nx)
        self.point_index = np.arange(offsets[1], offsets[2]).reshape(n, d, nx)
        self.input_index = np.arange(offsets[2], offsets[3]).reshape(n, d, nu)
        self.time_index = int(offsets[3]) if s.free_time else None
        self.n_params = 2 + 3 * s.obstacles
        self.nlp, self.lbg, self.ubg = self._build()

    def _build(self) -> tuple[dict[str, ca.SX], NDArray[np.float64], NDArray[np.float64]]:
        s, c = self.structure, self.scheme
        w = ca.SX.sym("w", self.size)
        p = ca.SX.sym("p", self.n_params)
        horizon = w[self.time_index] if self.time_index is not None else p[0]
        h = horizon / s.intervals
        cost = ca.SX(0)
        equalities: list[ca.SX] = []
        positions: list[ca.SX] = [self._at(w, self.node_index[0])[:2]]
        for k in range(s.intervals):
            states = [self._at(w, self.node_index[k])]
            states += [self._at(w, self.point_index[k, j]) for j in range(s.degree)]
            for j in range(1, s.degree + 1):
                u = self._at(w, self.input_index[k, j - 1])
                slope = sum(c.derivative[r, j] * states[r] for r in range(s.degree + 1))
                equalities.append(h * s.model.rhs(states[j], u) - slope)
                cost += c.weights[j] * h * s.model.running_cost(states[j], u)
                positions.append(states[j][:2])
            end = sum(c.end[r] * states[r] for r in range(s.degree + 1))
            equalities.append(end - self._at(w, self.node_index[k + 1]))
            positions.append(self._at(w, self.node_index[k + 1])[:2])
        clearances = []
        for i in range(s.obstacles):
            centre, grown = p[2 + 3 * i : 4 + 3 * i], p[4 + 3 * i]
            clearances += [ca.sumsqr(q - centre) - grown**2 for q in positions]
        if s.free_time:
            cost += p[1] * horizon
        g = ca.vertcat(*equalities, *clearances)
        n_eq = sum(e.numel() for e in equalities)
        lbg = np.concatenate([np.zeros(n_eq), np.zeros(len(clearances))])
        ubg = np.concatenate([np.zeros(n_eq), np.full(len(clearances), np.inf)])
        return {"x": w, "p": p, "f": cost, "g": g}, lbg, ubg

    @staticmethod
    def _at(w: ca.SX, index: NDArray[np.int64]) -> ca.SX:
        return ca.vertcat(*(w[int(i)] for i in index))

    def params(
        self, problem: PlanningProblem, extra: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """``p`` for ``problem``; ``extra`` (per obstacle, m) grows the discs further."""
        grow = np.zeros(len(problem.obstacles)) if extra is None else extra
        values = [problem.duration, problem.time_weight]
        for obstacle, more in zip(problem.obstacles, grow, strict=True):
            values += [*obstacle.center, problem.grown_radius(obstacle) + more]
        return np.asarray(values, dtype=float)

    def bounds(self, problem: PlanningProblem) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbx, ubx)``: state and input bounds, start and goal pinned, free-time range."""
        model = self.structure.model
        x_lo, x_hi, u_lo, u_hi = model.bounds(problem)
        lbx, ubx = np.empty(self.size), np.empty(self.size)
        lbx[self.node_index], ubx[self.node_index] = x_lo, x_hi
        lbx[self.point_index], ubx[self.point_index] = x_lo, x_hi
        lbx[self.input_index], ubx[self.input_index] = u_lo, u_hi
        rest = [0.0, 0.0] if model.rest_at_ends else []
        for k, pose in ((0, problem.start), (-1, problem.goal)):
            pinned = np.array([*pose, *rest])
            lbx[self.node_index[k]] = ubx[self.node_index[k]] = pinned
        if self.time_index is not None:
            lbx[self.time_index] = FREE_TIME_RANGE[0] * problem.duration
            ubx[self.time_index] = FREE_TIME_RANGE[1] * problem.duration
        return lbx, ubx

    def horizon(self, w: NDArray[np.float64], problem: PlanningProblem) -> float:
        return float(w[self.time_index]) if self.time_index is not None else problem.duration

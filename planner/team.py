"""The centralized plan: every robot of a formation in one direct-collocation NLP, for comparison
with planning the leader alone and letting feedback hold the formation.

Each robot is a kinematic unicycle transcribed by direct collocation on the leader's mesh, but
with its states at the collocation points as unknowns and the collocation equations as
constraints (the leader's planner solves those equations for them): the shape error couples
every robot's points, and as unknowns they keep the NLP's Hessian sparse (measured at 12
robots: the eliminated form took 19.7 s to build and 15.6 s to solve, this one 6.7 s and
16.6 s). The NLP
couples the robots by pairwise separations at every node and collocation point and by a cost on
the formation's shape error, beside Σ ∫ v² + ω² dt."""

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.obstacles import Disc
from formation.control.model.unicycle import castor
from formation.planner.avoidance import disc_clearances
from formation.planner.collocation import Collocation
from formation.planner.guess import initial_states
from formation.planner.ipopt import ipopt_options
from formation.planner.models import KINEMATIC
from formation.planner.polynomials import evaluate
from formation.planner.problem import Mesh, PlanningProblem, Pose
from formation.planner.solve import PlanError, status_words
from formation.planner.transcription import Collocated, Layout, Structure, fill_bounds


@dataclass(frozen=True)
class Block:
    """One robot's unknowns in the team's NLP: ``layout`` (nodes and inputs) and its states at
    the collocation points ``points`` (N, d, 3)."""

    layout: Layout
    points: NDArray[np.int64]

    @classmethod
    def at(cls, offset: int, structure: Structure) -> "Block":
        layout = Layout.at(offset, structure)
        n, d = structure.intervals, structure.degree
        return cls(layout, np.arange(layout.end, layout.end + n * d * 3).reshape(n, d, 3))

    @property
    def end(self) -> int:
        return int(self.points.ravel()[-1]) + 1


def collocate_points(w: ca.SX, block: Block, scheme: Collocation, h: ca.SX) -> Collocated:
    """The collocation equations of one robot with its point states as unknowns, as ``gaps``
    (per interval the collocation residuals at its points, then the continuity)."""
    c, degree = scheme, scheme.degree

    def pick(index: NDArray[np.int64]) -> ca.SX:
        return w[[int(i) for i in index.ravel()]]

    cost = ca.SX(0)
    gaps: list[ca.SX] = []
    ends: list[ca.SX] = []
    ordered = [pick(block.layout.nodes[0])]
    for k in range(block.points.shape[0]):
        states = [pick(block.layout.nodes[k])]
        states += [pick(block.points[k, j]) for j in range(degree)]
        matrix = ca.horzcat(*states)
        for j in range(1, degree + 1):
            u = pick(block.layout.inputs[k, j - 1])
            slope = ca.mtimes(matrix, ca.DM(c.derivative[:, j]))
            gaps.append(h * KINEMATIC.rhs(states[j], u) - slope)
            cost += float(c.weights[j]) * h * KINEMATIC.running_cost(states[j], u)
            ordered.append(states[j])
        end = ca.mtimes(matrix, ca.DM(c.end))
        nxt = pick(block.layout.nodes[k + 1])
        gaps.append(nxt - end)
        ends.append(end)
        ordered.append(nxt)
    return Collocated(gaps, ends, cost, ordered)


@dataclass(frozen=True)
class KeepBearing:
    """Hold robot ``follower``'s castor at ``l`` (m) and bearing ``psi`` (rad) from ``leader``'s
    axle centre (robot indices)."""

    leader: int
    follower: int
    l: float
    psi: float


@dataclass(frozen=True)
class KeepDistances:
    """Hold robot ``follower``'s castor at ``l = (l1, l2)`` (m) from two leaders' axle centres."""

    leaders: tuple[int, int]
    follower: int
    l: tuple[float, float]


Keep = KeepBearing | KeepDistances


@dataclass(frozen=True)
class TeamProblem:
    """All robots from ``starts`` to ``goals`` in ``duration`` (s), each a disc of
    ``robot_radius`` (m) avoiding the ``obstacles`` grown by ``margin`` and every other robot by
    ``2 robot_radius + margin``; ``keep`` lists the formation's shape, weighted by
    ``formation_weight`` (1/s) in the cost; ``d`` (m) is the castor offset the shape uses."""

    starts: tuple[Pose, ...]
    goals: tuple[Pose, ...]
    duration: float
    keep: tuple[Keep, ...]
    d: float
    obstacles: tuple[Disc, ...] = ()
    robot_radius: float = 0.0
    margin: float = 0.0
    v_min: float = 0.0
    v_max: float | None = None
    w_max: float | None = None
    formation_weight: float = 10.0
    mesh: Mesh = field(default_factory=lambda: Mesh(intervals=30))

    @property
    def robots(self) -> int:
        return len(self.starts)

    def single(self, robot: int) -> PlanningProblem:
        """Robot ``robot``'s own problem (its bounds, obstacles and guess)."""
        return PlanningProblem(
            start=self.starts[robot],
            goal=self.goals[robot],
            duration=self.duration,
            obstacles=self.obstacles,
            robot_radius=self.robot_radius,
            margin=self.margin,
            v_min=self.v_min,
            v_max=self.v_max,
            w_max=self.w_max,
            mesh=self.mesh,
        )


@dataclass(frozen=True)
class TeamPlan:
    """A solved team plan: ``tau`` (d+1,) and ``state_nodes`` (R, N, d+1, 3) the collocation
    polynomials, ``input_nodes`` (R, N, d, 2); the cost, Ipopt's status in words, iterations,
    and the NLP's build and solve times."""

    tau: NDArray[np.float64]
    state_nodes: NDArray[np.float64]
    input_nodes: NDArray[np.float64]
    duration: float
    cost: float
    status: str
    iterations: int
    build_time_s: float
    solve_time_s: float

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Every robot's pose ``(len(t), R, 3)`` on the collocation polynomials."""
        return evaluate(self.tau, self.state_nodes, t, self.duration)

    def velocity_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Every robot's ``[v, ω]`` ``(len(t), R, 2)``."""
        return evaluate(self.tau[1:], self.input_nodes, t, self.duration)


def _shape_error(keep: Keep, states: list[ca.SX], d: float) -> ca.SX:
    """Squared shape error of one follower at one time, from all robots' ``states``."""
    me = castor(states[keep.follower], d)
    if isinstance(keep, KeepBearing):
        lead = states[keep.leader]
        bearing = lead[2] + keep.psi
        place = lead[:2] + keep.l * ca.vertcat(ca.cos(bearing), ca.sin(bearing))
        return ca.sumsqr(me - place)
    error = ca.SX(0)
    for leader, length in zip(keep.leaders, keep.l, strict=True):
        error += (ca.norm_2(me - states[leader][:2]) - length) ** 2
    return error


class TeamPlanner:
    """The NLP of a team problem, built on construction (timed in ``build_time_s``)."""

    def __init__(
        self, problem: TeamProblem, *, verbose: bool = False, time_limit: float | None = None
    ) -> None:
        start = time.perf_counter()
        self.problem = problem
        self.time_limit = time_limit
        single = problem.single(0)
        self.structure = Structure.of(single)
        self.scheme = Collocation.of(self.structure.degree, self.structure.points)
        blocks, offset = [], 0
        for _ in range(problem.robots):
            blocks.append(Block.at(offset, self.structure))
            offset = blocks[-1].end
        self.blocks = blocks
        self.size = offset
        self._build(verbose)
        self.build_time_s = time.perf_counter() - start

    def _build(self, verbose: bool) -> None:
        pr, s = self.problem, self.structure
        w = ca.SX.sym("w", self.size)
        p = ca.SX.sym("p", 2 + 3 * len(pr.obstacles))
        h = ca.SX(pr.duration / s.intervals)
        robots = [collocate_points(w, block, self.scheme, h) for block in self.blocks]
        cost = sum((r.cost for r in robots), ca.SX(0))
        equalities = [e for r in robots for e in r.gaps]
        inequalities = []
        for r in robots:
            inequalities += disc_clearances([x[:2] for x in r.states], p[2:])
        separation = 2 * pr.robot_radius + pr.margin
        for a in range(pr.robots):
            for b in range(a + 1, pr.robots):
                inequalities += [
                    ca.sumsqr(xa[:2] - xb[:2]) - separation**2
                    for xa, xb in zip(robots[a].states, robots[b].states, strict=True)
                ]
        # The shape error by the collocation quadrature: states at the points of each interval.
        per_interval = s.degree + 1
        for k in range(s.intervals):
            for j in range(1, s.degree + 1):
                at = [r.states[k * per_interval + j] for r in robots]
                weight = pr.formation_weight * self.scheme.weights[j] * h
                cost += weight * sum(_shape_error(keep, at, pr.d) for keep in pr.keep)
        n_eq = sum(e.numel() for e in equalities)
        self.lbg = np.concatenate([np.zeros(n_eq), np.zeros(len(inequalities))])
        self.ubg = np.concatenate([np.zeros(n_eq), np.full(len(inequalities), np.inf)])
        nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*equalities, *inequalities)}
        options = ipopt_options(verbose, time_limit=self.time_limit)
        self.solver = ca.nlpsol("team", "ipopt", nlp, options)

    def _guess(self, pr: TeamProblem) -> NDArray[np.float64]:
        s = self.structure
        h = pr.duration / s.intervals
        node_t = np.arange(s.intervals + 1, dtype=float) * h
        point_t = (np.arange(s.intervals, dtype=float)[:, None] + self.scheme.tau[None, 1:]) * h
        w = np.zeros(self.size)
        for robot, block in enumerate(self.blocks):
            single = pr.single(robot)
            w[block.layout.nodes], _ = initial_states(single, node_t, 3)
            states, velocity = initial_states(single, point_t.ravel(), 3)
            w[block.points] = states.reshape(s.intervals, s.degree, 3)
            w[block.layout.inputs] = velocity.reshape(s.intervals, s.degree, 2)
        return w

    def solve(self, problem: TeamProblem | None = None) -> TeamPlan:
        """Plan ``problem`` (by default the one built for; another must differ only in its
        starts, goals, bounds and obstacles' places), as :meth:`Planner.solve` does. Raises
        PlanError when Ipopt finds no plan."""
        pr = self.problem if problem is None else problem
        built = self.problem
        same = (pr.robots, pr.keep, pr.d, pr.duration, pr.mesh, pr.formation_weight)
        if same != (
            built.robots,
            built.keep,
            built.d,
            built.duration,
            built.mesh,
            built.formation_weight,
        ) or len(pr.obstacles) != len(built.obstacles):
            raise ValueError("problem structure differs from the one this planner was built for")
        lbx, ubx = np.empty(self.size), np.empty(self.size)
        for robot, block in enumerate(self.blocks):
            fill_bounds(lbx, ubx, block.layout, KINEMATIC, pr.single(robot))
            lbx[block.points], ubx[block.points] = -np.inf, np.inf
        params = [pr.duration, 0.0]
        for o in pr.obstacles:
            params += [*o.center, pr.single(0).grown_radius(o)]
        start = time.perf_counter()
        out = self.solver(
            x0=self._guess(pr), lbx=lbx, ubx=ubx, lbg=self.lbg, ubg=self.ubg, p=params
        )
        seconds = time.perf_counter() - start
        stats = self.solver.stats()
        if not stats["success"]:
            raw = str(stats["return_status"])
            raise PlanError(status_words(raw), "try more intervals or a longer duration")
        w = np.asarray(out["x"]).ravel()
        nodes = np.stack(
            [
                np.concatenate([w[block.layout.nodes][:-1, None], w[block.points]], axis=1)
                for block in self.blocks
            ]
        )
        inputs = np.stack([w[block.layout.inputs] for block in self.blocks])
        return TeamPlan(
            tau=self.scheme.tau,
            state_nodes=nodes,
            input_nodes=inputs,
            duration=pr.duration,
            cost=float(out["f"]),
            status=status_words(str(stats["return_status"])),
            iterations=int(stats["iter_count"]),
            build_time_s=self.build_time_s,
            solve_time_s=seconds,
        )

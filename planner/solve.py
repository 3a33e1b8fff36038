"""Solving the leader's problem: cheap impossibilities first, Ipopt on the collocation NLP, then
the clearance of the dense path and its velocity limits over whole intervals checked, and the
discs and the intervals' bounds tightened until they hold."""

import contextlib
import math
import sys
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.interrupts import raise_if_interrupted
from formation.planner.clearance import monomials, point_distance, wall_distance
from formation.planner.collocation import lagrange_basis
from formation.planner.guess import initial_states
from formation.planner.ipopt import ipopt_options
from formation.planner.limits import LIMIT_TOL, command_range, limit_excess, tighten
from formation.planner.problem import PlanningProblem
from formation.planner.progress import Report, SolveProgress
from formation.planner.result import PlanResult
from formation.planner.transcription import Structure, Transcription

DENSE_SAMPLES = 16
"""Points per interval at which the path's clearance is checked."""
TIGHTEN_ROUNDS = 6
CLEARANCE_TOL = 1e-7

HINTS = {
    "Infeasible_Problem_Detected": "the obstacles may block every path, or the bounds are too "
    "tight for the duration: try free_time = true, a longer duration or a smaller margin",
    "Maximum_Iterations_Exceeded": "try more intervals, free_time = true or a longer duration",
    "Restoration_Failed": "the problem may be infeasible: check that the goal is reachable "
    "around the obstacles within the velocity bounds",
    "Local_Infeasibility": "no feasible path was found from the guess: the obstacles may "
    "block the way; try moving them apart, a smaller margin or free_time = true",
}
DEFAULT_HINT = "try more intervals, a longer duration or free_time = true"


class PlanError(Exception):
    """No plan: ``status`` in words and a ``hint`` for the user."""

    def __init__(self, status: str, hint: str) -> None:
        self.status = status
        self.hint = hint
        super().__init__(f"{status}; {hint}")


def status_words(status: str) -> str:
    return status.replace("_", " ").lower()


def check_feasible(problem: PlanningProblem) -> None:
    """Raise PlanError on impossibilities that need no solve."""
    for name, pose, when in (("start", problem.start, 0.0), ("goal", problem.goal, None)):
        for i, obstacle in enumerate(problem.obstacles):
            at = obstacle.center_at(problem.duration if when is None else when)
            gap = math.dist(pose[:2], at) - problem.grown_radius(obstacle)
            if gap < 0:
                raise PlanError(
                    f"the {name} ({pose[0]:g}, {pose[1]:g}) lies inside obstacle {i}",
                    f"grown by robot radius + margin it reaches {-gap:.3g} m past the {name}; "
                    f"move the {name} or the obstacle",
                )
        for i, wall in enumerate(problem.walls):
            gap = float(wall.distance(pose[:2])) - problem.wall_clearance
            if gap < 0:
                raise PlanError(
                    f"the {name} ({pose[0]:g}, {pose[1]:g}) is within reach of wall {i}",
                    f"the robot (radius + margin) would overlap it by {-gap:.3g} m; "
                    f"move the {name} or the wall",
                )
    if problem.v_max is not None and problem.v_max <= problem.v_min:
        raise PlanError("empty speed range", f"v_max must exceed v_min = {problem.v_min:g}")
    if not problem.free_time and problem.v_max is not None:
        distance = math.dist(problem.start[:2], problem.goal[:2])
        if distance > problem.v_max * problem.duration:
            raise PlanError(
                "bounds too tight for the duration",
                f"{distance:.3g} m in {problem.duration:g} s needs v >= "
                f"{distance / problem.duration:.3g} m/s but v_max = {problem.v_max:g}; "
                "give a longer duration or free_time = true",
            )


class Planner:
    """The NLP of one problem structure, built once and reused for re-solves of problems that
    share it (other start, goal, bounds, obstacle positions and sizes, horizon)."""

    def __init__(
        self, problem: PlanningProblem, *, verbose: bool = False, progress: Report | None = None
    ) -> None:
        self.problem = problem
        self.structure = Structure.of(problem)
        self.transcription = Transcription(self.structure)
        self.verbose = verbose
        tr = self.transcription
        self._progress = (
            None
            if progress is None
            else SolveProgress(tr.size, len(tr.lbg), tr.lbg, tr.ubg, progress)
        )
        self._cold = self._solver(warm=False)
        self._warm_solver: ca.Function | None = None  # built at the first warm start

    @property
    def _warm(self) -> ca.Function:
        """The warm-started solver, built when first needed (a plan made once never is; it
        took 1.4 s of corridor_bend's 4.8 s build)."""
        if self._warm_solver is None:
            self._warm_solver = self._solver(warm=True)
        return self._warm_solver

    def _solver(self, warm: bool) -> ca.Function:
        """Ipopt on the NLP; a cold solve (a first plan, the long one) reports progress."""
        options = ipopt_options(self.verbose, warm=warm)
        if self._progress is not None and not warm:
            options["iteration_callback"] = self._progress
        return ca.nlpsol("leader", "ipopt", self.transcription.nlp, options)

    def _call(self, solver: ca.Function, **arguments: Any) -> dict[str, ca.DM]:
        """One Ipopt solve; its log (``verbose``) goes to stderr, so stdout stays the
        command's own (``--json`` output stays valid JSON)."""
        if self._progress is not None:
            self._progress.start()
        if not self.verbose:
            return dict(solver(**arguments))
        with contextlib.redirect_stdout(sys.stderr):
            return dict(solver(**arguments))

    def _sagitta(self, problem: PlanningProblem) -> NDArray[np.float64]:
        """Per obstacle, how deep a path wrapping the grown disc dips between two neighbouring
        constraint points: ``s² / (8 ρ)`` with ``s`` their spacing at the guessed speed."""
        s = self.structure
        reach = math.dist(problem.start[:2], problem.goal[:2]) + sum(
            math.pi * problem.grown_radius(o) for o in problem.obstacles
        )
        spacing = reach / (s.intervals * (s.degree + 1))
        return np.array([spacing**2 / (8 * problem.grown_radius(o)) for o in problem.obstacles])

    def _guess(self, problem: PlanningProblem) -> NDArray[np.float64]:
        tr, s = self.transcription, self.structure
        tau = tr.scheme.tau
        h = problem.duration / s.intervals
        node_t = np.arange(s.intervals + 1, dtype=float) * h
        point_t = (np.arange(s.intervals, dtype=float)[:, None] + tau[None, 1:]) * h
        w = np.zeros(tr.size)
        states, _ = initial_states(problem, node_t, s.model.states)
        w[tr.node_index] = states
        states, velocity = initial_states(problem, point_t.ravel(), s.model.states)
        w[tr.point_index] = states.reshape(s.intervals, s.degree, -1)
        if s.model.states == 3:
            w[tr.input_index] = velocity.reshape(s.intervals, s.degree, 2)
        if tr.time_index is not None:
            w[tr.time_index] = problem.duration
        tr.planes_for(w, problem)
        return w

    def solve(
        self, problem: PlanningProblem | None = None, *, warm: PlanResult | None = None
    ) -> PlanResult:
        """Plan ``problem`` (by default the one built for: any of its structure will do); from
        ``warm`` (a previous result of this structure) if given. Raises PlanError when no plan
        is found."""
        problem = self.problem if problem is None else problem
        if Structure.of(problem) != self.structure:
            raise ValueError("problem structure differs from the one this planner was built for")
        check_feasible(problem)
        tr = self.transcription
        lbx, ubx = tr.bounds(problem)
        extra = np.concatenate([1.5 * self._sagitta(problem), np.zeros(len(problem.walls))])
        start = time.perf_counter()
        guess: dict[str, Any]
        if warm is not None:
            guess = dict(x0=warm.solution, lam_x0=warm.multipliers_x, lam_g0=warm.multipliers_g)
        else:
            guess = dict(x0=self._guess(problem))
        iterations = 0
        for _ in range(TIGHTEN_ROUNDS):
            solver = self._warm if "lam_g0" in guess else self._cold
            p = tr.params(problem, extra)
            out = self._call(solver, lbx=lbx, ubx=ubx, lbg=tr.lbg, ubg=tr.ubg, p=p, **guess)
            stats = solver.stats()
            iterations += int(stats["iter_count"])
            if not stats["success"]:
                raise_if_interrupted()  # a Ctrl-C that stopped Ipopt is not a failed plan
                raw = str(stats["return_status"])
                raise PlanError(status_words(raw), HINTS.get(raw, DEFAULT_HINT))
            guess = dict(x0=out["x"], lam_x0=out["lam_x"], lam_g0=out["lam_g"])
            result, shortfall = self._result(
                problem, out, stats, iterations, time.perf_counter() - start
            )
            clear = shortfall is None or shortfall.max() <= CLEARANCE_TOL
            excess = limit_excess(result, problem)
            within = bool(excess.max() <= LIMIT_TOL)
            if clear and within:
                return result
            if shortfall is not None and not clear:
                extra += np.where(shortfall > CLEARANCE_TOL, 1.5 * shortfall + 1e-3, 0.0)
            if not within:
                tighten(lbx, ubx, tr, excess)
        what = "cuts an obstacle" if not clear else "passes a velocity limit between its points"
        raise PlanError(
            f"the planned path {what}",
            f"after {TIGHTEN_ROUNDS} tightenings it still does; use more intervals",
        )

    def _dense(self, result: PlanResult) -> NDArray[np.float64]:
        local = np.linspace(0.0, 1.0, DENSE_SAMPLES + 1)
        basis = lagrange_basis(result.tau, local)
        dense: NDArray[np.float64] = np.einsum("mj,kjx->kmx", basis, result.state_nodes[:, :, :2])
        return dense.reshape(-1, 2)

    def _shortfall(
        self, problem: PlanningProblem, result: PlanResult
    ) -> NDArray[np.float64] | None:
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
        xy = self._dense(result)  # samples only tell a path inside a wall from one outside
        walls = []
        for wall in problem.walls:
            inside = float(wall.distance(xy).min())
            gap = wall_distance(path, wall) if inside > 0 else inside
            walls.append(problem.wall_clearance - gap)
        return np.array(discs + walls)

    def _result(
        self,
        problem: PlanningProblem,
        out: dict[str, ca.DM],
        stats: dict[str, Any],
        iterations: int,
        seconds: float,
    ) -> tuple[PlanResult, NDArray[np.float64] | None]:
        tr, s = self.transcription, self.structure
        w = np.asarray(out["x"]).ravel()
        duration = tr.horizon(w, problem)
        nodes = w[tr.node_index]
        state_nodes = np.concatenate([nodes[:-1, None, :], w[tr.point_index]], axis=1)
        inputs = w[tr.input_index]
        t = np.linspace(0.0, duration, s.intervals + 1)
        partial = PlanResult(
            t=t,
            state=nodes,
            velocity=np.zeros((len(t), 2)),
            tau=tr.scheme.tau,
            state_nodes=state_nodes,
            input_nodes=inputs,
            duration=duration,
            cost=float(out["f"]),
            status=status_words(str(stats["return_status"])),
            iterations=iterations,
            solve_time_s=seconds,
            clearance=None,
            model=s.model,
            solution=w,
            multipliers_x=np.asarray(out["lam_x"]).ravel(),
            multipliers_g=np.asarray(out["lam_g"]).ravel(),
        )
        shortfall = self._shortfall(problem, partial)
        extent = command_range(partial)
        result = replace(
            partial,
            velocity=partial.velocity_at(np.minimum(t, duration * (1 - 1e-12))),
            clearance=None if shortfall is None else float(-shortfall.max()),
            command_range=np.stack([extent[..., 0].min(axis=0), extent[..., 1].max(axis=0)], -1),
        )
        return result, shortfall


def plan(problem: PlanningProblem, verbose: bool = False) -> PlanResult:
    """Build the NLP for ``problem`` and solve it. Raises PlanError when no plan is found."""
    return Planner(problem, verbose=verbose).solve()

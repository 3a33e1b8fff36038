"""Solving the leader's problem: cheap impossibilities first, Ipopt on the collocation NLP, then
the clearance of the dense path and its velocity limits over whole intervals checked, and the
discs and the intervals' bounds tightened until they hold."""

import contextlib
import math
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from formation.control.model.obstacles import Disc
from formation.interrupts import raise_if_interrupted
from formation.planner import builds, checked
from formation.planner.guess import initial_states, waypoints
from formation.planner.limits import LIMIT_TOL, limit_excess, tighten
from formation.planner.problem import PlanningProblem
from formation.planner.progress import FatropLog, Report, SolveProgress
from formation.planner.result import PlanResult
from formation.planner.solvers import HANDOVER_VIOLATION, Solver, Start, start_among
from formation.planner.transcription import Structure

TIGHTEN_ROUNDS = 6
LINE_ROUNDS = 12
"""Re-solves in which the walls' lines are re-derived from the last solution, besides the
tightenings. Each solution is clear of the walls at its positions whatever the lines
(:func:`~formation.planner.avoidance.wall_margin`) and is feasible for the next lines, so the
cost only falls; a plan whose lines still move after these is checked and kept as it is."""
LINE_TOL = 1e-3
"""How far (in the unit normals) the walls' lines may move between two solutions that are
taken as settled. Measured: a 1.2 m square across a 30-interval path settles at cost
6.528509479 under 1e-3 and under 1e-6 alike, and stops 8.4e-5 above it under 1e-2;
corridor_bend takes 167 iterations under 1e-3 and 343 under 1e-5, for costs within 2e-8."""
CLEARANCE_TOL = 1e-7
ROW_TOL = 1e-5
"""How far a re-solve stopped at its looser tolerance (:data:`~.solvers.WARM_TOLERANCE`) may
leave a bound or a row's bound (a defect, the start, a follower's place clear of a disc) and
be kept: 10 µm in the positions (measured: 7e-6 at the worst over 680 of crossing_walk's
re-solves). One that leaves more is solved on to the solver's own tolerance."""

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


def _centre_at(disc: Disc, t: float) -> Sequence[float]:
    """``disc.center_at(t)`` bit for bit (a disc of constant velocity: its centre plus ``t``
    times its velocity, per coordinate), in floats rather than arrays."""
    if disc.path:
        return [float(c) for c in disc.center_at(t)]
    (x, y), (vx, vy) = disc.center, disc.velocity
    return [float(x) + t * float(vx), float(y) + t * float(vy)]


def check_feasible(problem: PlanningProblem) -> None:
    """Raise PlanError on impossibilities that need no solve."""
    for name, pose, when in (("start", problem.start, 0.0), ("goal", problem.goal, None)):
        for i, obstacle in enumerate(problem.obstacles):
            at = _centre_at(obstacle, problem.duration if when is None else when)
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
    share it (other start, goal, bounds, obstacle positions and sizes, horizon).

    ``solver``: None (the default) solves with Fatrop where the horizon is fixed, with Ipopt
    where Fatrop fails (:data:`~formation.planner.solvers.FATROP_MAX_ITERATIONS`) and where
    the final time is free; a :class:`Solver` uses that one only. ``compiled=False`` keeps the
    solvers on CasADi's functions of the whole NLP (:attr:`.builds.Setting.compiled`): the
    same iterates, slower."""

    def __init__(
        self,
        problem: PlanningProblem,
        *,
        verbose: bool = False,
        progress: Report | None = None,
        solver: Solver | None = None,
        compiled: bool = True,
    ) -> None:
        self.problem = problem
        self.compiled = compiled
        self.structure = Structure.of(problem)
        if solver is Solver.FATROP and self.structure.free_time:
            raise ValueError("Fatrop needs a fixed horizon: free_time couples every stage")
        self.transcription = builds.transcription(self.recipe)
        self.verbose = verbose
        self.solvers: tuple[Solver, ...]
        if solver is not None:
            self.solvers = (solver,)
        elif self.structure.free_time:
            self.solvers = (Solver.IPOPT,)
        else:
            self.solvers = (Solver.FATROP, Solver.IPOPT)
        tr = self.transcription
        self._progress = (
            None
            if progress is None
            else SolveProgress(tr.size, len(tr.lbg), tr.lbg, tr.ubg, progress)
        )
        self._own: dict[tuple[Solver, bool, Start, bool], builds.Built] = {}
        if progress is not None and compiled:
            builds.announce(self.recipe, self.solvers[0], progress)
        self._solver(self.solvers[0], warm=False)

    @property
    def recipe(self) -> builds.Recipe:
        """What this planner's NLP is made from: its problem's structure (a subclass may add
        rows); planners of equal recipes share one build."""
        return self.structure

    def _solver(
        self, which: Solver, warm: bool, start: Start = Start.NEAR, *, exact: bool = False
    ) -> builds.Built:
        """``which`` on the NLP, built when first needed (a plan made once never needs the
        warm one) and shared with the other planners of the structure
        (:mod:`~formation.planner.builds`), unless it prints. A cold solve (a first plan, the
        long one) reports progress: Ipopt's through this planner's callback, Fatrop's from its
        log, which it prints on a solver's first run only; so both are this planner's own.
        ``start``: where a warm start lies among the discs (Fatrop's
        :func:`~.solvers.initial_mu`); ``exact``: a cold solve at the solver's own tolerance,
        never a re-solve's."""
        reports = self._progress is not None and not warm
        log = reports and which is Solver.FATROP
        if not warm or which is not Solver.FATROP:
            start = Start.NEAR
        resolve = not warm and which is Solver.FATROP and self._resolving and not exact
        setting = builds.Setting(which, warm, self.verbose, log, self.compiled, start, resolve)
        if not (reports or self.verbose):
            return builds.solver(self.recipe, setting)
        key = (which, warm, start, resolve)
        if key not in self._own:
            callback = self._progress if reports else None
            self._own[key] = builds.build(self.recipe, setting, callback)
        return self._own[key]

    def _call(
        self, built: builds.Built, which: Solver, **arguments: Any
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any]]:
        """One solve, its output and statistics; its log (``verbose``) goes to stderr, so
        stdout stays the command's own (``--json`` output stays valid JSON). Fatrop's cold
        solves log for the progress."""
        echo: TextIO | None = sys.stderr if self.verbose else None
        log: TextIO | FatropLog | None = echo
        cold = "lam_g0" not in arguments
        if self._progress is not None and which is Solver.FATROP and cold:
            log = FatropLog(self._progress, echo)
        echoes = contextlib.nullcontext() if log is None else contextlib.redirect_stdout(log)
        with built.lock, echoes:
            out, stats = built.call(**arguments)
            if which is Solver.FATROP and not stats["success"]:
                built.renew()
            if built.loud:
                builds.quiet_fatrop()
        return out, stats

    def _run(
        self, warm: bool, start: Start, **arguments: Any
    ) -> tuple[dict[str, NDArray[np.float64]], dict[str, Any], Solver, int]:
        """Solve with each of :attr:`solvers` in turn until one succeeds: its output, stats,
        which it was and the iterations of all tried. Ipopt after a failed Fatrop starts warm
        from Fatrop's last iterate if that is feasible (Fatrop fails near the optimum, see
        :data:`~formation.planner.solvers.FATROP_MAX_ITERATIONS`), else from the guess."""
        iterations = 0
        for which in self.solvers:
            out, stats = self._call(self._solver(which, warm, start), which, **arguments)
            raise_if_interrupted()  # a Ctrl-C during the solve, which the solver swallowed
            iterations += int(stats["iter_count"])
            loose = which is Solver.FATROP and (warm or self._resolving)
            if stats["success"] and loose and not self._violation(out, arguments) <= ROW_TOL:
                # Stopped at a re-solve's tolerance with a row or bound off by more than
                # ROW_TOL: solved on from there to the solver's own.
                arguments = arguments | dict(x0=out["x"])
                exact = self._solver(which, False, exact=True)
                out, stats = self._call(exact, which, **arguments)
                raise_if_interrupted()
                iterations += int(stats["iter_count"])
            if stats["success"]:
                break
            if which is Solver.FATROP and self._feasible(out, arguments):
                warm = True
                arguments |= dict(x0=out["x"], lam_x0=out["lam_x"], lam_g0=out["lam_g"])
        return out, stats, which, iterations

    @staticmethod
    def _violation(out: dict[str, NDArray[np.float64]], arguments: dict[str, Any]) -> float:
        """How far the solution ``out`` leaves its bounds and rows' bounds at the worst (not
        a number where it is not one)."""
        x, g = (np.asarray(out[k], dtype=float).ravel() for k in ("x", "g"))
        gaps = [
            arguments["lbx"] - x,
            x - arguments["ubx"],
            arguments["lbg"] - g,
            g - arguments["ubg"],
        ]
        worst = max(float(np.max(v, initial=-np.inf)) for v in gaps)
        return worst if np.all(np.isfinite(x)) else float("nan")

    @classmethod
    def _feasible(cls, out: dict[str, NDArray[np.float64]], arguments: dict[str, Any]) -> bool:
        return bool(cls._violation(out, arguments) <= HANDOVER_VIOLATION)

    @property
    def _resolving(self) -> bool:
        """Whether a cold solve is a re-solve from a guess, which stops at a warm one's
        tolerance (:data:`~.solvers.WARM_TOLERANCE`): none here."""
        return False

    @property
    def places(self) -> tuple[tuple[float, float], ...]:
        """Points in the leader's frame (m) whose NLP rows keep them clear of the discs besides
        the leader's own position: none here."""
        return ()

    def _start(self, problem: PlanningProblem, w: NDArray[np.float64]) -> Start:
        """Where the start ``w`` puts the leader and :attr:`places` among the discs over its
        positions (:func:`~.solvers.start_among`)."""
        tr = self.transcription
        if problem.walls or not problem.obstacles:
            return Start.NEAR if problem.walls else Start.CLEAR
        p = np.zeros(tr.n_params)
        p[0] = problem.duration
        poses = tr.in_time_order(w[tr.node_index], tr.point_values(w, p))[:, :3]
        return start_among(problem, poses, tr.position_times(problem.duration), self.places)

    def _sagitta(self, problem: PlanningProblem) -> NDArray[np.float64]:
        """Per obstacle, how deep a path wrapping the grown disc dips between two neighbouring
        constraint points: ``s² / (8 ρ)`` with ``s`` their spacing at the guessed speed."""
        s = self.structure
        reach = math.dist(problem.start[:2], problem.goal[:2]) + sum(
            math.pi * problem.grown_radius(o) for o in problem.obstacles
        )
        spacing = reach / (s.intervals * (s.degree + 1))
        return np.array([spacing**2 / (8 * problem.grown_radius(o)) for o in problem.obstacles])

    def _guess(self, problem: PlanningProblem) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The unknowns of the initial guess, and its positions (P, 2) in time order."""
        tr, s = self.transcription, self.structure
        tau = tr.scheme.tau
        h = problem.duration / s.intervals
        node_t = np.arange(s.intervals + 1, dtype=float) * h
        point_t = (np.arange(s.intervals, dtype=float)[:, None] + tau[None, 1:]) * h
        w = np.zeros(tr.size)
        path = waypoints(problem)
        nodes, _ = initial_states(problem, node_t, s.model.states, path)
        w[tr.node_index] = nodes
        points, velocity = initial_states(problem, point_t.ravel(), s.model.states, path)
        points = points.reshape(s.intervals, s.degree, -1)
        if s.model.states == 3:
            w[tr.input_index] = velocity.reshape(s.intervals, s.degree, 2)
        if tr.time_index is not None:
            w[tr.time_index] = problem.duration
        return w, tr.in_time_order(nodes, points)[:, :2]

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
        lbg, ubg = tr.constraint_bounds(problem)
        extra = np.concatenate([1.5 * self._sagitta(problem), np.zeros(len(problem.walls))])
        start = time.perf_counter()
        if self._progress is not None:
            self._progress.start()  # the iterations count on over the rounds
        guess: dict[str, Any]
        if warm is not None:
            guess = dict(x0=warm.solution, lam_x0=warm.multipliers_x, lam_g0=warm.multipliers_g)
            xy = tr.positions(warm.solution, problem) if problem.walls else None
        else:
            w, xy = self._guess(problem)
            guess = dict(x0=w)
        among = Start.NEAR if warm is None else self._start(problem, warm.solution)
        # The walls' lines, from the positions solved for last; none to derive without walls.
        planes = None if xy is None or not problem.walls else tr.planes_for(problem, xy)
        iterations = tightenings = moves = 0
        while True:
            p = tr.params(problem, extra, planes)
            out, stats, which, count = self._run(
                warm is not None, among, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p, **guess
            )
            iterations += count
            if not stats["success"]:
                raw = str(stats["return_status"])
                raise PlanError(status_words(raw), HINTS.get(raw, DEFAULT_HINT))
            # Later rounds start from this solution, with the solver this call began with: a
            # plan made once never builds the warm solver (1.9 s of corridor_bend's build).
            guess = dict(x0=out["x"])
            if warm is not None:
                guess |= dict(lam_x0=out["lam_x"], lam_g0=out["lam_g"])
            if planes is not None and moves < LINE_ROUNDS:
                moves += 1
                lines = tr.planes_for(problem, tr.positions(np.asarray(out["x"]).ravel(), problem))
                if np.abs(lines[..., :2] - planes[..., :2]).max() > LINE_TOL:
                    planes = lines
                    continue
            status = "solve succeeded" if which is Solver.FATROP else str(stats["return_status"])
            seconds = time.perf_counter() - start
            result, shortfall, extent = checked.checked(
                tr, problem, out, p, (which, status_words(status)), iterations, seconds
            )
            clear = shortfall is None or shortfall.max() <= CLEARANCE_TOL
            excess = limit_excess(result, problem, extent)
            within = bool(excess.max() <= LIMIT_TOL)
            if clear and within:
                return result
            if tightenings == TIGHTEN_ROUNDS:
                break
            tightenings += 1
            if shortfall is not None and not clear:
                extra += np.where(shortfall > CLEARANCE_TOL, 1.5 * shortfall + 1e-3, 0.0)
            if not within:
                tighten(lbx, ubx, lbg, ubg, tr, excess)
        what = "cuts an obstacle" if not clear else "passes a velocity limit between its points"
        raise PlanError(
            f"the planned path {what}",
            f"after {TIGHTEN_ROUNDS} tightenings it still does; use more intervals",
        )


def plan(
    problem: PlanningProblem, verbose: bool = False, *, solver: Solver | None = None
) -> PlanResult:
    """Build the NLP for ``problem`` and solve it (``solver``: as :class:`Planner`'s). Raises
    PlanError when no plan is found."""
    return Planner(problem, verbose=verbose, solver=solver).solve()

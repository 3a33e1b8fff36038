"""The passing side chosen on merit: where a disc ahead comes near the plan in force, a
re-solve is solved from the warm start (the side the leader is on) and from a guess round the
disc's other side, and the cheaper feasible plan is kept, so a side taken on a first estimate
of the disc is not kept for that alone. The other side is not solved where no plan on it can
cost less than the warm start's (:func:`~.detour.other_side_cost`): the choice is the same."""

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from formation.control.model.geometry import planar_length
from formation.interrupts import raise_if_interrupted
from formation.planner.detour import other_side_cost
from formation.planner.guess import initial_states, passing
from formation.planner.polynomials import spaced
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
    (``side``: +1 left, −1 right of the way to the goal) rather than the warm start (0); and
    the plan found on the side not kept (``rival``, None if none), the next probe's start."""

    plan: PlanResult
    solved: int
    side: float
    rival: PlanResult | None = None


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
    t = spaced(problem.duration, SAMPLES)
    xy = in_force.pose_at(offset + t)[:, :2]
    gaps = [
        planar_length(*(xy - o.center_at(t)).T) - problem.grown_radius(o) for o in problem.obstacles
    ]
    nearest = int(np.argmin([g.min() for g in gaps]))
    when = int(np.argmin(gaps[nearest]))
    if gaps[nearest][when] >= NEAR_M or when == 0:
        return None
    return Near(nearest, _side(problem, nearest, xy[when], t[when]))


def _side(problem: PlanningProblem, index: int, xy: np.ndarray, t: float) -> float:
    """The side of disc ``index`` (+1: left of the way from start to goal) that the position
    ``xy`` is on at ``t`` (s)."""
    way = np.asarray(problem.goal[:2], float) - np.asarray(problem.start[:2], float)
    off = xy - problem.obstacles[index].center_at(t)
    return 1.0 if way[0] * off[1] - way[1] * off[0] >= 0 else -1.0


def side_of(plan: PlanResult, problem: PlanningProblem, index: int) -> float:
    """The side of disc ``index`` on which ``plan`` (of ``problem``) passes it, where it
    comes nearest it."""
    t = spaced(problem.duration, SAMPLES)
    xy = plan.pose_at(t)[:, :2]
    when = int(np.argmin(planar_length(*(xy - problem.obstacles[index].center_at(t)).T)))
    return _side(problem, index, xy[when], t[when])


def along(planner: Planner, problem: PlanningProblem, path: np.ndarray) -> np.ndarray:
    """``planner``'s unknowns for ``problem`` along the polyline ``path`` at constant speed."""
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
    return w


def guessed(
    planner: Planner, problem: PlanningProblem, template: PlanResult, path: np.ndarray
) -> PlanResult:
    """A start for ``planner`` along the polyline ``path`` (``template``'s shape, no
    multipliers)."""
    return replace(
        template,
        solution=along(planner, problem, path),
        multipliers_x=np.zeros_like(template.multipliers_x),
        multipliers_g=np.zeros_like(template.multipliers_g),
    )


class PathPlanner(Planner):
    """A :class:`Planner` that also solves cold, as a first plan is, from a guess along a
    given path (:meth:`solve_along`). The warm solver, its barrier begun near the last
    optimum's, crawls from a guess without multipliers: measured on crossing_walk's seed 40 at
    5 Hz, 45 guesses round the other side took Fatrop's 100 iterations and Ipopt after it, half
    the run's CPU time."""

    _path: np.ndarray | None = None

    def solve_along(self, problem: PlanningProblem, path: np.ndarray) -> PlanResult:
        """``problem`` solved cold from a guess along the polyline ``path``, by the first of
        :attr:`solvers` alone: a probe of another side, which the solver that takes over
        where Fatrop fails would spend the most on (crossing_walk's seed 0 at 1 Hz: 450 Ipopt
        iterations, a fifth of the run's CPU time, on two guesses round a disc too near to
        pass in front of; seed 40 at 5 Hz: 8 of 44). A probe is a re-solve: it reports no
        progress (its solver is the shared quiet one, not this planner's own that logs), and
        it stops at a re-solve's tolerance (:data:`~.solvers.WARM_TOLERANCE`): at Fatrop's
        default, 5 of crossing_walk's 33 probes (5 seeds at 2, 5 and 10 Hz) crawled at the
        optimum to Fatrop's iteration cap and the side went unsolved; at 1e-4 none did, and
        the others took a quarter fewer iterations."""
        kept, progress = self.solvers, self._progress
        self._path, self.solvers, self._progress = path, kept[:1], None
        try:
            return self.solve(problem)
        finally:
            self._path, self.solvers, self._progress = None, kept, progress

    def solve_from(self, problem: PlanningProblem, warm: PlanResult) -> PlanResult:
        """``problem`` solved from ``warm`` by the first of :attr:`solvers` alone, quietly: a
        probe of another side from the plan found there before."""
        kept, progress = self.solvers, self._progress
        self.solvers, self._progress = kept[:1], None
        try:
            return self.solve(problem, warm=warm)
        finally:
            self.solvers, self._progress = kept, progress

    @property
    def _resolving(self) -> bool:
        return self._path is not None

    def _guess(self, problem: PlanningProblem) -> tuple[np.ndarray, np.ndarray]:
        if self._path is None:
            return super()._guess(problem)
        w = along(self, problem, self._path)
        return w, self.transcription.positions(w, problem)


def _round(
    planner: Planner,
    problem: PlanningProblem,
    warm: PlanResult,
    path: np.ndarray,
    rival: PlanResult | None,
) -> PlanResult:
    """``problem`` solved round the other side: from ``rival`` (the plan found there at the
    last probe, shifted) where there is one, else (or if that fails) from a guess along
    ``path``, cold where ``planner`` can. Measured on crossing_turn: a probe from the last
    probe's plan took 10–30 Fatrop iterations, from the guess 45–100."""
    if rival is not None:
        try:
            if isinstance(planner, PathPlanner):
                return planner.solve_from(problem, rival)
            return planner.solve(problem, warm=rival)
        except PlanError:
            raise_if_interrupted()
    if isinstance(planner, PathPlanner):
        return planner.solve_along(problem, path)
    return planner.solve(problem, warm=guessed(planner, problem, warm, path))


def solve_on_merit(
    planner: Planner,
    problem: PlanningProblem,
    warm: PlanResult,
    near: Near | None,
    rival: PlanResult | None = None,
) -> Chosen:
    """``problem`` solved from ``warm`` and, with a disc ``near``, round its other side (from
    ``rival``, a plan of ``problem``'s found there before, if it passes there) unless no plan
    there can be cheaper (:func:`_bounded`): the cheaper feasible plan. Raises PlanError when
    neither is found."""
    found: list[tuple[float, PlanResult, float]] = []
    error: PlanError | None = None
    tries: list[tuple[float, Callable[[], PlanResult]]] = [
        (0.0, lambda: planner.solve(problem, warm=warm))
    ]
    if near is not None:
        other = -near.side
        path = passing(problem, near.index, other)
        if rival is not None and side_of(rival, problem, near.index) != other:
            rival = None
        tries.append((other, lambda: _round(planner, problem, warm, path, rival)))
    solved = 0
    for side, attempt in tries:
        if side != 0.0 and found and near is not None and _bounded(found[0][1], problem, near):
            break
        solved += 1
        try:
            plan = attempt()
        except PlanError as e:
            raise_if_interrupted()  # Ipopt reports Ctrl-C as a failed solve
            error = error or e
            continue
        found.append((plan.cost * (1.0 if side == 0.0 else 1.0 + KEEP), plan, side))
    if not found:
        assert error is not None
        raise error
    ranked = sorted(found, key=lambda f: f[0])
    _, best, side = ranked[0]
    return Chosen(best, solved, side, ranked[1][1] if len(ranked) > 1 else None)


def _bounded(plan: PlanResult, problem: PlanningProblem, near: Near) -> bool:
    """Whether no plan round the other side of ``near``'s disc than ``plan``'s, which passes
    it on ``near.side`` still, can cost less than ``plan``."""
    if side_of(plan, problem, near.index) != near.side:
        return False
    return other_side_cost(plan, problem, near.index) > plan.cost

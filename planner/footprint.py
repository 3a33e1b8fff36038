"""The formation's footprint in the leader's plan: besides the leader, every follower's desired
place (a point fixed in the leader's frame, where the shape puts that follower's axle centre)
keeps clear of every disc, grown as the leader's is, at each of the plan's positions.

The constraint is ``|q + R(θ) o − c(t)|² ≥ ρ²`` for the leader's position ``q`` and heading
``θ``, a place ``o`` and a disc's centre ``c(t)`` and grown radius ``ρ``. It is added to the
transcription's stages (each stage's rows depend on its own unknowns only, so Fatrop keeps its
structure), after the stage's own rows. Where the robots hold their shape they are at their
places; the filter in their controllers covers the rest."""

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.events.ordering import nominal_poses, sides_of
from formation.control.model.formation import Formation
from formation.planner.avoidance import disc_clearances
from formation.planner.passing import PathPlanner
from formation.planner.problem import PlanningProblem
from formation.planner.progress import Report
from formation.planner.solvers import Solver
from formation.planner.stage import Positions
from formation.planner.transcription import Structure, Transcription

Place = tuple[float, float]


@dataclass(frozen=True)
class Footprint:
    """The followers' places ``(x, y)`` (m) in the leader's frame (x along its heading)."""

    places: tuple[Place, ...]


def footprint_of(formation: Formation, poses: NDArray[np.float64]) -> Footprint:
    """Where ``formation``'s shape puts each follower's axle centre behind a leader driving
    straight, in the leader's frame; an l–l follower on the side of its leaders' line that it
    starts on (``poses``: every robot's pose, leader first)."""
    names = formation.names
    actual = {name: np.asarray(p, dtype=float) for name, p in zip(names, poses, strict=True)}
    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    nominal = nominal_poses(formation, shapes, np.zeros(3), sides_of(formation, actual))
    return Footprint(
        tuple((float(nominal[f.name][0]), float(nominal[f.name][1])) for f in formation.followers)
    )


def place_at(state: ca.SX, place: Place) -> ca.SX:
    """The position of ``place`` for the leader at ``state = (x, y, θ, …)``."""
    c, s = ca.cos(state[2]), ca.sin(state[2])
    return ca.vertcat(
        state[0] + place[0] * c - place[1] * s, state[1] + place[0] * s + place[1] * c
    )


class FootprintTranscription(Transcription):
    """:class:`Transcription` with the footprint's rows: per stage ``k < N``, after its own
    rows, at its middle collocation point and its end each place's clearance of each disc.
    At all four positions of a degree-3 stage (measured on crossing_walk's seed 40 at 5 Hz)
    a warm re-solve took 1.6 ms an iteration and the run 14.6 s of CPU; at these two, 1.07 ms
    and 9.6 s, the leader's own clearance still exact at every point."""

    def __init__(self, structure: Structure, footprint: Footprint) -> None:
        self.footprint = footprint
        super().__init__(structure)

    def added_rows(self, at: Positions) -> list[ca.SX]:
        # The middle collocation point and the interval's end: a place dips about 2 mm
        # between them (tests/test_replanning.py), at half the rows of every point.
        rows: list[ca.SX] = []
        for j in (self.structure.degree // 2, at.states.size2() - 1):
            places = [place_at(at.states[:, j], o) for o in self.footprint.places]
            rows += disc_clearances(places, at.discs, ([at.times[j]] * len(places), at.velocities))
        return rows


@dataclass(frozen=True)
class FootprintRecipe:
    """A structure's NLP with ``footprint``'s rows (:class:`FootprintTranscription`)."""

    structure: Structure
    footprint: Footprint

    def transcribe(self) -> Transcription:
        return FootprintTranscription(self.structure, self.footprint)


class FootprintPlanner(PathPlanner):
    """A :class:`Planner` whose NLP keeps ``footprint`` clear of the discs too; planners of
    one structure and footprint share one build. It solves cold from a given path too
    (:class:`~.passing.PathPlanner`)."""

    def __init__(
        self,
        problem: PlanningProblem,
        *,
        footprint: Footprint,
        verbose: bool = False,
        progress: Report | None = None,
        solver: Solver | None = None,
    ) -> None:
        self.footprint = footprint
        super().__init__(problem, verbose=verbose, progress=progress, solver=solver)

    @property
    def places(self) -> tuple[Place, ...]:
        return self.footprint.places

    @property
    def recipe(self) -> FootprintRecipe:
        return FootprintRecipe(self.structure, self.footprint)


def footprint_clearance(
    pose: NDArray[np.float64],
    t: NDArray[np.float64],
    footprint: Footprint,
    problem: PlanningProblem,
) -> float:
    """The least gap (m) over ``t`` between the footprint's places, for the leader at ``pose``
    (len(t), 3), and the grown discs of ``problem`` (inf without places or discs)."""
    least = math.inf
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    for ox, oy in footprint.places:
        xy = pose[:, :2] + np.stack([ox * c - oy * s, ox * s + oy * c], axis=1)
        for disc in problem.obstacles:
            gap = np.linalg.norm(xy - disc.center_at(t), axis=1) - problem.grown_radius(disc)
            least = min(least, float(gap.min()))
    return least

"""The leader's optimal control problem: where to go, in what time, within which bounds, around
which obstacles, minimising which cost, on which mesh."""

import math
import numbers
from dataclasses import dataclass, field
from typing import Literal, get_args

from formation.control.model.obstacles import Disc, Wall
from formation.control.model.validation import check, finite, non_negative, positive

Pose = tuple[float, float, float]
Cost = Literal["velocity", "effort"]
Points = Literal["legendre", "radau"]


@dataclass(frozen=True)
class Mesh:
    """``intervals`` collocation intervals of equal length, each with ``degree`` collocation
    ``points`` (Gauss–Legendre or Radau)."""

    intervals: int = 50
    degree: int = 3
    points: Points = "legendre"

    def __post_init__(self) -> None:
        check(_whole(self.intervals) and self.intervals >= 1, "intervals", "must be at least 1")
        check(_whole(self.degree) and 1 <= self.degree <= 9, "degree", "must be 1 to 9")
        check(self.points in get_args(Points), "points", f"must be one of {get_args(Points)}")


@dataclass(frozen=True)
class PlanningProblem:
    """Minimum-norm motion of one unicycle from ``start`` to ``goal``.

    ``cost = "velocity"`` minimises ∫ v² + ω² dt on the kinematic unicycle; ``"effort"``
    minimises ∫ a² + α² dt on the dynamic unicycle, whose inputs are the linear and angular
    accelerations (force and torque per unit mass and inertia), at rest at both ends.
    ``duration`` (s) is the horizon, or with ``free_time`` the initial guess of a final time
    chosen by the optimiser, which then also pays ``time_weight`` per second.
    ``v_min``, ``v_max`` (m/s) and ``w_max`` (rad/s) bound the velocities; ``v_min = 0`` keeps
    the leader driving forwards, which its followers' laws need (Corollary 2 holds for v > 0).
    Obstacles are discs and rectangular ``walls``, all grown by ``robot_radius + margin`` (m)."""

    start: Pose
    goal: Pose
    duration: float
    obstacles: tuple[Disc, ...] = ()
    robot_radius: float = 0.0
    margin: float = 0.0
    v_min: float = 0.0
    v_max: float | None = None
    w_max: float | None = None
    cost: Cost = "velocity"
    free_time: bool = False
    time_weight: float = 0.0
    mesh: Mesh = field(default_factory=Mesh)
    walls: tuple[Wall, ...] = ()

    def __post_init__(self) -> None:
        finite(self.start, "start", 3)
        finite(self.goal, "goal", 3)
        positive(self.duration, "duration")
        non_negative(self.robot_radius, "robot_radius")
        non_negative(self.margin, "margin")
        non_negative(self.time_weight, "time_weight")
        check(self.v_min < math.inf, "v_min", f"must be a number below inf (got {self.v_min})")
        for bound, name in ((self.v_max, "v_max"), (self.w_max, "w_max")):
            lowest = self.v_min if name == "v_max" else 0.0
            check(bound is None or bound > lowest, name, f"must be above {lowest:g} or None")
        check(self.cost in get_args(Cost), "cost", f"must be one of {get_args(Cost)}")
        check(isinstance(self.mesh, Mesh), "mesh", "must be a Mesh")
        for name, kind in (("obstacles", Disc), ("walls", Wall)):
            items = getattr(self, name)
            check(all(isinstance(o, kind) for o in items), name, f"must be {kind.__name__}s")

    def grown_radius(self, obstacle: Disc) -> float:
        return obstacle.radius + self.robot_radius + self.margin

    @property
    def wall_clearance(self) -> float:
        """How far (m) the path must stay from every wall."""
        return self.robot_radius + self.margin


def _whole(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)

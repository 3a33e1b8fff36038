"""The leader's optimal control problem: where to go, in what time, within which bounds, around
which obstacles, minimising which cost, on which mesh."""

import math
import numbers
from dataclasses import dataclass, field
from typing import Literal, get_args

from formation.control.interface.parameters import MAX_MAGNITUDE
from formation.control.model.obstacles import Disc, Wall
from formation.control.model.validation import (
    check,
    finite,
    is_real,
    non_negative,
    positive,
)

Pose = tuple[float, float, float]
Cost = Literal["velocity", "effort"]
Points = Literal["legendre", "radau"]


MAX_INTERVALS = 2_000
"""The most mesh intervals of a leader's plan (each adds (degree + 1) × 5 unknowns)."""
MAX_DEGREE = 9
"""CasADi's collocation points go up to degree 9."""
MAX_HORIZON_S = 1e4
"""The longest horizon (s) a problem may ask for. Measured on a 5 m, 20-interval problem:
horizons of 2e4, 5e4 and 1e5 s planned, but 1e5 s to a goal 1 mm away and 3e5 s to 5 m kept
Fatrop iterating for minutes, where no interrupt reaches it; 1e4 s planned every case tried."""
MAX_SPEED = 1e3
"""m/s and rad/s: the largest finite speed bound (beyond any mobile robot). A ``v_min`` of 1e6
with no ``v_max`` kept Fatrop iterating for minutes; 1e5 failed in a second."""


@dataclass(frozen=True)
class Mesh:
    """``intervals`` collocation intervals of equal length, each with ``degree`` collocation
    ``points`` (Gauss–Legendre or Radau)."""

    intervals: int = 50
    degree: int = 3
    points: Points = "legendre"

    def __post_init__(self) -> None:
        check(
            _whole(self.intervals) and 1 <= self.intervals <= MAX_INTERVALS,
            "intervals",
            f"must be a whole number from 1 to {MAX_INTERVALS} (got {self.intervals!r})",
        )
        check(
            _whole(self.degree) and 1 <= self.degree <= MAX_DEGREE,
            "degree",
            f"must be a whole number from 1 to {MAX_DEGREE} (got {self.degree!r})",
        )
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
        scalars = (
            (self.duration, "duration"),
            (self.robot_radius, "robot_radius"),
            (self.margin, "margin"),
            (self.time_weight, "time_weight"),
            (self.v_min, "v_min"),
        )
        for value, name in scalars:
            check(is_real(value), name, f"must be a number (got {value!r})")
        check(isinstance(self.free_time, bool), "free_time", "must be true or false")
        finite(self.start, "start", 3, MAX_MAGNITUDE)
        finite(self.goal, "goal", 3, MAX_MAGNITUDE)
        positive(self.duration, "duration")
        check(
            self.duration <= MAX_HORIZON_S,
            "duration",
            f"must be at most {MAX_HORIZON_S:g} s (got {self.duration:g})",
        )
        non_negative(self.robot_radius, "robot_radius", MAX_MAGNITUDE)
        non_negative(self.margin, "margin", MAX_MAGNITUDE)
        non_negative(self.time_weight, "time_weight")
        check(
            self.v_min == -math.inf or abs(self.v_min) <= MAX_SPEED,
            "v_min",
            f"must lie within ±{MAX_SPEED:g} m/s, or be -inf (got {self.v_min})",
        )
        for bound, name, lowest in ((self.v_max, "v_max", self.v_min), (self.w_max, "w_max", 0.0)):
            check(
                bound is None
                or (is_real(bound) and (lowest < bound <= MAX_SPEED or bound == math.inf)),
                name,
                f"must lie above {lowest:g} and within {MAX_SPEED:g}, or be inf or None "
                f"(got {bound!r})",
            )
        check(self.cost in get_args(Cost), "cost", f"must be one of {get_args(Cost)}")
        check(isinstance(self.mesh, Mesh), "mesh", "must be a Mesh")
        check(all(isinstance(o, Disc) for o in self.obstacles), "obstacles", "must be Discs")
        check(all(isinstance(w, Wall) for w in self.walls), "walls", "must be Walls")

    def grown_radius(self, obstacle: Disc) -> float:
        return obstacle.radius + self.robot_radius + self.margin

    @property
    def wall_clearance(self) -> float:
        """How far (m) the path must stay from every wall."""
        return self.robot_radius + self.margin


def _whole(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)

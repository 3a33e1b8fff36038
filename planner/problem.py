"""The leader's optimal control problem: where to go, in what time, within which bounds, around
which obstacles, minimising which cost, on which mesh."""

from dataclasses import dataclass, field
from typing import Literal

from formation.control.model.obstacles import Disc, Wall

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

    def grown_radius(self, obstacle: Disc) -> float:
        return obstacle.radius + self.robot_radius + self.margin

    @property
    def wall_clearance(self) -> float:
        """How far (m) the path must stay from every wall."""
        return self.robot_radius + self.margin

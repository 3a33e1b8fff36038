"""The scenario: the typed, validated objects a scenario file becomes."""

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.settings import LoopSettings
from formation.control.events.faults import Fault
from formation.control.events.shape_change import ShapeChange
from formation.control.events.transitions import Transition
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.safety import Safety
from formation.control.laws.sensing import Sensing
from formation.control.laws.switching import Switching
from formation.control.model.formation import Formation
from formation.control.model.leader import SegmentMotion, control_ticks
from formation.control.model.obstacles import Disc, Wall
from formation.control.model.validation import check, positive
from formation.planner.prediction import Prediction
from formation.planner.problem import PlanningProblem

if TYPE_CHECKING:  # a scenario that does not replan imports none of the planner's solving modules
    from formation.planner.receding import Replanning

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class Robot:
    """Physical parameters shared by every robot: castor offset ``d`` (m), collision disc
    ``radius`` (m), optional limits ``v_max`` (m/s), ``w_max`` (rad/s) and ``v_min`` (m/s,
    at most 0: the fastest a follower may reverse; by default ``−v_max``), the acceleration
    limits ``a_max`` (m/s²) and ``alpha_max`` (rad/s²) its motor drivers keep, and the
    ``rate`` (Hz) its controller runs at (absent: continuous time)."""

    d: float
    radius: float
    v_max: float | None = None
    w_max: float | None = None
    v_min: float | None = None
    a_max: float | None = None
    alpha_max: float | None = None
    rate: float | None = None

    def __post_init__(self) -> None:
        positive(self.d, "d")
        positive(self.radius, "radius")
        for name in ("v_max", "w_max", "a_max", "alpha_max", "rate"):
            limit = getattr(self, name)
            if limit is not None:
                positive(limit, name)
        if self.v_min is not None:
            check(self.v_min <= 0, "v_min", f"must not be positive (got {self.v_min:g})")


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``start`` holds every robot's initial pose, leader first. The
    leader's motion is given (``motion``) or planned (``planning``): exactly one is set.
    ``safety`` is on unless the file turns it off; ``sensing`` is None for exact sensing."""

    name: str
    duration: float
    dt: float
    robot: Robot
    formation: Formation
    motion: SegmentMotion | None
    planning: PlanningProblem | None
    obstacles: tuple[Disc, ...]
    switching: Switching | None
    safety: Safety | None
    sensing: Sensing | None
    changes: tuple[ShapeChange, ...]
    faults: tuple[Fault, ...]
    walls: tuple[Wall, ...]
    transitions: tuple[Transition, ...]
    sensing_range: float | None
    start: tuple[Pose, ...]
    source: str
    replanning: "Replanning | None" = None
    prediction: Prediction | None = None
    """How the planned leader measures and predicts the discs (None: no planned leader)."""
    safety_filter: SafetyFilter = field(default_factory=SafetyFilter)
    """Every robot's safety filter (``[safety_filter]``; on unless turned off)."""

    @property
    def loop_settings(self) -> LoopSettings:
        """What the followers run beside their laws in this scenario."""
        return LoopSettings(
            (*self.obstacles, *self.walls),
            self.switching,
            self.safety,
            self.sensing,
            radius=self.robot.radius,
            rate=self.robot.rate,
            barrier=self.safety_filter,
        )

    @property
    def ticks(self) -> int:
        """Steps per control tick."""
        return control_ticks(self.robot.rate, self.dt)

    @property
    def steps(self) -> int:
        return round(self.duration / self.dt)

    def initial_poses(self) -> NDArray[np.float64]:
        return np.array(self.start, dtype=float)

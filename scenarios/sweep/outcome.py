"""What one rollout of a sweep gave, made in one place from what its run found."""

import enum
import math
from dataclasses import dataclass

import numpy as np

from formation.control.analysis.collision import Clearance
from formation.control.engine.trajectory import Trajectory


class Status(enum.Enum):
    """How one rollout of a sweep ended."""

    OK = "ok"
    NO_PLAN = "no plan"
    DIVERGED = "diverged"
    FAILED = "failed"


@dataclass(frozen=True)
class Outcome:
    """What one rollout gave: its ``status`` and, unless ok, the ``error`` in words; the final
    shape error, the smallest robot–robot and robot–obstacle gaps (m, NaN where there are none
    or the run failed), the contacts, switches, the longest time a robot spent saturated
    (s), and the lead robot's cost as it drove (∫ v² + ω² dt of its commands: a replanning
    leader's cost is not its first plan's)."""

    status: Status
    error: str | None
    final_shape_error: float
    min_robot_robot_m: float
    min_robot_obstacle_m: float
    collisions: int
    switches: int
    saturated_s: float
    leader_cost: float
    wall_time_s: float

    @classmethod
    def failed(cls, status: Status, error: str) -> "Outcome":
        nan = math.nan
        return cls(status, error, nan, nan, nan, 0, 0, nan, nan, 0.0)


@dataclass(frozen=True)
class Found:
    """What a finished rollout's checks found, as an :class:`Outcome` takes it."""

    final_shape_error: float
    clearance: Clearance
    collisions: int
    switches: int
    saturated_s: float


def outcome_of(trajectory: Trajectory, found: Found, dt: float, wall_time_s: float) -> Outcome:
    """The outcome of a rollout of step ``dt`` that gave ``trajectory``, its checks ``found``."""
    gaps, diverged = found.clearance, trajectory.diverged
    commands = trajectory.control[:-1, 0]
    return Outcome(
        Status.OK if diverged is None else Status.DIVERGED,
        None
        if diverged is None
        else f"{diverged.robot} at t = {diverged.t:g} s: {diverged.reason}",
        found.final_shape_error,
        math.nan if gaps.robot_robot is None else gaps.robot_robot,
        math.nan if gaps.robot_obstacle is None else gaps.robot_obstacle,
        found.collisions,
        found.switches,
        found.saturated_s,
        float(np.sum(commands**2) * dt),
        wall_time_s,
    )

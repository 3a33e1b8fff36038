"""What a rollout's record shows, for summary.json: law switches, near-singular l–l
configurations, saturation; and which robots went beyond their limits."""

import enum
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from formation.control.engine.trajectory import Trajectory
from formation.control.events.phases import LawChange
from formation.control.model.formation import Formation
from formation.control.model.modes import Mode
from formation.scenarios.report.summary import Limits, Motion, Singularity, Switch, sample_time

REVERSING = -0.01
"""m/s: below this a robot counts as reversing."""

LIMIT_TOLERANCE = 1e-9
"""Relative: a measure within this fraction of its limit is at the limit, not beyond it. A
command moved by exactly ``a_max`` times the tick reads back as ``|Δv|/T`` a few units in the
last place above ``a_max`` (2.0000000000000018 against 2): summary.json keeps that raw value,
the command compares and prints with this tolerance."""

SINGULAR_THRESHOLD = 1e-3
"""|sin(γ1 − γ2)| below which an l–l follower is reported as near its singular configuration."""


def singularities(trajectory: Trajectory) -> list[Singularity]:
    gap = np.abs(trajectory.sin_gap)
    events = []
    for r, name in enumerate(trajectory.names):
        near = np.nan_to_num(gap[:, r], nan=np.inf) < SINGULAR_THRESHOLD
        entering = np.flatnonzero(near & ~np.concatenate([[False], near[:-1]]))
        events += [
            Singularity(sample_time(float(trajectory.t[k])), name, float(trajectory.sin_gap[k, r]))
            for k in entering
        ]
    return sorted(events, key=lambda e: e.t)


def switches(trajectory: Trajectory) -> list[Switch]:
    """Every change of a robot's law (or of the obstacle it steers by), in time order."""
    events = []
    law, obstacle = trajectory.mode, trajectory.obstacle
    changed = (law[1:] != law[:-1]) | (obstacle[1:] != obstacle[:-1])
    for k, r in zip(*np.nonzero(changed), strict=True):
        target = int(obstacle[k + 1, r])
        events.append(
            Switch(
                int(k + 1),
                sample_time(float(trajectory.t[k + 1])),
                trajectory.names[r],
                Mode(law[k, r]).label,
                Mode(law[k + 1, r]).label,
                None if target < 0 else target,
            )
        )
    return sorted(events, key=lambda e: (e.t, e.robot))


def with_changes(found: list[Switch], moves: Sequence[LawChange]) -> list[Switch]:
    """The switches ``found`` in the rollout's modes, those at a law change of the graph
    (matched by sample) replaced by the change itself, which knows the new leaders."""
    moved = {(m.step, m.robot) for m in moves}
    kept = [s for s in found if (s.step, s.robot) not in moved]
    kept += [
        Switch(m.step, m.t, m.robot, m.old_law, m.new_law, None, list(m.leaders), m.over)
        for m in moves
    ]
    return sorted(kept, key=lambda e: (e.t, e.robot))


STILL_M = 1e-3
"""A lead robot that drives less than this (m) stays put: no path ratio to it."""


def saturated_time(
    trajectory: Trajectory,
    v_max: float | None,
    w_max: float | None,
    v_min: float | None = None,
) -> dict[str, float]:
    """Per robot, the time (s) its ``v`` or ``ω`` sat at its limit (within
    :data:`LIMIT_TOLERANCE`; ``v`` at
    ``v_max`` or ``v_min``, by default ``−v_max``), each step counted by the control held at
    its start."""
    control = trajectory.control[:-1]
    at_limit = np.zeros(control.shape[:2], dtype=bool)
    for k, limit in enumerate((v_max, w_max)):
        if limit is not None:
            at_limit |= np.abs(control[..., k]) >= limit * (1 - LIMIT_TOLERANCE)
    if v_min is not None and v_min < 0:
        at_limit |= control[..., 0] <= v_min * (1 - LIMIT_TOLERANCE)
    steps = np.diff(trajectory.t)
    seconds = (at_limit * steps[:, None]).sum(axis=0)
    return {name: float(s) for name, s in zip(trajectory.names, seconds, strict=True)}


def motion_table(trajectory: Trajectory, formation: Formation, tick: float) -> dict[str, Motion]:
    """Per robot, how it moved (see :class:`Motion`), over the samples it was not removed;
    each step is counted by the command held at its start, and a command's change between
    two samples by the control tick of ``tick`` s it was made in."""
    v_max, w_max, v_min = formation.v_max, formation.w_max, formation.v_min
    saturated = saturated_time(trajectory, v_max, w_max, v_min)
    control, steps = trajectory.control, np.diff(trajectory.t)
    change = np.abs(np.diff(control, axis=0)) / tick
    heading = np.unwrap(trajectory.pose[..., 2], axis=0)
    xy = trajectory.pose[..., :2]
    length = np.linalg.norm(np.diff(xy, axis=0), axis=-1).sum(axis=0)
    table = {}
    for r, name in enumerate(trajectory.names):
        active = trajectory.mode[:, r] != Mode.REMOVED
        held = active[:-1]
        v, w = control[active, r, 0], control[active, r, 1]
        rate = change[active[1:] & held, r]
        offset = np.abs(heading[active, r] - heading[active, 0])
        table[name] = Motion(
            max_abs_v=float(np.abs(v).max(initial=0.0)),
            max_abs_w=float(np.abs(w).max(initial=0.0)),
            reverse_s=float(steps[held & (control[:-1, r, 0] < REVERSING)].sum()),
            min_v=float(v.min()) if v.size else 0.0,
            max_heading_offset=float(offset.max(initial=0.0)),
            path_ratio=float(length[r] / length[0]) if length[0] > STILL_M else None,
            saturated_s=saturated[name],
            max_abs_a=float(rate[:, 0].max(initial=0.0)),
            max_abs_alpha=float(rate[:, 1].max(initial=0.0)),
        )
    return table


class Limited(enum.Enum):
    """A measure of :class:`Motion` that one of the robot's limits bounds: the measure's name
    in summary.json, the limit's in the scenario file, the unit."""

    SPEED = ("max_abs_v", "v_max", "m/s")
    TURN_RATE = ("max_abs_w", "w_max", "rad/s")
    ACCELERATION = ("max_abs_a", "a_max", "m/s²")
    ANGULAR_ACCELERATION = ("max_abs_alpha", "alpha_max", "rad/s²")

    def __init__(self, measure: str, limit: str, unit: str) -> None:
        self.measure, self.limit, self.unit = measure, limit, unit


@dataclass(frozen=True)
class OverLimit:
    """A robot whose ``measure`` reached ``value``, beyond its ``limit`` by more than
    :data:`LIMIT_TOLERANCE` of it."""

    robot: str
    measure: Limited
    value: float
    limit: float

    def __str__(self) -> str:
        what, unit = self.measure, self.measure.unit
        return (
            f"{self.robot}'s {what.measure} {to_tolerance(self.value)} {unit} is beyond "
            f"{what.limit} = {to_tolerance(self.limit)} {unit}"
        )


def to_tolerance(value: float) -> str:
    """``value`` as printed beside a limit: to a relative :data:`LIMIT_TOLERANCE` (ten
    significant digits), so that a limit met to rounding reads as the limit."""
    return f"{value:.10g}"


def over_limits(motion: dict[str, Motion], limits: Limits) -> list[OverLimit]:
    """Every robot's measure beyond its limit by more than :data:`LIMIT_TOLERANCE` of it (a
    limit met to rounding is not)."""
    found = []
    for robot, moved in motion.items():
        for limited, value, limit in (
            (Limited.SPEED, moved.max_abs_v, limits.v_max_m_per_s),
            (Limited.TURN_RATE, moved.max_abs_w, limits.w_max_rad_per_s),
            (Limited.ACCELERATION, moved.max_abs_a, limits.a_max_m_per_s2),
            (Limited.ANGULAR_ACCELERATION, moved.max_abs_alpha, limits.alpha_max_rad_per_s2),
        ):
            if limit is not None and value > limit * (1 + LIMIT_TOLERANCE):
                found.append(OverLimit(robot, limited, value, limit))
    return found

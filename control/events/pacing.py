"""How long a change of shape must take for the robots to drive it: the place a change moves a
follower to must not run away from the leader faster than the leader drives, or the follower
drops back by reversing instead of slowing down. Both graph transitions and shape changes are
paced by :func:`paced`."""

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from formation.control.events.ordering import place_rate, ramp_poses, sides_of
from formation.control.events.shape_change import ShapeChange, shorter_way
from formation.control.model.formation import Formation, LPsiLaw

SMOOTH_PEAK = 1.5
"""The smooth step's peak rate over its mean (``3s² − 2s³`` at s = 1/2)."""
RELATIVE_SPEED = 0.75
"""The fastest a change moves a robot's place, as a fraction of the leader's speed."""
SPEED_FLOOR = 0.1
"""m/s: the slowest leader speed a change is paced for."""


def paced(rate: float, lead_speed: float) -> float:
    """The shortest ramp (s) that keeps the places of a move of ``rate`` (m per unit of ramp)
    within ``RELATIVE_SPEED`` of the leader's speed: the smooth step peaks at ``SMOOTH_PEAK``
    times its mean rate. A follower that drops back at less than the leader's speed does so by
    slowing down, not by reversing; one that steps aside at 3/4 of it turns by at most
    atan(3/4). A leader slower than ``SPEED_FLOOR`` counts as that fast."""
    return SMOOTH_PEAK * rate / (RELATIVE_SPEED * max(lead_speed, SPEED_FLOOR))


def paced_steps(rate: float, lead_speed: float, dt: float) -> int:
    """:func:`paced` in whole steps of ``dt``, rounded up."""
    return math.ceil(paced(rate, lead_speed) / dt - 1e-9)


def mean_speed(path: NDArray[np.float64], start: int, steps: int, dt: float) -> float:
    """The lead robot's mean speed (m/s) on ``path`` ``(T, 3)`` over ``steps`` from ``start``."""
    span = path[max(start, 0) : max(start, 0) + max(steps, 1) + 1, :2]
    if len(span) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(span, axis=0), axis=1).sum() / ((len(span) - 1) * dt))


def pace_shape_changes(
    formation: Formation,
    changes: Sequence[ShapeChange],
    initial: NDArray[np.float64],
    path: NDArray[np.float64],
    dt: float,
) -> tuple[ShapeChange, ...]:
    """``changes`` with each ``duration`` lengthened to :func:`paced`'s where it is shorter,
    for the lead robot on ``path`` and the robots starting at ``initial`` ``(R, 3)``; each
    change starts from the shape the ones before it left."""
    actual = {n: initial[i] for i, n in enumerate(formation.names)}
    sides = sides_of(formation, actual)
    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    bearing = {f.name: isinstance(f.law, LPsiLaw) for f in formation.followers}
    paced_changes = []
    for change in changes:
        goal = shorter_way(shapes[change.robot], change.target, bearing[change.robot])
        rate = place_rate(formation, ramp_poses(formation, shapes, change.robot, goal, sides))
        speed = mean_speed(path, round(change.start / dt), round(change.duration / dt), dt)
        needed = paced_steps(rate, speed, dt) * dt
        paced_changes.append(replace(change, duration=max(change.duration, needed)))
        shapes[change.robot] = goal
    return tuple(paced_changes)

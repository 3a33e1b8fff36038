"""Clearances of a rollout, robots as discs of one radius: the smallest gaps and contact
events at the sampled times."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from control.obstacles import Disc


@dataclass(frozen=True)
class Clearance:
    """Smallest gap (m) between two robots and between a robot and an obstacle (None without
    obstacles), and the number of contact events (a pair coming into contact)."""

    robot_robot: float | None
    robot_obstacle: float | None
    contacts: int


def _events(gap: NDArray[np.float64]) -> int:
    """Contact events in gaps ``(T, pairs)``: each run of negative gaps of a pair counts once."""
    touching = gap < 0
    starts = touching[1:] & ~touching[:-1]
    return int(touching[0].sum() + starts.sum())


def clearance(pose: NDArray[np.float64], radius: float, obstacles: Sequence[Disc]) -> Clearance:
    """Clearances of poses ``(T, R, 3)``."""
    xy = pose[..., :2]
    robots = xy.shape[1]
    rr: float | None = None
    ro: float | None = None
    contacts = 0
    if robots > 1:
        i, j = np.triu_indices(robots, k=1)
        gap = np.linalg.norm(xy[:, i] - xy[:, j], axis=-1) - 2 * radius
        rr = float(gap.min())
        contacts += _events(gap)
    if obstacles:
        centres = np.array([o.center for o in obstacles], dtype=float)
        radii = np.array([o.radius for o in obstacles], dtype=float)
        dist = np.linalg.norm(xy[:, :, None, :] - centres[None, None], axis=-1)
        gap = (dist - radius - radii).reshape(len(pose), -1)
        ro = float(gap.min())
        contacts += _events(gap)
    return Clearance(robot_robot=rr, robot_obstacle=ro, contacts=contacts)

"""Shape variables of a rollout, in NumPy: what each follower's law controls, and its error."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.engine.trajectory import Trajectory
from formation.control.model.formation import Formation, LLaw, LObstacleLaw, LPsiLaw
from formation.control.model.unicycle import castor_np, wrap_angle_np


def lpsi_shape_np(
    follower: ArrayLike, leader: ArrayLike, d: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(l, ψ)`` of follower poses relative to leader poses, both ``(..., 3)``."""
    lead = np.asarray(leader, dtype=float)
    r = castor_np(follower, d) - lead[..., :2]
    bearing = np.arctan2(r[..., 1], r[..., 0]) - lead[..., 2]
    return np.hypot(r[..., 0], r[..., 1]), wrap_angle_np(bearing)


def distance_np(follower: ArrayLike, point: ArrayLike, d: float) -> NDArray[np.float64]:
    """Distance from points ``(..., 2)`` to the castor of follower poses ``(..., 3)``."""
    r = castor_np(follower, d) - np.asarray(point, dtype=float)[..., :2]
    return np.asarray(np.hypot(r[..., 0], r[..., 1]), dtype=float)


def shape_values(formation: Formation, trajectory: Trajectory) -> NDArray[np.float64]:
    """Each follower's controlled shape variables over time, ``(T, F, 2)``: ``(l, ψ)`` for l–ψ,
    ``(l1, l2)`` for l–l, ``(l, clearance)`` for l-obstacle."""
    pose, d = trajectory.pose, formation.d
    columns = []
    for j, f in enumerate(formation.followers):
        me = pose[:, j + 1]
        law = f.law
        if isinstance(law, LPsiLaw):
            pair = lpsi_shape_np(me, pose[:, formation.index(law.leader)], d)
        elif isinstance(law, LLaw):
            a, b = (formation.index(n) for n in law.leaders)
            pair = (distance_np(me, pose[:, a], d), distance_np(me, pose[:, b], d))
        elif isinstance(law, LObstacleLaw):
            centre = np.asarray(law.obstacle.center)
            pair = (
                distance_np(me, pose[:, formation.index(law.leader)], d),
                distance_np(me, centre, d) - law.obstacle.radius,
            )
        columns.append(np.stack(pair, axis=-1))
    if not columns:
        return np.zeros((len(trajectory.t), 0, 2))
    return np.asarray(np.stack(columns, axis=1), dtype=float)


def shape_errors(
    formation: Formation, trajectory: Trajectory, desired: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Shape values minus desired ``(T, F, 2)``, bearings wrapped to (−π, π]; ``desired``
    defaults to the laws' own, and may be ``(F, 2)`` or ``(T, F, 2)``."""
    values = shape_values(formation, trajectory)
    if not formation.followers:  # a leader alone has no shape
        return values
    if desired is None:
        desired = [f.law.desired for f in formation.followers]
    wanted = np.asarray(desired, dtype=float).reshape(-1, len(formation.followers), 2)
    error: NDArray[np.float64] = values - wanted
    for j, f in enumerate(formation.followers):
        if isinstance(f.law, LPsiLaw):
            error[:, j, 1] = wrap_angle_np(error[:, j, 1])
    return error


@dataclass(frozen=True)
class UnreachableShape:
    """An l–l follower whose desired ``l1``, ``l2`` (m) no castor can meet: its leaders settle
    ``span`` metres apart on the formation's nominal geometry, and a triangle needs
    ``|l1 − l2| ≤ span ≤ l1 + l2``."""

    robot: str
    l1: float
    l2: float
    span: float


def unreachable_shapes(formation: Formation) -> list[UnreachableShape]:
    """The l–l followers of ``formation`` whose desired shape cannot be met behind a leader
    driving straight (each law at its own shape)."""
    from formation.control.events.ordering import nominal_poses

    shapes = {f.name: np.asarray(f.law.desired, dtype=float) for f in formation.followers}
    poses = nominal_poses(formation, shapes, np.zeros(3), {})
    found = []
    for f in formation.followers:
        if not isinstance(f.law, LLaw):
            continue
        a, b = (poses[n][:2] for n in f.law.leaders)
        span = float(np.linalg.norm(b - a))
        l1, l2 = (float(x) for x in f.law.desired)
        slack = 1e-9 * max(1.0, l1 + l2)
        if span > l1 + l2 + slack or span < abs(l1 - l2) - slack:
            found.append(UnreachableShape(f.name, l1, l2, span))
    return found

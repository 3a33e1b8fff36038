"""The leader braking along its last feasible plan: what a re-solve that finds no plan leaves
in force. The path is the plan's from where the leader then is; the speed falls from the
plan's at ``a_max`` (m/s²) to rest, the turn rate following the path's curvature, so the
leader stays on a path that was clear of the discs as last predicted and stops as soon as its
drivers allow."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.planner.result import PlanResult

SAMPLES = 2001
"""Samples of the plan's path, and of the braking motion."""
CREEP_M_S = 1e-6
"""Below this speed (m/s) the plan turns in place: no curvature to follow."""


@dataclass(frozen=True)
class Braking:
    """The braking motion on a grid ``t`` (K,) from its start: ``pose`` (K, 3) and
    ``velocity`` (K, 2) ``[v, ω]``, at rest from ``duration`` (s) on."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    velocity: NDArray[np.float64]

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def _at(self, values: NDArray[np.float64], t: ArrayLike) -> NDArray[np.float64]:
        times = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        columns = [np.interp(times, self.t, values[:, k]) for k in range(values.shape[1])]
        return np.stack(columns, axis=1)

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]:
        return self._at(self.pose, t)

    def velocity_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """``[v, ω]`` at ``t`` (s from the braking's start); zero once at rest."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        out = self._at(self.velocity, times)
        out[times >= self.duration] = 0.0
        return out


def braking(plan: PlanResult, offset: float, a_max: float | None) -> Braking:
    """Braking at ``a_max`` (None: at once) along ``plan`` from ``offset`` s into it."""
    tau = np.linspace(offset, max(plan.duration, offset), SAMPLES)
    path = plan.pose_at(tau)
    command = plan.velocity_at(np.minimum(tau, plan.duration * (1 - 1e-12)))
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))])
    v0 = max(float(command[0, 0]), 0.0)
    if a_max is None or v0 <= CREEP_M_S:
        still = np.array([0.0, 1e-9])
        return Braking(still, np.stack([path[0], path[0]]), np.zeros((2, 2)))
    stop = v0 / a_max
    t = np.linspace(0.0, stop, SAMPLES)
    travelled = np.minimum(v0 * t - 0.5 * a_max * t**2, along[-1])
    pose = np.stack([np.interp(travelled, along, path[:, k]) for k in range(3)], axis=1)
    moving = np.abs(command[:, 0]) > CREEP_M_S
    curvature = np.where(moving, command[:, 1] / np.where(moving, command[:, 0], 1.0), 0.0)
    speed = np.where(travelled < along[-1], v0 - a_max * t, 0.0)
    turn = np.interp(travelled, along, curvature) * speed
    return Braking(t, pose, np.stack([speed, turn], axis=1))

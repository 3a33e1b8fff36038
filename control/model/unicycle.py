"""The kinematic unicycle, eq. (1) of the paper, and a robot's castor (offset) point."""

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray


def unicycle_rhs(pose: ca.SX, velocity: ca.SX) -> ca.SX:
    """Time derivative of ``pose = [x, y, theta]`` under ``velocity = [v, omega]``."""
    theta = pose[2]
    v, omega = velocity[0], velocity[1]
    return ca.vertcat(v * ca.cos(theta), v * ca.sin(theta), omega)


def castor(pose: ca.SX, d: ca.SX | float) -> ca.SX:
    """The castor point ``p + d (cos theta, sin theta)`` of a robot at ``pose``."""
    return ca.vertcat(pose[0] + d * ca.cos(pose[2]), pose[1] + d * ca.sin(pose[2]))


def castor_np(pose: ArrayLike, d: float) -> NDArray[np.float64]:
    """NumPy castor point of poses with shape ``(..., 3)``; returns ``(..., 2)``."""
    p = np.asarray(pose, dtype=float)
    point: NDArray[np.float64] = p[..., :2] + d * np.stack(
        [np.cos(p[..., 2]), np.sin(p[..., 2])], axis=-1
    )
    return point


def wrap_angle(angle: ca.SX) -> ca.SX:
    """Angle wrapped to (-pi, pi]."""
    return ca.atan2(ca.sin(angle), ca.cos(angle))


def wrap_angle_np(angle: ArrayLike) -> NDArray[np.float64]:
    """NumPy angle wrapped to (-pi, pi]."""
    a = np.asarray(angle, dtype=float)
    return np.asarray(np.arctan2(np.sin(a), np.cos(a)), dtype=float)

"""Formation change by the shape variables: desired shapes that ramp in time."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.model.formation import Formation, LPsiLaw
from formation.control.model.unicycle import wrap_angle_np


@dataclass(frozen=True)
class ShapeChange:
    """From ``start`` (s), over ``duration`` (s), ramp follower ``robot``'s two desired shape
    variables to ``target`` along the smooth step 3s² − 2s³ (zero rate at both ends). An l–ψ
    follower's bearing ψ turns the shorter way round, wrapped to (−π, π]."""

    robot: str
    start: float
    duration: float
    target: tuple[float, float]


def shorter_way(
    start: NDArray[np.float64], target: Sequence[float], bearing: bool
) -> NDArray[np.float64]:
    """``target`` as the end of a ramp from ``start``: a bearing (``bearing``, the second
    value) moved by a whole turn to lie within π of where it starts, so the ramp turns the
    shorter way round."""
    goal = np.asarray(target, dtype=float).copy()
    if bearing:
        goal[1] = start[1] + float(wrap_angle_np(goal[1] - start[1]))
    return goal


def smooth_step(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``3s² − 2s³`` of ``s`` in [0, 1]: from 0 to 1 with zero rate at both ends."""
    return np.asarray(3 * s**2 - 2 * s**3, dtype=float)


def with_step_rates(
    shapes: NDArray[np.float64], dt: float, bearing: NDArray[np.bool_] | bool = False
) -> NDArray[np.float64]:
    """Shapes ``(steps, ..., 2)`` at each step's start with the rates ``(steps, ..., 2)`` that
    take each step's shape to the next's within the step (the last step's: none), as
    ``(steps, ..., 4)``; ``bearing`` marks shapes whose second value is an angle (the rate the
    shorter way round)."""
    change = np.zeros_like(shapes)
    change[:-1] = shapes[1:] - shapes[:-1]
    mask = np.broadcast_to(np.asarray(bearing), shapes.shape[1:-1])
    change[..., 1] = np.where(mask, wrap_angle_np(change[..., 1]), change[..., 1])
    return np.concatenate([shapes, change / dt], axis=-1)


def desired_schedule(
    formation: Formation, changes: Sequence[ShapeChange], dt: float, steps: int
) -> NDArray[np.float64]:
    """Desired shapes and their rates ``(steps, F, 4)`` at the start of each step, the changes
    applied in the order given (a later change starts from where earlier ones left the
    shape); the rates are fed forward by the laws, so the shapes follow the ramps instead of
    lagging behind them."""
    names = [f.name for f in formation.followers]
    bearing = np.array([isinstance(f.law, LPsiLaw) for f in formation.followers])
    shapes = np.tile(np.array([f.law.desired for f in formation.followers], float), (steps, 1, 1))
    t = np.arange(steps) * dt
    for change in changes:
        j = names.index(change.robot)
        s = np.clip((t - change.start) / max(change.duration, 1e-12), 0.0, 1.0)
        blend = smooth_step(s)[:, None]
        before = shapes[np.searchsorted(t, change.start, side="left").clip(0, steps - 1), j]
        step = np.asarray(change.target, dtype=float) - before
        if bearing[j]:
            step[1] = wrap_angle_np(step[1])
        ramp = before + blend * step
        if bearing[j]:
            ramp[:, 1] = wrap_angle_np(ramp[:, 1])
        active = t >= change.start
        shapes[active, j] = ramp[active]
    return with_step_rates(shapes, dt, bearing)

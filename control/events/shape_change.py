"""Formation change by the shape variables: desired shapes that ramp in time."""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from formation.control.model.formation import Formation, LPsiLaw
from formation.control.model.unicycle import wrap_angle_np
from numpy.typing import NDArray


@dataclass(frozen=True)
class ShapeChange:
    """From ``start`` (s), over ``duration`` (s), ramp follower ``robot``'s two desired shape
    variables to ``target`` along the smooth step 3s² − 2s³ (zero rate at both ends). An l–ψ
    follower's bearing ψ turns the shorter way round, wrapped to (−π, π]."""

    robot: str
    start: float
    duration: float
    target: tuple[float, float]


def smooth_step(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``3s² − 2s³`` of ``s`` in [0, 1]: from 0 to 1 with zero rate at both ends."""
    return np.asarray(3 * s**2 - 2 * s**3, dtype=float)


def desired_schedule(
    formation: Formation, changes: Sequence[ShapeChange], dt: float, steps: int
) -> NDArray[np.float64]:
    """Desired shapes ``(steps, F, 2)`` at the start of each step, the changes applied in the
    order given (a later change starts from where earlier ones left the shape)."""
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
    return shapes

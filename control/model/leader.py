"""The lead robot's motion as seen by the rollout: its velocity at the RK4 stage times."""

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray


class LeaderMotion(Protocol):
    """Anything that gives the lead robot's ``[v, ω]`` over a rollout."""

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        """``[v, ω]`` at the RK4 stage times ``k dt + (0, dt/2, dt)`` of steps ``k < steps``,
        shape ``(steps, 3, 2)``."""
        ...


@dataclass(frozen=True)
class SegmentMotion:
    """Lines and arcs: a sequence of ``(duration, v, ω)`` with constant velocities, in s, m/s and
    rad/s. A step is driven by the segment its midpoint falls in, so segment boundaries on the
    time grid are exact."""

    segments: tuple[tuple[float, float, float], ...]

    @property
    def duration(self) -> float:
        return float(sum(s[0] for s in self.segments))

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        table = np.asarray(self.segments, dtype=float).reshape(-1, 3)
        ends = np.cumsum(table[:, 0])
        midpoints = (np.arange(steps) + 0.5) * dt
        which = np.minimum(np.searchsorted(ends, midpoints, side="right"), len(table) - 1)
        velocity = table[which, 1:]
        return np.repeat(velocity[:, None, :], 3, axis=1)

    @classmethod
    def constant(cls, v: float, w: float, duration: float) -> "SegmentMotion":
        return cls(((duration, v, w),))


@dataclass(frozen=True)
class OscillatingMotion:
    """Driving straight at ``v`` (m/s), the turn rate disturbed by ``amplitude sin(2π
    frequency t)`` (rad/s, Hz): the leader disturbance of the stability analysis."""

    v: float
    amplitude: float
    frequency: float

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        times = np.arange(steps)[:, None] * dt + np.array([0.0, 0.5, 1.0]) * dt
        w = self.amplitude * np.sin(2 * np.pi * self.frequency * times)
        return np.stack([np.full_like(w, self.v), w], axis=-1)

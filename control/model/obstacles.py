"""Obstacles the formation moves among: discs and rectangular walls."""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.validation import check, positive


@dataclass(frozen=True)
class Disc:
    """A circular obstacle: ``center = (x, y)`` in m, ``radius`` in m, moving at a constant
    ``velocity = (vx, vy)`` (m/s) from ``center`` at t = 0 (still by default)."""

    center: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        positive(self.radius, "radius")

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def center_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Its centre ``(..., 2)`` at times ``t`` (s)."""
        times = np.asarray(t, dtype=float)[..., None]
        return np.asarray(np.asarray(self.center) + times * np.asarray(self.velocity), dtype=float)

    def at(self, t: float) -> "Disc":
        """The disc where it is at ``t``, moving on as before."""
        x, y = self.center_at(t)
        return Disc((float(x), float(y)), self.radius, self.velocity)

    def still(self) -> "Disc":
        """The disc where it is at t = 0, standing still."""
        return Disc(self.center, self.radius)


@dataclass(frozen=True)
class Wall:
    """A rectangular obstacle: ``center = (x, y)`` (m), ``size = (length, width)`` (m) along
    and across its axis, which points at ``angle`` (rad) from the x axis."""

    center: tuple[float, float]
    size: tuple[float, float]
    angle: float = 0.0

    def __post_init__(self) -> None:
        for value, what in zip(self.size, ("length", "width"), strict=True):
            check(value > 0, "size", f"{what} must be positive (got {value:g})")

    @property
    def half(self) -> tuple[float, float]:
        return (self.size[0] / 2, self.size[1] / 2)

    def local(self, points: ArrayLike) -> NDArray[np.float64]:
        """Points ``(..., 2)`` in the wall's frame (its centre the origin, its axis x)."""
        p = np.asarray(points, dtype=float) - np.asarray(self.center)
        c, s = math.cos(self.angle), math.sin(self.angle)
        return np.stack([c * p[..., 0] + s * p[..., 1], -s * p[..., 0] + c * p[..., 1]], axis=-1)

    def corners(self) -> NDArray[np.float64]:
        """The four corners ``(4, 2)``, counter-clockwise."""
        a, b = self.half
        local = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
        c, s = math.cos(self.angle), math.sin(self.angle)
        turn = np.array([[c, -s], [s, c]])
        return np.asarray(local @ turn.T + np.asarray(self.center), dtype=float)

    def distance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Signed distance of points ``(..., 2)`` to the rectangle: positive outside, minus the
        depth inside."""
        q = np.abs(self.local(points)) - np.asarray(self.half)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(np.max(q, axis=-1), 0.0)
        return np.asarray(outside + inside, dtype=float)


Obstacle = Disc | Wall

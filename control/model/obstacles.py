"""Obstacles the formation moves among: discs and rectangular walls."""

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.interface.parameters import MAX_MAGNITUDE
from formation.control.model.validation import check, finite, non_negative, positive

Waypoint = tuple[float, float, float]
"""``(t, x, y)``: where a disc's centre is (m) at time t (s)."""


@dataclass(frozen=True)
class Disc:
    """A circular obstacle: ``center = (x, y)`` in m, ``radius`` in m, moving at a constant
    ``velocity = (vx, vy)`` (m/s) from ``center`` at t = 0 (still by default); or along a
    ``path`` of waypoints ``(t, x, y)``, times increasing: straight from one to the next, at
    the first before it and the last after it (:meth:`along` builds one; ``center`` is then
    where the path is at t = 0 and ``velocity`` zero)."""

    center: tuple[float, float]
    radius: float
    velocity: tuple[float, float] = (0.0, 0.0)
    path: tuple[Waypoint, ...] = ()

    def __post_init__(self) -> None:
        finite(self.center, "center", 2, MAX_MAGNITUDE)
        positive(self.radius, "radius", MAX_MAGNITUDE)
        finite(self.velocity, "velocity", 2, MAX_MAGNITUDE)
        if not self.path:
            return
        times = [w[0] for w in self.path]
        check(all(math.isfinite(v) for w in self.path for v in w), "path", "must be finite")
        check(bool(np.all(np.diff(times) > 0)), "path", "times must increase")
        check(self.velocity == (0.0, 0.0), "velocity", "a disc on a path has none of its own")
        start = self._on_path(np.zeros(()))
        check(
            bool(np.allclose(start, self.center, rtol=0, atol=1e-9)),
            "center",
            f"must be where the path is at t = 0, ({start[0]:g}, {start[1]:g})",
        )

    @classmethod
    def along(cls, path: Sequence[Sequence[float]], radius: float) -> "Disc":
        """A disc of ``radius`` whose centre follows ``path``."""
        rows = tuple((float(t), float(x), float(y)) for t, x, y in path)
        check(len(rows) > 0, "path", "needs at least one waypoint")
        ts = np.array([r[0] for r in rows])
        x = float(np.interp(0.0, ts, [r[1] for r in rows]))
        y = float(np.interp(0.0, ts, [r[2] for r in rows]))
        return cls((x, y), radius, path=rows)

    @property
    def moving(self) -> bool:
        return len({(w[1], w[2]) for w in self.path}) > 1 or any(v != 0.0 for v in self.velocity)

    @property
    def speed(self) -> float:
        """Its largest speed (m/s)."""
        if not self.path:
            return math.hypot(*self.velocity)
        rows = np.asarray(self.path, dtype=float)
        steps = np.diff(rows, axis=0)
        return float(np.max(np.hypot(steps[:, 1], steps[:, 2]) / steps[:, 0], initial=0.0))

    @functools.cached_property
    def _columns(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The path's times, x and y, as arrays made once (a replanning leader's predictions
        ask thousands of times where a disc is)."""
        rows = np.asarray(self.path, dtype=float).reshape(-1, 3)
        return rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()

    def _on_path(self, times: NDArray[np.float64]) -> NDArray[np.float64]:
        ts, xs, ys = self._columns
        centre = np.empty((*np.shape(times), 2))
        centre[..., 0] = np.interp(times, ts, xs)
        centre[..., 1] = np.interp(times, ts, ys)
        return centre

    def center_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Its centre ``(..., 2)`` at times ``t`` (s)."""
        if isinstance(t, float | int):  # one time, as a replanning leader asks thousands
            return self._center_once(float(t))
        if self.path:
            return self._on_path(np.asarray(t, dtype=float))
        times = np.asarray(t, dtype=float)[..., None]
        centre: NDArray[np.float64] = np.asarray(self.center) + times * np.asarray(self.velocity)
        return centre

    def _center_once(self, t: float) -> NDArray[np.float64]:
        """:meth:`center_at` one time, on floats: the same operations, without the arrays."""
        if self.path:
            ts, xs, ys = self._columns
            return np.array((np.interp(t, ts, xs), np.interp(t, ts, ys)), dtype=float)
        (x, y), (vx, vy) = self.center, self.velocity
        return np.array((x + t * vx, y + t * vy), dtype=float)

    def at(self, t: float) -> "Disc":
        """The disc of constant velocity where it is at ``t``, moving on as before (not for a
        disc on a path, whose future is not a constant velocity)."""
        check(not self.path, "path", "a disc on a path has no constant velocity to move on at")
        x, y = self.center_at(t)
        return Disc((float(x), float(y)), self.radius, self.velocity)


def random_walk(
    center: tuple[float, float],
    heading: float,
    *,
    speed: float,
    turn_rate: float,
    seed: int,
    duration: float,
    step: float = 0.5,
) -> tuple[Waypoint, ...]:
    """A seeded random walk from ``center`` (m) at ``heading`` (rad) and ``speed`` (m/s): every
    ``step`` s a turn rate is drawn uniformly within ±``turn_rate`` (rad/s) and held; the
    waypoints every ``step`` s from t = 0 to ``duration`` (s), straight between."""
    non_negative(speed, "speed")
    non_negative(turn_rate, "turn_rate")
    positive(step, "step")
    positive(duration, "duration")
    rng = np.random.default_rng(seed)
    count = math.ceil(duration / step)
    turns = rng.uniform(-turn_rate, turn_rate, count) * step
    headings = heading + np.concatenate([[0.0], np.cumsum(turns)])[:-1]
    moves = speed * step * np.stack([np.cos(headings), np.sin(headings)], axis=-1)
    travelled = np.concatenate([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    points = np.asarray(center, dtype=float) + travelled
    times = np.arange(count + 1) * step
    return tuple((float(t), float(x), float(y)) for t, (x, y) in zip(times, points, strict=True))


@dataclass(frozen=True)
class Wall:
    """A rectangular obstacle: ``center = (x, y)`` (m), ``size = (length, width)`` (m) along
    and across its axis, which points at ``angle`` (rad) from the x axis."""

    center: tuple[float, float]
    size: tuple[float, float]
    angle: float = 0.0

    def __post_init__(self) -> None:
        finite(self.center, "center", 2, MAX_MAGNITUDE)
        finite((self.angle,), "angle", 1, MAX_MAGNITUDE)
        finite(self.size, "size", 2, MAX_MAGNITUDE)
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

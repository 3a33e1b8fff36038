"""Collision checking of a rollout with python-fcl: robots as cylinders of one radius, obstacles
as cylinders of theirs, walls as boxes.

NumPy finds, at every sample, the pairs whose bounding circles come within ``NEAR`` of each
other; FCL then decides contact for those pairs (and for the closest sample of every pair) and
measures the gap of those apart (to FCL's tolerance, about 1e-6 m). Penetration depths of pairs
in contact come from the disc geometry, exact for these shapes (FCL's own, by EPA, costs
milliseconds a pair). Between samples nothing is assumed: a gap
changes no faster than the two robots move, so over a step it stays above
``(g_k + g_{k+1} − S_a − S_b) / 2``, with ``S`` the path length each robot drives in the step
(its chord, lengthened by the arc-to-chord factor ``1 + (ω dt)² / 24`` and a safety of 1e-9 m).
``between_samples`` is the smallest such bound: where it is ≥ 0, no contact can have been missed
between samples."""

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import fcl
import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.broadphase import near_pairs
from formation.control.engine.trajectory import Trajectory
from formation.control.model.geometry import planar_length
from formation.control.model.obstacles import Disc, Wall

NEAR = 0.05
"""Broad-phase gap (m) below which FCL measures a pair exactly."""
HEIGHT = 1.0
"""Height (m) of the cylinders; all stand on the same plane, so it does not matter."""


@dataclass(frozen=True)
class Contact:
    """Robots (or a robot and ``obstacle k``) ``a`` and ``b`` coming into contact at ``t``."""

    t: float
    a: str
    b: str


@dataclass(frozen=True)
class Clearance:
    """Smallest gaps (m) between robots and between a robot and an obstacle at the samples
    (None where there is no such pair), and the certified lower bound on any gap between
    samples (``summary.json``'s ``min_clearance``; None also where it was not asked for)."""

    robot_robot: float | None
    robot_obstacle: float | None
    between_samples: float | None


@dataclass(frozen=True)
class CollisionReport:
    """A trajectory's ``clearance`` and every contact event."""

    clearance: Clearance
    contacts: tuple[Contact, ...]


class _Measure:
    """Exact signed distances of cylinder pairs by FCL."""

    def __init__(self, radius: float, obstacles: Sequence[Disc], walls: Sequence[Wall]) -> None:
        self.robot = [fcl.CollisionObject(fcl.Cylinder(radius, HEIGHT)) for _ in range(2)]
        self.obstacles = [
            fcl.CollisionObject(
                fcl.Cylinder(o.radius, HEIGHT), fcl.Transform(np.array([*o.center, 0.0]))
            )
            for o in obstacles
        ]
        for wall in walls:
            c, s = np.cos(wall.angle), np.sin(wall.angle)
            turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            box = fcl.Box(wall.size[0], wall.size[1], HEIGHT)
            place = fcl.Transform(turn, np.array([*wall.center, 0.0]))
            self.obstacles.append(fcl.CollisionObject(box, place))
        self.distance = fcl.DistanceRequest()
        self.collision = fcl.CollisionRequest()

    def _gap(self, a: fcl.CollisionObject, b: fcl.CollisionObject, depth: float) -> float:
        """The gap of ``a`` and ``b``, or ``-depth`` (≤ 0) when FCL finds them in contact."""
        if fcl.collide(a, b, self.collision, fcl.CollisionResult()):
            return min(-depth, 0.0)
        return float(fcl.distance(a, b, self.distance, fcl.DistanceResult()))

    def robots(self, p: NDArray[np.float64], q: NDArray[np.float64], depth: float) -> float:
        self.robot[0].setTranslation(np.array([p[0], p[1], 0.0]))
        self.robot[1].setTranslation(np.array([q[0], q[1], 0.0]))
        return self._gap(self.robot[0], self.robot[1], depth)

    def obstacle(
        self, p: NDArray[np.float64], k: int, depth: float, at: NDArray[np.float64] | None = None
    ) -> float:
        """The gap of a robot at ``p`` to obstacle ``k`` (a moving disc's centre ``at``)."""
        self.robot[0].setTranslation(np.array([p[0], p[1], 0.0]))
        if at is not None:
            self.obstacles[k].setTranslation(np.array([at[0], at[1], 0.0]))
        return self._gap(self.robot[0], self.obstacles[k], depth)


def _pair_gaps(
    xy: NDArray[np.float64], i: NDArray[np.int64], j: NDArray[np.int64], radius: float
) -> NDArray[np.float64]:
    """The gaps ``(..., T, P)`` of robots ``i`` and ``j`` (pairs) of one ``radius``: pair by
    pair, each robot's coordinates a view (a gather of every pair's costs twice as much)."""
    x, y = xy[..., 0], xy[..., 1]
    gaps = np.empty((*xy.shape[:-2], len(i)))
    for p, (a, b) in enumerate(zip(i.tolist(), j.tolist(), strict=True)):
        gaps[..., p] = planar_length(x[..., a] - x[..., b], y[..., a] - y[..., b])
    return gaps - 2 * radius


def _path_lengths(trajectory: Trajectory) -> NDArray[np.float64]:
    """Upper bounds on each robot's path length over each step, (T − 1, R)."""
    xy = trajectory.pose[..., :2]
    chord = planar_length(np.diff(xy[..., 0], axis=0), np.diff(xy[..., 1], axis=0))
    dt = np.diff(trajectory.t)[:, None]
    turn = np.maximum(np.abs(trajectory.control[:-1, :, 1]), np.abs(trajectory.control[1:, :, 1]))
    lengths: NDArray[np.float64] = chord * (1 + (turn * dt) ** 2 / 24) + 1e-9
    return lengths


def _exact(
    broad: NDArray[np.float64], measure: Callable[[int, int], float]
) -> tuple[float | None, list[tuple[int, int]]]:
    """Smallest exact gap over the near entries and every pair's closest sample, and the
    (sample, pair) entries in contact."""
    if broad.size == 0:
        return None, []
    near = broad < NEAR
    near[np.argmin(broad, axis=0), np.arange(broad.shape[1])] = True
    samples, pairs = np.nonzero(near)
    gaps = np.array([measure(int(k), int(p)) for k, p in zip(samples, pairs, strict=True)])
    touching = [(int(k), int(p)) for k, p, g in zip(samples, pairs, gaps, strict=True) if g <= 0]
    return float(gaps.min()), touching


def _events(touching: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The (sample, pair) where each run of contact of a pair starts."""
    seen = set(touching)
    return sorted((k, p) for k, p in touching if (k - 1, p) not in seen)


ALL_PAIRS_ROBOTS = 64
"""Up to this many robots every pair is checked; above, the pairs a grid finds near
(:mod:`formation.control.analysis.broadphase`), with a reach doubled until it provably holds the
smallest gap and the smallest between-samples bound of all pairs."""


def _robot_pairs(
    xy: NDArray[np.float64], lengths: NDArray[np.float64], radius: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The robot pairs to check and their gaps ``(T, P)``."""
    robots = xy.shape[1]
    if robots <= ALL_PAIRS_ROBOTS:
        i, j = np.triu_indices(robots, k=1)
        return i, j, _pair_gaps(xy, i, j, radius)
    steps = float(lengths.max(initial=0.0))
    span = float(np.linalg.norm(np.nanmax(xy, axis=(0, 1)) - np.nanmin(xy, axis=(0, 1))))
    reach = 2 * radius + 1.0
    while True:
        i, j = near_pairs(xy, reach)
        gap = _pair_gaps(xy, i, j, radius)
        # Any pair left out stays more than reach − 2 radius apart at every sample, so its
        # gap and its bound between samples (at least that minus two steps) are larger.
        outside = reach - 2 * radius - 2 * steps
        if (gap.size and gap.min() < outside) or reach > span + 2 * radius:
            return i, j, gap
        reach *= 2


def check_collisions(
    trajectory: Trajectory,
    radius: float,
    obstacles: Sequence[Disc] = (),
    walls: Sequence[Wall] = (),
    *,
    between_samples: bool = True,
) -> CollisionReport:
    """Check a rollout for contacts between its robots and with ``obstacles`` (discs, moving
    ones where they are at each sample) and ``walls`` (contacts name them ``obstacle k`` and
    ``wall k``); the bound between samples where ``between_samples`` asks for it (else the
    clearance's is None, and the path lengths it takes are not computed)."""
    xy = trajectory.pose[..., :2]
    names = trajectory.names
    measure = _Measure(radius, obstacles, walls)
    robots = xy.shape[1]
    needed = between_samples or robots > ALL_PAIRS_ROBOTS  # (a grid's reach takes them too)
    lengths = _path_lengths(trajectory) if needed else np.zeros((0, robots))
    i, j, rr_gap = _robot_pairs(xy, lengths, radius)
    rr, rr_touch = _exact(
        rr_gap, lambda k, p: measure.robots(xy[k, i[p]], xy[k, j[p]], -rr_gap[k, p])
    )
    bounds = []
    if i.size and between_samples:
        bounds.append((rr_gap[:-1] + rr_gap[1:] - lengths[:, i] - lengths[:, j]) / 2)
    contacts = [
        Contact(float(trajectory.t[k]), names[i[p]], names[j[p]]) for k, p in _events(rr_touch)
    ]
    ro = None
    labels = [f"obstacle {k}" for k in range(len(obstacles))]
    labels += [f"wall {k}" for k in range(len(walls))]
    if labels:
        centres = [o.center_at(trajectory.t)[:, None, :] for o in obstacles]  # (T, 1, 2)
        surface = [
            planar_length(xy[..., 0] - c[..., 0], xy[..., 1] - c[..., 1]) - o.radius
            for o, c in zip(obstacles, centres, strict=True)
        ]
        surface += [wall.distance(xy) for wall in walls]
        robot, obstacle = np.divmod(np.arange(len(names) * len(labels)), len(labels))
        ro_gap = (np.stack(surface, axis=-1) - radius).reshape(len(xy), -1)

        def gap(k: int, p: int) -> float:
            o = int(obstacle[p])
            at = centres[o][k, 0] if o < len(obstacles) else None
            return measure.obstacle(xy[k, robot[p]], o, -ro_gap[k, p], at)

        ro, ro_touch = _exact(ro_gap, gap)
        if between_samples:
            dt = np.diff(trajectory.t)[:, None]
            drift = [o.speed for o in obstacles] + [0.0] * len(walls)
            moved = dt * np.asarray(drift)[obstacle]  # how far each obstacle moves in a step
            bounds.append((ro_gap[:-1] + ro_gap[1:] - lengths[:, robot] - moved) / 2)
        contacts += [
            Contact(float(trajectory.t[k]), names[robot[p]], labels[obstacle[p]])
            for k, p in _events(ro_touch)
        ]
    between = min((float(b.min()) for b in bounds if b.size), default=None)
    ordered = tuple(sorted(contacts, key=lambda c: c.t))
    return CollisionReport(Clearance(rr, ro, between), ordered)

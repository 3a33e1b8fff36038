"""The lead robot tracking its plan with feedback, at its control rate.

At each tick ``t_k`` of its controller (period ``T``) the leader compares its pose with the
plan's reference pose there and commands, held until the next tick, the tracking law of
Kanayama, Kimura, Miyazaki & Noguchi ("A stable tracking control method for an autonomous
mobile robot", IEEE ICRA 1990)::

    e = R(θ)ᵀ (p_r − p),  e_θ = θ_r − θ
    v = v_r cos e_θ + k_x e_x
    ω = ω_r + v_r (k_y e_y + k_θ sin e_θ)

about a feedforward ``[v_r, ω_r]``: the arc that takes the reference pose at ``t_k`` to its
pose at ``t_k + T`` (a held command drives an arc; for a plan that is an arc over the tick,
feedforward alone tracks it exactly). The command is then kept within the leader's velocity
box and moved from the last by at most ``a_max T`` and ``alpha_max T``: the held,
rate-limited sequence the rollout replays (:class:`~formation.control.model.leader.Driver`
leaves it unchanged).

The loop is sampled: the error is read every ``T`` and the command held between. Linearised
about the reference, the along-track error of a held command evolves as
``e_x⁺ = (1 − k_x T) e_x``, and the lateral error ``z = e_y`` with ``w = v_r e_θ`` as a
double integrator under held feedback ``u = −a z − b w`` (``a = v_r² k_y``, ``b = v_r k_θ``)::

    z⁺ = z + T w + T²/2 u,   w⁺ = w + T u
    λ² − (2 − bT − aT²/2) λ + (1 − bT + aT²/2) = 0

whose roots lie inside the unit circle iff ``k_x T < 2``, ``bT < 2`` and ``aT² < 2bT`` (Jury's
test). With ``k_θ = 2 √k_y`` and ``q = |v_r| √k_y T`` that is ``q < 1``; at ``q = 1`` and
``k_x T = 1`` the loop is on the edge (a tick's correction overshoots, the rate limits turn
that into a limit cycle between them). The gains are therefore capped per tick so that
``k_x T`` and ``|v_r| T max(√k_y, k_θ/2)`` are at most :data:`STABLE_KT` (1/2: every pole real
and inside 0.7, with room for the lag the acceleration limits add); at high rates (50 Hz and
1.5 m/s: 0.24) the gains are as given.

It runs before the rollout, deterministically: the leader does not react to its followers,
so its pose is integrated here as the rollout integrates it. The engine's safety filter sees
the tracked command as the leader's nominal: where it changes it, the leader leaves the
tracked motion, and this tracker, run beforehand, does not correct that (``summary.json``'s
``safety_filter`` says when the filter acted, on whom and by how much, and
``plan.executed_clearance_holds`` whether the rolled-out leader kept to the tracked motion
whose clearance is certified)."""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.geometry import planar_length
from formation.control.model.leader import Driver, HeldMotion, arc, clipped, sinc
from formation.control.model.validation import positive


@dataclass(frozen=True)
class Gains:
    """Kanayama's gains: along track ``k_x`` (1/s), across ``k_y`` (1/m²) and on the heading
    ``k_θ`` (1/m); ``k_θ = 2 √k_y`` damps the linearised error critically at 1 m/s."""

    k_x: float = 10.0
    k_y: float = 64.0
    k_theta: float = 16.0

    def __post_init__(self) -> None:
        for name in ("k_x", "k_y", "k_theta"):
            positive(getattr(self, name), name)


STABLE_KT = 0.5
"""The most a gain times the tick may be (``k_x T``, ``|v_r| √k_y T``): see the module."""

TOLERANCE_M = 0.05
"""The tracking error (m) beyond which a run warns that its leader does not follow its plan
(its rate too low, or its acceleration limits too tight, for the plan's motion)."""


@dataclass(frozen=True)
class Box:
    """The commands the leader may hold: ``v_min ≤ v ≤ v_max`` (m/s), ``|ω| ≤ w_max`` (rad/s)."""

    v_min: float = -math.inf
    v_max: float = math.inf
    w_max: float = math.inf


class Reference(Protocol):
    """A plan the leader tracks: its poses ``(len(t), 3)`` at times ``t`` (s)."""

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]: ...


def wrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles onto (−π, π]."""
    return np.asarray(np.pi - np.mod(np.pi - angle, 2 * np.pi), dtype=float)


def arc_command(start: Sequence[float], end: Sequence[float], T: float) -> tuple[float, float]:
    """The ``[v, ω]`` whose arc, held for ``T`` s, turns ``start``'s heading into ``end``'s
    and covers the chord's projection on the arc's mean heading."""
    w = float(end[2] - start[2]) / T
    half = w * T / 2
    mean = float(start[2]) + half
    chord = (end[0] - start[0]) * math.cos(mean) + (end[1] - start[1]) * math.sin(mean)
    return float(chord) / (T * sinc(half)), w


def kanayama(
    pose: Sequence[float],
    reference: Sequence[float],
    feedforward: Sequence[float],
    gains: Gains,
    tick: float = 0.0,
) -> tuple[float, float]:
    """Kanayama's ``[v, ω]`` at ``pose`` for the ``reference`` pose and its ``feedforward``,
    held ``tick`` s: the gains capped to the sampled loop's stable range (0: continuous)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = reference[0] - pose[0], reference[1] - pose[1]
    ex, ey = c * dx + s * dy, -s * dx + c * dy
    et = float(reference[2] - pose[2])
    vr, wr = float(feedforward[0]), float(feedforward[1])
    k_x, k_y, k_theta = gains.k_x, gains.k_y, gains.k_theta
    if tick > 0:
        k_x = min(k_x, STABLE_KT / tick)
        q = abs(vr) * tick * max(math.sqrt(k_y), k_theta / 2)
        if q > STABLE_KT:
            scale = STABLE_KT / q
            k_y, k_theta = k_y * scale**2, k_theta * scale
    v = vr * math.cos(et) + k_x * ex
    w = wr + vr * (k_y * ey + k_theta * math.sin(et))
    return float(v), float(w)


@dataclass(frozen=True, eq=False)
class Tracked:
    """A tracked run: ``motion`` the commands held (what the rollout replays), ``pose``
    ``(steps + 1, 3)`` the leader's integrated poses, and the largest distance (m) and heading
    error (rad) from the reference over the steps."""

    motion: HeldMotion
    pose: NDArray[np.float64]
    position_error: float
    heading_error: float


class Tracker:
    """The leader's tracking controller, fed in pieces: :meth:`drive` runs the next steps
    against the reference known so far (a replanning leader's plans are known up to now)."""

    def __init__(
        self,
        start: ArrayLike,
        dt: float,
        *,
        rate: float | None = None,
        a_max: float | None = None,
        alpha_max: float | None = None,
        box: Box = Box(),
        gains: Gains = Gains(),
        initial: ArrayLike | None = None,
    ) -> None:
        self.dt, self.box, self.gains = dt, box, gains
        limits = Driver(dt, rate=rate, a_max=a_max, alpha_max=alpha_max)
        self.ticks = limits.ticks
        self.bound: tuple[float, float] = (float(limits.bound[0]), float(limits.bound[1]))
        x, y, theta = (float(v) for v in np.asarray(start, dtype=float))
        self.pose = (x, y, theta)
        self.command: tuple[float, float] | None = None
        if initial is not None:
            v, w = (float(u) for u in np.asarray(initial, dtype=float))
            self.command = (v, w)
        self.steps = 0
        self.position_error = self.heading_error = 0.0

    def _command(self, now: Sequence[float], then: Sequence[float]) -> tuple[float, float]:
        """The command held from the tick whose reference poses at its start and end are
        ``now`` and ``then``."""
        T = self.ticks * self.dt
        v, w = kanayama(self.pose, now, arc_command(now, then, T), self.gains, T)
        box = self.box
        v, w = clipped(v, box.v_min, box.v_max), clipped(w, -box.w_max, box.w_max)
        if self.command is not None:
            (v0, w0), (dv, dw) = self.command, self.bound
            v, w = clipped(v, v0 - dv, v0 + dv), clipped(w, w0 - dw, w0 + dw)
        return v, w

    def drive(
        self, reference: Reference, count: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The next ``count`` steps: the commands decided at their ticks ``(K, 2)`` and the
        poses ``(count, 3)`` after each step (each command drives an arc, exactly)."""
        first, dt, ticks = self.steps, self.dt, self.ticks
        reads = range(-first % ticks, count, ticks)  # the ticks among them
        at = [(first + r) * dt for r in reads]
        held = ticks * dt
        after = [(first + 1 + k) * dt for k in range(count)]
        known = reference.pose_at(np.array([*at, *[a + held for a in at], *after], dtype=float))
        rows, n = known.tolist(), len(at)
        # Flat lists of floats: tuples kept per step would wake the garbage collector.
        poses: list[float] = []
        commands: list[float] = []
        # Each arc runs from the pose at a tick, or at this piece's start, to the next; a
        # piece begun between ticks holds the command in force until its first.
        ends = [*reads[1:], count] if reads else []
        if count and (not reads or reads[0] > 0):
            self._arcs(poses, reads[0] if reads else count)
        for tick, (lo, hi) in enumerate(zip(reads, ends, strict=True)):
            self.command = self._command(rows[tick], rows[n + tick])
            commands.extend(self.command)
            self._arcs(poses, hi - lo)
        self.steps += count
        driven = np.array(poses, dtype=float).reshape(count, 3)
        if count:
            error = driven - known[2 * n :]
            distance = float(planar_length(error[:, 0], error[:, 1]).max())
            self.position_error = max(self.position_error, distance)
            self.heading_error = max(self.heading_error, float(np.abs(wrap(error[:, 2])).max()))
        return np.array(commands, dtype=float).reshape(-1, 2), driven

    def _arcs(self, poses: list[float], steps: int) -> None:
        """Appends to ``poses`` the next ``steps`` poses, the command held from this one."""
        assert self.command is not None  # a run starts at a tick
        (v, w), start, dt = self.command, self.pose, self.dt
        for k in range(1, steps + 1):
            poses.extend(arc(start, v, w, k * dt))
        x, y, theta = poses[-3:]
        self.pose = (x, y, theta)


@dataclass(frozen=True)
class Tracking:
    """How the lead robot tracks: from ``start``, at ``rate`` Hz (None: every step), within
    ``a_max`` (m/s²), ``alpha_max`` (rad/s²) and the ``box``, with ``gains``; ``initial`` the
    command held before the start (None: under way, the first command is free)."""

    start: tuple[float, float, float]
    rate: float | None = None
    a_max: float | None = None
    alpha_max: float | None = None
    box: Box = Box()
    gains: Gains = field(default_factory=Gains)
    initial: tuple[float, float] | None = None

    def tracker(self, dt: float) -> Tracker:
        return Tracker(
            self.start,
            dt,
            rate=self.rate,
            a_max=self.a_max,
            alpha_max=self.alpha_max,
            box=self.box,
            gains=self.gains,
            initial=self.initial,
        )


def track(tracking: Tracking, pieces: Sequence[tuple[Reference, int]], dt: float) -> Tracked:
    """The leader tracking a reference known in ``pieces``: each the reference as known
    when it is driven and the steps it is driven for (a replanning leader's tick uses the
    plans made by then, never a later one)."""
    tracker = tracking.tracker(dt)
    commands, poses = [], [np.asarray(tracking.start, dtype=float)[None]]
    for reference, count in pieces:
        decided, driven = tracker.drive(reference, count)
        commands.append(decided)
        poses.append(driven)
    return Tracked(
        HeldMotion(np.concatenate(commands), tracker.ticks, dt),
        np.concatenate(poses),
        tracker.position_error,
        tracker.heading_error,
    )


@dataclass(frozen=True)
class TrackedMotion:
    """``reference`` as the lead robot tracks it (a ``LeaderMotion``)."""

    reference: Reference
    tracking: Tracking

    def run(self, dt: float, steps: int) -> Tracked:
        return track(self.tracking, ((self.reference, steps),), dt)

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        return self.run(dt, steps).motion.stage_controls(dt, steps)

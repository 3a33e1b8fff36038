"""The lead robot's motion as seen by the rollout: its velocity at the RK4 stage times."""

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.validation import FieldError

MAX_TICK_STEPS = 1e9
"""The most steps a control tick may take."""


def control_ticks(rate: float | None, dt: float) -> int:
    """Steps of ``dt`` seconds per tick of a controller at ``rate`` Hz (1 for None); raises
    FieldError unless the tick is a whole number of steps."""
    if rate is None:
        return 1
    ratio = 1 / (rate * dt)
    if not math.isfinite(ratio) or ratio > MAX_TICK_STEPS:
        raise FieldError("rate", f"its period 1/rate must be at most {MAX_TICK_STEPS:g} steps dt")
    ticks = round(ratio)
    if ticks < 1 or abs(ticks * dt * rate - 1) > 1e-6:
        raise FieldError(
            "rate",
            f"its period 1/rate = {1 / rate:g} s must be a whole number of steps dt = {dt:g} s",
        )
    return int(ticks)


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
    frequency t + phase)`` (rad/s, Hz, rad): the leader disturbance of the stability analysis."""

    v: float
    amplitude: float
    frequency: float
    phase: float = 0.0

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        times = np.arange(steps)[:, None] * dt + np.array([0.0, 0.5, 1.0]) * dt
        w = self.amplitude * np.sin(2 * np.pi * self.frequency * times + self.phase)
        return np.stack([np.full_like(w, self.v), w], axis=-1)


@dataclass(frozen=True)
class DrivenMotion:
    """``motion`` as the lead robot's controller drives it: its command read at each control
    tick (``rate`` Hz; every step without one), moved from the last by at most ``a_max``
    (m/s²) and ``alpha_max`` (rad/s²) times the tick's length, and held until the next tick,
    as a motor driver does. It starts at ``motion``'s first command (the formation is under
    way at the start)."""

    motion: LeaderMotion
    rate: float | None = None
    a_max: float | None = None
    alpha_max: float | None = None

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        wanted = np.asarray(self.motion.stage_controls(dt, steps), dtype=float)
        return Driver(dt, rate=self.rate, a_max=self.a_max, alpha_max=self.alpha_max).drive(wanted)


@dataclass(frozen=True, eq=False)
class HeldMotion:
    """``commands`` ``(K, 2)`` ``[v, ω]``, each held ``ticks`` steps of ``dt`` s in turn (a
    tracked leader's, as it decided them), then rest."""

    commands: NDArray[np.float64]
    ticks: int
    dt: float

    @property
    def tick(self) -> float:
        return self.ticks * self.dt

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        if not math.isclose(dt, self.dt, rel_tol=1e-12):
            raise ValueError(f"held commands are for steps of {self.dt:g} s, not {dt:g} s")
        held = np.repeat(np.asarray(self.commands, dtype=float), self.ticks, axis=0)[:steps]
        held = np.concatenate([held, np.zeros((steps - len(held), 2))])
        return np.repeat(held[:, None, :], 3, axis=1)


class Driver:
    """:class:`DrivenMotion`'s controller, fed in pieces: :meth:`drive` takes the wanted stage
    velocities of the steps after those it was last given and returns them as driven (a
    replanning leader's motion is known only up to now)."""

    def __init__(
        self,
        dt: float,
        *,
        rate: float | None = None,
        a_max: float | None = None,
        alpha_max: float | None = None,
    ) -> None:
        self.ticks = control_ticks(rate, dt)
        self.free = rate is None and a_max is None and alpha_max is None
        limit = [np.inf if a is None else a * self.ticks * dt for a in (a_max, alpha_max)]
        self.bound = np.array(limit)
        self.steps = 0
        self.command: NDArray[np.float64] | None = None

    def drive(self, wanted: NDArray[np.float64]) -> NDArray[np.float64]:
        """``wanted`` ``(n, 3, 2)`` of the next n steps, driven."""
        first, count = self.steps, len(wanted)
        self.steps += count
        if self.free:
            return wanted
        previous = np.zeros(2) if self.command is None else self.command
        reads = np.arange(-first % self.ticks, count, self.ticks)  # the ticks among them
        held = None if self.command is None else (float(self.command[0]), float(self.command[1]))
        dv, dw = (float(b) for b in self.bound)
        decided: list[float] = []  # flat: tuples kept per tick would wake the collector
        read = wanted[reads, 0]
        for v, w in zip(read[:, 0].tolist(), read[:, 1].tolist(), strict=True):
            if held is not None:
                v, w = (
                    clipped(v, held[0] - dv, held[0] + dv),
                    clipped(w, held[1] - dw, held[1] + dw),
                )
            held = (v, w)
            decided.extend(held)
        commands = np.array(decided, dtype=float).reshape(-1, 2)
        if decided:
            self.command = commands[-1]
        # Each step holds the command of the last tick at or before it; before this piece's
        # first tick, the one held from before.
        in_force = np.searchsorted(reads, np.arange(count), side="right")
        driven = np.concatenate([previous[None, :], commands])[in_force]
        return np.repeat(driven[:, None, :], 3, axis=1)


def arcs(
    start: NDArray[np.float64], commands: NDArray[np.float64], s: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The poses ``(K, m, 3)`` of unicycles from ``start`` ``(K, 3)`` after holding
    ``commands`` ``(K, 2)`` ``[v, ω]`` for each of the times ``s`` ``(m,)``: arcs, in closed
    form (the chord ``v s sinc(ω s / 2)`` along the mean heading)."""
    v, w = commands[:, :1], commands[:, 1:]
    half = w * s / 2
    reach = v * s * np.sinc(half / np.pi)  # np.sinc(x) = sin(πx) / (πx)
    mean = start[:, 2:3] + half
    return np.stack(
        [
            start[:, :1] + reach * np.cos(mean),
            start[:, 1:2] + reach * np.sin(mean),
            start[:, 2:3] + w * s,
        ],
        axis=-1,
    )


def clipped(value: float, low: float, high: float) -> float:
    """``np.minimum(high, np.maximum(low, value))`` on floats (a NaN stays NaN)."""
    if math.isnan(value) or math.isnan(low) or math.isnan(high):
        return math.nan
    at_least = low if value < low else value
    return high if at_least > high else at_least


def sinc(x: float) -> float:
    """``sin(x) / x`` (1 at 0), computed as ``np.sinc(x / π)`` computes it."""
    y = x / math.pi
    y = math.pi * (y if y != 0 else 1e-20)
    return math.sin(y) / y


def arc(start: Sequence[float], v: float, w: float, s: float) -> tuple[float, float, float]:
    """:func:`arcs` for one unicycle and one time, on floats: its pose from ``start`` after
    holding ``[v, ω]`` for ``s`` s. The same operations: the same numbers where NumPy's sin
    and cos are libm's (x86-64 without AVX-512), else within their last bit."""
    half = w * s / 2
    reach = v * s * sinc(half)
    mean = start[2] + half
    return start[0] + reach * math.cos(mean), start[1] + reach * math.sin(mean), start[2] + w * s


def drive(stages: NDArray[np.float64], start: ArrayLike, dt: float) -> NDArray[np.float64]:
    """The unicycle's poses ``(steps + 1, 3)`` from ``start``, driven by RK4 stage velocities
    ``stages`` ``(steps, 3, 2)`` (as the rollout integrates the lead robot)."""
    pose = np.empty((len(stages) + 1, 3))
    pose[0] = start

    def rhs(x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.array([u[0] * math.cos(x[2]), u[0] * math.sin(x[2]), u[1]])

    for k in range(len(stages)):
        x, (u0, um, u1) = pose[k], stages[k]
        k1 = rhs(x, u0)
        k2 = rhs(x + dt / 2 * k1, um)
        k3 = rhs(x + dt / 2 * k2, um)
        k4 = rhs(x + dt * k3, u1)
        pose[k + 1] = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return pose

"""Imperfect sensing: each follower, as a sampled-data controller, measures its leaders at the
start of every step and holds its control over the step.

A measurement of a leader is the distance ``l`` and bearing ``ψ`` of the follower's castor from
the leader and the leader's heading relative to the follower's; ``noise_l`` (m) and
``noise_psi`` (rad) add Gaussian noise to ``l`` and ``ψ``. The leader's velocity is broadcast,
with Gaussian noise ``noise_v`` (m/s) and ``noise_w`` (rad/s), or, with ``estimate_velocity``,
estimated by the follower from its own measurements ``window`` steps apart. Everything the
follower measures is ``delay`` steps old. The same ``seed`` gives the same noise, bit for bit."""

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.laws.lpsi import lpsi_shape
from formation.control.model.unicycle import castor, wrap_angle
from formation.control.model.validation import check, non_negative

NOISE_PER_LEADER = 4
"""Noise samples per follower and leader slot and step: ``[l, ψ, v, ω]``."""
SLOTS = 2
"""Leader slots per follower (l–l has two; l–ψ uses the first)."""


@dataclass(frozen=True)
class Sensing:
    """Standard deviations of the measurement noise, the delay and the velocity estimate's
    window (in steps, at least 1), and the noise seed."""

    noise_l: float = 0.0
    noise_psi: float = 0.0
    noise_v: float = 0.0
    noise_w: float = 0.0
    delay: int = 0
    estimate_velocity: bool = False
    window: int = 10
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("noise_l", "noise_psi", "noise_v", "noise_w"):
            non_negative(getattr(self, name), name)
        check(self.delay >= 0, "delay", f"must not be negative (got {self.delay})")
        check(self.window >= 1, "window", f"must be at least 1 (got {self.window})")
        check(self.seed >= 0, "seed", f"must not be negative (got {self.seed})")

    def noise(self, steps: int, followers: int) -> NDArray[np.float64]:
        """``(steps, followers, SLOTS, 4)`` noise samples ``[l, ψ, v, ω]``, seeded."""
        scale = np.array([self.noise_l, self.noise_psi, self.noise_v, self.noise_w])
        shape = (steps, followers, SLOTS, NOISE_PER_LEADER)
        drawn = _kept_draws if math.prod(shape) <= KEPT_DRAWS else _draws
        return np.asarray(drawn(self.seed, shape) * scale, dtype=float)


KEPT_DRAWS = 1 << 18
"""Up to this many draws (2 MB) of a seed are kept, for its next rollout at any noise (a
sweep's variants of one seed: 0.75 ms each for 3 followers over 1500 steps); more are drawn
anew each time (a large formation's would hold their memory)."""


def _draws(seed: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """The standard normal draws of ``seed`` that :meth:`Sensing.noise` scales (read-only)."""
    draws = np.random.default_rng(seed).standard_normal(shape)
    draws.setflags(write=False)
    return draws


@functools.lru_cache(maxsize=16)
def _kept_draws(seed: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """:func:`_draws`, kept (16 of at most :data:`KEPT_DRAWS` each: 32 MB at most)."""
    return _draws(seed, shape)


def measured_leader(follower: ca.SX, leader: ca.SX, noise: ca.SX, d: ca.SX) -> ca.SX:
    """The leader's pose as the follower places it from its noisy ``l`` and ``ψ``: the
    leader's heading exact, its position put back from the follower's castor."""
    length, psi, _ = lpsi_shape(follower, leader, d)
    length, psi = length + noise[0], psi + noise[1]
    bearing = leader[2] + psi
    c = castor(follower, d)
    return ca.vertcat(c[0] - length * ca.cos(bearing), c[1] - length * ca.sin(bearing), leader[2])


def estimated_velocity(now: ca.SX, before: ca.SX, span: ca.SX) -> ca.SX:
    """``[v, ω]`` of a leader from two measured poses ``span`` seconds apart (0 without
    an earlier pose: ``span = 0``)."""
    dx, dy = now[0] - before[0], now[1] - before[1]
    heading = wrap_angle(now[2] - before[2])
    mid = before[2] + heading / 2
    rate = ca.if_else(span > 0, 1 / ca.fmax(span, 1e-300), 0)
    return ca.vertcat((dx * ca.cos(mid) + dy * ca.sin(mid)) * rate, heading * rate)

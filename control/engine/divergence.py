"""Telling a rollout that diverged from one that ran: the first sample at which any robot's pose
or command is not finite or leaves bounds no formation comes near."""

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MAX_DISTANCE_M = 1e4
"""Farther than this from the lead robot, a follower has left its formation for good."""
MAX_SPEED = 1e3
"""m/s: a commanded |v| above this is no robot's."""
MAX_TURN_RATE = 1e4
"""rad/s: a commanded |ω| above this is no robot's."""


class Insane(enum.IntEnum):
    """Why a sample left sane bounds (the C driver reports the code, in this order)."""

    NONE = 0
    NOT_FINITE = 1
    FAR = 2
    FAST = 3
    SPINNING = 4

    @property
    def reason(self) -> str:
        return {
            Insane.NONE: "within bounds",
            Insane.NOT_FINITE: "a pose or command is not finite",
            Insane.FAR: f"farther than {MAX_DISTANCE_M:g} m from the lead robot",
            Insane.FAST: f"|v| above {MAX_SPEED:g} m/s",
            Insane.SPINNING: f"|ω| above {MAX_TURN_RATE:g} rad/s",
        }[self]


@dataclass(frozen=True)
class Divergence:
    """The rollout left sane bounds at sample ``step`` (time ``t``), first for ``robot``,
    because of ``reason``."""

    step: int
    t: float
    robot: str
    reason: str


def find_divergence(
    t: NDArray[np.float64],
    pose: NDArray[np.float64],
    control: NDArray[np.float64],
    names: tuple[str, ...],
    active: NDArray[np.bool_] | None = None,
) -> Divergence | None:
    """The first sample of ``pose`` (T, R, 3) and ``control`` (T, R, 2) out of bounds, among
    the ``active`` (T, R) robots (all by default), or None."""
    if active is None:
        active = np.ones(pose.shape[:2], dtype=bool)
    finite = np.asarray(np.isfinite(pose).all(axis=-1) & np.isfinite(control).all(axis=-1))
    with np.errstate(invalid="ignore", over="ignore"):
        far = np.linalg.norm(pose[..., :2] - pose[:, :1, :2], axis=-1) > MAX_DISTANCE_M
        fast = np.abs(control[..., 0]) > MAX_SPEED
        spinning = np.abs(control[..., 1]) > MAX_TURN_RATE
    reasons: tuple[tuple[NDArray[np.bool_], str], ...] = (
        (~finite, Insane.NOT_FINITE.reason),
        (far, Insane.FAR.reason),
        (fast, Insane.FAST.reason),
        (spinning, Insane.SPINNING.reason),
    )
    bad = np.zeros(pose.shape[:2], dtype=bool)
    for mask, _ in reasons:
        bad |= mask
    bad &= active
    rows = np.flatnonzero(bad.any(axis=1))
    if rows.size == 0:
        return None
    k = int(rows[0])
    r = int(np.flatnonzero(bad[k])[0])
    reason = next(text for mask, text in reasons if mask[k, r])
    return Divergence(k, float(t[k]), names[r], reason)

"""A rollout's result: every robot's poses, controls, l–l determinants and laws at each sample."""

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.divergence import Divergence, find_divergence


@dataclass(frozen=True)
class Trajectory:
    """A rollout sampled at ``t`` (T,): ``pose`` (T, R, 3) as [x, y, θ], ``control`` (T, R, 2)
    as [v, ω], ``sin_gap`` (T, R) the l–l determinant sin(γ1 − γ2) (NaN where no l–l law
    runs), ``mode`` (T, R) the law each robot runs (a :class:`formation.control.model.modes.Mode`:
    leader, l-psi, l-l, l-obstacle, hold), ``obstacle`` (T, R) the scenario obstacle a switched
    follower's l–l law uses (−1 otherwise), robots ``names`` (R,) with the leader first.
    ``diverged`` says where a rollout that left sane bounds was stopped (the arrays end at the
    last sample before it), None for one that ran to the end. ``nominal`` (T, R, 2) the laws'
    commands before the safety filter and ``filtered`` (T, R) what it did (a
    :class:`formation.control.laws.barrier.Status`), where the rollout records them. A series
    a rollout's formation cannot make may be a read-only constant view (no memory)."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    control: NDArray[np.float64]
    sin_gap: NDArray[np.float64]
    mode: NDArray[np.integer]
    obstacle: NDArray[np.integer]
    names: tuple[str, ...]
    diverged: Divergence | None = None
    nominal: NDArray[np.float64] | None = None
    filtered: NDArray[np.integer] | NDArray[np.float64] | None = None
    decisions: NDArray[np.float64] | None = None
    """(F, memory slots): the followers' memory (:class:`~formation.control.laws.slots.Decision`)
    a rollout continuing from the last sample starts with; None where not kept (a rollout cut
    short)."""

    def until(self, samples: int) -> "Trajectory":
        """The first ``samples`` samples."""
        return Trajectory(
            t=self.t[:samples],
            pose=self.pose[:samples],
            control=self.control[:samples],
            sin_gap=self.sin_gap[:samples],
            mode=self.mode[:samples],
            obstacle=self.obstacle[:samples],
            names=self.names,
            diverged=self.diverged,
            nominal=None if self.nominal is None else self.nominal[:samples],
            filtered=None if self.filtered is None else self.filtered[:samples],
            decisions=self.decisions if samples >= len(self.t) else None,
        )


def cut_at(trajectory: Trajectory, found: Divergence) -> Trajectory:
    """``trajectory`` ending before ``found``'s sample (at least one kept), ``diverged`` set."""
    return replace(trajectory, diverged=found).until(max(found.step, 1))


def stopped_at_divergence(trajectory: Trajectory) -> Trajectory:
    """``trajectory`` ending before the first sample out of sane bounds, with ``diverged`` set
    (itself if none is)."""
    found = find_divergence(trajectory.t, trajectory.pose, trajectory.control, trajectory.names)
    return trajectory if found is None else cut_at(trajectory, found)

"""What the leader knows of the discs: their centres measured now and ``window`` s before
(each with Gaussian noise), and from the two a constant-velocity prediction, the only disc the
planner is given. Nothing is measured before a disc exists (a disc on a path or walk, from
its first waypoint's time; any disc before the predictor's ``since``): until ``window`` s
have passed the velocity is the one between the first measurement and now, and with one
measurement only it is unknown (planned as standing). A walk was otherwise predicted as if it
had stood still before, at ``speed · t / window`` in the first re-solves. A disc beyond
``range`` of the leader is not seen: it is planned as absent, far away where its constraint
is inactive (the problem keeps its size, so the solver's structure is reused)."""

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.model.obstacles import Disc
from formation.control.model.validation import check, non_negative, positive

MAX_TIME_S = 1e7
"""Measurement times (s) lie within ±this (the noise generator's seed is a count of ms)."""

UNSEEN_M = 1000.0
"""How far (m) from the leader an unseen disc is planned: beyond any horizon's reach."""


@dataclass(frozen=True)
class Prediction:
    """How the leader measures and predicts each disc: two measurements of its centre
    ``window`` s apart, each with Gaussian ``noise`` (m, standard deviation per axis, from a
    generator seeded by ``seed``), seen within ``range`` m of the leader (None: anywhere)."""

    window: float = 0.5
    noise: float = 0.0
    range: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        positive(self.window, "window")
        non_negative(self.noise, "noise")
        check(self.seed >= 0, "seed", f"must not be negative (got {self.seed})")
        if self.range is not None:
            positive(self.range, "range")


@dataclass(frozen=True)
class Predicted:
    """The discs as the leader predicts them at ``t`` (s), each from its centre then (its own
    time 0 is ``t``), and which of them it ``seen``."""

    t: float
    discs: tuple[Disc, ...]
    seen: tuple[bool, ...]

    def error(self, truth: Sequence[Disc], t: float) -> float:
        """How far (m) the seen predictions are, at ``t``, from where the discs truly are:
        how wrong the prediction turned out (0 with none seen)."""
        gaps = [
            math.dist(disc.center_at(t - self.t), real.center_at(t))
            for disc, real, seen in zip(self.discs, truth, self.seen, strict=True)
            if seen
        ]
        return max(gaps, default=0.0)


class Predictor:
    """Measures ``truth`` (the discs as they really move) and predicts them. Each measurement's
    noise is drawn from a generator seeded by the seed, the disc and the time (ms), so the
    same measurement is the same wherever it is made: a run is repeatable, and the start's
    prediction is the same at parsing and at the first re-solve."""

    def __init__(
        self,
        truth: Sequence[Disc],
        prediction: Prediction | None = None,
        *,
        since: float = -MAX_TIME_S,
    ) -> None:
        self.truth = tuple(truth)
        self.prediction = prediction or Prediction()
        self.since = since
        """When (s) the first measurement was made: none exists before."""

    def _earliest(self, disc: Disc, t: float) -> float:
        """The earlier measurement's time: ``window`` s before ``t``, or the first there is."""
        first = disc.path[0][0] if disc.path else self.since
        return min(max(t - self.prediction.window, first, self.since), t)

    def _measured(self, index: int, disc: Disc, t: float) -> NDArray[np.float64]:
        centre = np.asarray(disc.center_at(t), dtype=float)
        if not self.prediction.noise:
            return centre
        stamp = round((t + MAX_TIME_S) * 1e3)
        rng = np.random.default_rng((self.prediction.seed, index, stamp))
        measured: NDArray[np.float64] = centre + rng.normal(0.0, self.prediction.noise, 2)
        return measured

    def predict(self, t: float, leader: ArrayLike) -> Predicted:
        """The discs as the leader at ``leader = (x, y, …)`` predicts them at ``t`` (s)."""
        check(abs(t) < MAX_TIME_S, "t", f"must lie within ±{MAX_TIME_S:g} s")
        reach = self.prediction.range
        at = np.asarray(leader, dtype=float)[:2]
        discs, seen = [], []
        for index, disc in enumerate(self.truth):
            earlier = self._earliest(disc, t)
            before = self._measured(index, disc, earlier)
            now = self._measured(index, disc, t)
            visible = reach is None or float(np.hypot(*(now - at))) <= reach
            if visible:
                velocity = (now - before) / (t - earlier) if t > earlier else np.zeros(2)
                discs.append(
                    Disc(
                        (float(now[0]), float(now[1])),
                        disc.radius,
                        (float(velocity[0]), float(velocity[1])),
                    )
                )
            else:
                far = (float(at[0]) + UNSEEN_M, float(at[1]) + UNSEEN_M)
                discs.append(Disc(far, disc.radius))
            seen.append(visible)
        return Predicted(t, tuple(discs), tuple(seen))

"""Where the leader thought the moving discs would go: for each time, the prediction the plan in
force was made among (the start's for a plan made once, the last re-solve's when replanning)."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.model.obstacles import Disc
from formation.scenarios.jobs.pipeline import RunResult

FAR_M = 100.0
"""A prediction this far from the disc it predicts stands for a disc not seen (see
planner.prediction): not drawn."""


@dataclass(frozen=True)
class Predictions:
    """From ``starts[j]`` (s) on, the discs were predicted as ``discs[j]`` (one per scenario
    obstacle, in its order) over the plan's ``horizons[j]`` (s)."""

    starts: NDArray[np.float64]
    discs: tuple[tuple[Disc, ...], ...]
    horizons: tuple[float, ...]

    def track(self, index: int, t: float, truth: Disc) -> NDArray[np.float64] | None:
        """Obstacle ``index``'s predicted track ``(n, 2)`` from the plan in force at ``t`` to
        its end, and its predicted centre at ``t`` last; None where it was not seen."""
        j = int(np.searchsorted(self.starts, t, side="right")) - 1
        if j < 0 or index >= len(self.discs[j]):
            return None
        start, disc = float(self.starts[j]), self.discs[j][index]
        now = disc.center_at(t - start)
        if np.hypot(*(now - truth.center_at(t))) > FAR_M:
            return None
        ahead = np.linspace(t - start, self.horizons[j], 20)
        points: NDArray[np.float64] = np.vstack([disc.center_at(ahead), now])
        return points


def predictions(result: RunResult) -> Predictions | None:
    """The predictions of ``result``'s moving discs, or None when no disc moves or no leader
    was planned."""
    scenario = result.scenario
    if scenario.planning is None or not any(o.moving for o in scenario.obstacles):
        return None
    receding = result.receding
    if receding is not None and len(receding.predictions) == len(receding.plans):
        return Predictions(
            np.asarray(receding.starts, dtype=float),
            receding.predictions,
            tuple(plan.duration for plan in receding.plans),
        )
    return Predictions(np.zeros(1), (scenario.planning.obstacles,), (scenario.planning.duration,))

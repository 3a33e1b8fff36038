"""The C driver's and the VM's divergence verdict at the distance bound itself: a follower
exactly MAX_DISTANCE_M from the lead robot is within it, one a last bit farther is not (the
driver takes the root only near the bound; the verdict is the root's)."""

import numpy as np
import pytest

from formation.control import Follower, Formation, LPsiLaw, SegmentMotion, Simulator
from formation.control.engine.divergence import MAX_DISTANCE_M, Insane
from formation.control.engine.settings import LoopSettings

FORMATION = Formation("L", (Follower("F", LPsiLaw("L", 1.0, 2.5)),), 0.1, v_max=1.0, w_max=2.0)
MOTION = SegmentMotion(((0.05, 0.5, 0.0),))


@pytest.mark.parametrize("beyond", [False, True])
def test_a_follower_at_the_bound_diverges_alike_on_both_backends(beyond: bool) -> None:
    x = np.nextafter(MAX_DISTANCE_M, np.inf) if beyond else MAX_DISTANCE_M
    start = np.array([[0.0, 0.0, 0.0], [-x, 0.0, 0.0]])
    settings = LoopSettings(radius=0.1)
    runs = [
        Simulator(FORMATION, settings, backend=b).run(MOTION, start, 0.01, 5)
        for b in ("c", "casadi")
    ]
    for run in runs:
        if beyond:
            assert run.diverged is not None and run.diverged.robot == "F"
            assert run.diverged.t == 0.0 and run.diverged.reason == Insane.FAR.reason
        else:
            assert run.diverged is None
    np.testing.assert_array_equal(runs[0].pose, runs[1].pose)

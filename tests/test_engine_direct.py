"""The engine's direct path (exact followers that do not switch, the safety filter off: every
follower decides by its deciding stage kernel, free of limits where none is set) equals CasADi's
VM bit for bit, with limits set and unset, for each law that takes it, to the last sample."""

import numpy as np
import pytest

from formation.control import (
    Disc,
    Follower,
    Formation,
    LLaw,
    LObstacleLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
    TrailLaw,
)
from formation.control.engine.kernels import free_of_limits
from formation.control.engine.layout import formation_data
from formation.control.engine.settings import LoopSettings
from formation.control.laws.barrier import SafetyFilter

LAWS_ONLY = LoopSettings(barrier=SafetyFilter(enabled=False))
MOTION = SegmentMotion(((2.0, 1.0, 0.0), (2.0, 1.0, 0.6), (2.0, 0.7, -0.4)))
LIMITS = {"v_max": 1.2, "w_max": 1.5, "v_min": -0.2, "a_max": 0.9, "alpha_max": 3.0}


def _formation(limits: bool) -> Formation:
    followers = (
        Follower("B", LPsiLaw("A", 1.0, 2.6)),
        Follower("C", LPsiLaw("B", 0.8, -2.8), (1.0, 3.0)),
        Follower("D", LLaw(("B", "C"), (1.0, 1.1))),
        Follower("E", TrailLaw("A", 1.2, 3.1)),
        Follower("F", LObstacleLaw("A", Disc((0.5, -1.5), 0.5), 1.0, 0.4)),
    )
    return Formation("A", followers, 0.15, **(LIMITS if limits else {}))


START = [[0, 0, 0], [-1.0, 0.5, 0.2], [-1.8, 0.2, -0.3], [-2.2, 0.9, 0.1], [-1.1, 0.0, 0.0]]
START += [[-0.5, -0.9, 0.0]]


@pytest.mark.parametrize("limits", [False, True], ids=["free", "limited"])
def test_the_direct_path_equals_the_vm(limits: bool) -> None:
    formation = _formation(limits)
    assert free_of_limits(formation_data(formation, LAWS_ONLY).shared) is not limits
    a = Simulator(formation, LAWS_ONLY, backend="c").run(MOTION, START, 0.01, 200)
    b = Simulator(formation, LAWS_ONLY, backend="casadi").run(MOTION, START, 0.01, 200)
    assert a.diverged is None and len(a.t) == 201
    for name in ("pose", "control", "mode", "obstacle", "nominal", "decisions"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.sin_gap, b.sin_gap)


@pytest.mark.parametrize("distance", [9899.0, 9900.0, 9999.9999, 10000.0, 10000.0001])
def test_the_divergence_report_at_the_distance_bound_equals_the_vm(distance: float) -> None:
    """The driver takes a distance's root only near the bound (0.98 of its square): on either
    side of that and of the bound it reports what the VM's check does, farther first."""
    formation = Formation("A", (Follower("B", LPsiLaw("A", 1.0, 2.6)),), 0.15)
    start = [[0.0, 0.0, 0.0], [-distance, 0.0, 0.0]]
    a = Simulator(formation, LAWS_ONLY, backend="c").run(MOTION, start, 0.01, 5)
    b = Simulator(formation, LAWS_ONLY, backend="casadi").run(MOTION, start, 0.01, 5)
    assert a.diverged is not None and a.diverged == b.diverged
    assert a.diverged.step == 0 and a.diverged.robot == "B"
    far = "farther than" in a.diverged.reason
    assert far is (distance > 10000.0), a.diverged.reason

"""The safety filter's neighbour search in the C driver (a grid of the pass's poses) picks the
neighbours the VM's search among every robot picks, bit for bit: in a crowd, with the range
bounded and unbounded, exact and sampled; robots exactly a range apart, on cell edges."""

import numpy as np
import pytest
from numpy.typing import NDArray

from formation.control import Follower, Formation, LPsiLaw, SegmentMotion, Simulator
from formation.control.engine.settings import LoopSettings
from formation.control.engine.trajectory import Trajectory
from formation.control.laws.barrier import NEIGHBOURS, SafetyFilter, Status

FIELDS = ("pose", "control", "nominal", "filtered", "mode")
MOTION = SegmentMotion(((1.0, 0.5, 0.0), (1.5, 0.0, 1.5)))


def _crowd(robots: int) -> Formation:
    """A tree of short l–ψ links: robot i behind robot (i − 1) // 3."""
    followers = []
    for i in range(1, robots):
        bearing = (1 if i % 2 else -1) * (2.0 + 0.45 * ((i - 1) % 3))
        followers.append(Follower(f"R{i}", LPsiLaw(f"R{(i - 1) // 3}", 0.35, bearing)))
    return Formation("R0", tuple(followers), 0.1, v_max=1.0, w_max=2.0)


def _both(
    formation: Formation, settings: LoopSettings, start: NDArray[np.float64], steps: int
) -> Trajectory:
    c = Simulator(formation, settings, backend="c").run(MOTION, start, 0.01, steps)
    vm = Simulator(formation, settings, backend="casadi").run(MOTION, start, 0.01, steps)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(c, name), getattr(vm, name), err_msg=name)
    return c


@pytest.mark.parametrize(("range_m", "rate"), [(1.0, None), (None, 50.0)])
def test_in_a_crowd_c_and_vm_filter_alike(range_m: float | None, rate: float | None) -> None:
    robots = 12
    start = np.zeros((robots, 3))
    rng = np.random.default_rng(3)
    start[:, :2] = rng.uniform(-1.2, 1.2, (robots, 2))
    start[:, 2] = rng.uniform(-3.0, 3.0, robots)
    settings = LoopSettings(radius=0.1, rate=rate, barrier=SafetyFilter(range=range_m))
    c = _both(_crowd(robots), settings, start, 30)
    assert c.diverged is None and c.filtered is not None
    assert np.count_nonzero(c.filtered == Status.CHANGED) > 50
    gaps = np.hypot(*np.moveaxis(c.pose[:, :, None, :2] - c.pose[:, None, :, :2], -1, 0))
    in_range = np.count_nonzero(gaps <= (range_m or np.inf), axis=-1) - 1
    assert in_range.max() > NEIGHBOURS  # which of them the filter takes matters


@pytest.mark.parametrize("robots", [3, NEIGHBOURS + 1])
def test_few_robots_each_a_candidate_filter_as_the_vm(robots: int) -> None:
    # No robot has more others than a filter senses: the driver looks at every one (no
    # grid), and the range alone leaves some out.
    start = np.zeros((robots, 3))
    rng = np.random.default_rng(5)
    start[:, :2] = rng.uniform(-0.6, 0.6, (robots, 2))
    settings = LoopSettings(radius=0.1, rate=50.0, barrier=SafetyFilter(range=0.45))
    c = _both(_crowd(robots), settings, start, 30)
    assert c.filtered is not None and np.count_nonzero(c.filtered == Status.CHANGED) > 0
    gaps = np.hypot(*np.moveaxis(c.pose[:, :, None, :2] - c.pose[:, None, :, :2], -1, 0))
    assert np.any(gaps > 0.45)  # some out of range


def test_robots_a_range_apart_are_sensed_as_the_vm_senses_them() -> None:
    # A line of robots exactly `range` apart (squared distances exactly the reach) and a
    # row at the cells' edges (this sparse, the cells are the widest, a range and the slack):
    # the grid must neither drop nor double any of them.
    range_m = 0.5
    cell = range_m * (1 + 2e-3)
    line = [(range_m * k, 0.0, 0.0) for k in range(5)]
    row = [(cell * k, cell, 0.0) for k in range(-2, 3)] + [(-cell, -cell, 0.0)]
    start = np.array(line + row)
    formation = _crowd(len(start))
    settings = LoopSettings(radius=0.1, barrier=SafetyFilter(range=range_m))
    c = _both(formation, settings, start, 5)
    assert c.filtered is not None
    assert np.any(c.filtered[0] != Status.NOMINAL)

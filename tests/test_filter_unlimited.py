"""The safety filter of a robot without speed and turn-rate limits: its box is its own, the
law's command within twice the sum of the corrections its constraints ask one by one
(docs/safety.md). Without it the QP's only feasible commands may lie far out: a robot pinched
between two others turned at hundreds of rad/s, and a crowd's rollout diverged."""

import functools
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from formation.control.engine.filter_kernels import trig_of
from formation.control.engine.kernels import KernelSet
from formation.control.laws.barrier import (
    FILTER_PARAMS,
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    Neighbour,
    Status,
)
from formation.control.laws.slots import NO_LIMIT, OBSTACLE, SHARED, Shared
from formation.scenarios import loads_scenario, run

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "docs"))
from make_figures import _crowd

RADIUS, PROJECTION, MARGIN, GAIN = 0.05, 0.05, 0.05, 4.0
REACH = 2 * (RADIUS + PROJECTION) + MARGIN
"""m: castor points closer than this overlap the barrier."""


def _shared(**limits: float) -> np.ndarray:
    shared = np.zeros(SHARED)
    for limit in (Shared.V_MAX, Shared.W_MAX, Shared.A_MAX, Shared.ALPHA_MAX):
        shared[limit] = NO_LIMIT
    shared[Shared.V_MIN], shared[Shared.RADIUS] = -NO_LIMIT, RADIUS
    for name, value in limits.items():
        shared[Shared[name.upper()]] = value
    return shared


def _params() -> np.ndarray:
    params = np.zeros(FILTER_PARAMS)
    params[FilterParam.ENABLED], params[FilterParam.MARGIN] = 1.0, MARGIN
    params[FilterParam.GAIN], params[FilterParam.PROJECTION] = GAIN, PROJECTION
    params[FilterParam.RANGE], params[FilterParam.TURN] = NO_LIMIT, 0.3
    return params


def _pinched(tilt: float, inside: float) -> np.ndarray:
    """Neighbour rows: two robots at rest, one ahead of a robot at the origin heading +x and
    one behind it, their castor points ``inside`` m within the barrier's reach of its castor
    point, off its line by ``tilt`` rad (both to its left)."""
    rows = np.zeros((NEIGHBOURS, NEIGHBOUR))
    p = np.array([PROJECTION, 0.0])
    for k, side in enumerate((1.0, -1.0)):
        q = p + (REACH - inside) * np.array([side * math.cos(tilt), math.sin(tilt)])
        rows[k, Neighbour.X], rows[k, Neighbour.Y] = q[0] - PROJECTION, q[1]
        rows[k, Neighbour.USED] = 1.0
    return rows.ravel()


@functools.cache
def _kernel() -> KernelSet:
    return KernelSet()


def _filter(rows: np.ndarray, nominal: list[float], shared: np.ndarray) -> tuple[list[float], int]:
    none = np.zeros(OBSTACLE * OBSTACLES)
    command, status = _kernel().filter(
        [0.0, 0.0, 0.0],
        nominal,
        nominal,
        0.01,
        rows,
        none,
        none,
        np.zeros(OBSTACLES),
        0.01,
        shared,
        _params(),
        *trig_of([0.0, 0.0, 0.0], rows),
    )
    return np.asarray(command).ravel().tolist(), int(np.asarray(status).item())


@pytest.mark.parametrize("tilt", [0.05, 0.005, 5e-5])
def test_a_robot_pinched_between_two_is_not_spun(tilt):
    """Pressed 1 cm into the barrier from ahead and behind, the two slightly off its line: the
    only commands that meet both move its point sideways at ``γ h / sin(tilt)``, a turn rate
    of 16 rad/s at a tilt of 0.05 rad, 160 at 0.005 and 16,000 at 5e-5, which the QP took
    (and a crowd's rollout diverged on). Its own box holds no such command: it brakes."""
    command, status = _filter(_pinched(tilt, 0.01), [0.3, 0.0], _shared())
    assert status == Status.BRAKING
    assert command == [0.0, 0.0]


def test_with_limits_the_pinched_robot_keeps_its_limits_box():
    """Where the limits bound the box the filter's own bound does not act: the pinched robot
    takes its command of greatest least slack within its limits, at a turn-rate limit."""
    shared = _shared(v_max=1.5, v_min=-0.5, w_max=3.0)
    command, status = _filter(_pinched(0.005, 0.01), [0.3, 0.0], shared)
    assert status == Status.BRAKING
    assert abs(command[1]) == 3.0


def test_where_one_constraint_is_missed_its_own_box_does_not_act():
    """One neighbour inside the barrier, at any bearing and overlap, the law's command any:
    the QP's command (the nominal projected onto the one constraint) lies within the box, and
    the filter changes the command to it as before."""
    rng = np.random.default_rng(5)
    changed = 0
    for _ in range(40):
        rows = np.zeros((NEIGHBOURS, NEIGHBOUR))
        bearing, inside = rng.uniform(-math.pi, math.pi), rng.uniform(-0.02, 0.05)
        q = np.array([PROJECTION, 0.0]) + (REACH - inside) * np.array(
            [math.cos(bearing), math.sin(bearing)]
        )
        rows[0, Neighbour.X], rows[0, Neighbour.Y] = q[0] - PROJECTION, q[1]
        rows[0, Neighbour.V], rows[0, Neighbour.USED] = rng.uniform(-0.5, 0.5), 1.0
        nominal = [rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0)]
        _, status = _filter(rows.ravel(), nominal, _shared())
        assert status != Status.BRAKING
        changed += status == Status.CHANGED
    assert changed > 10


def _file(tilt: float) -> str:
    """A scenario: three robots in a file heading +x, each castor point 1 cm inside the
    barrier's reach of the next one's, the outer two ``tilt`` rad off the middle one's line,
    each follower driving at its leader (``l`` below the reach)."""
    c, s = (REACH - 0.01) * math.cos(tilt), (REACH - 0.01) * math.sin(tilt)
    robots = [
        f'[leader]\nname = "R0"\nstart = [{c!r}, {s!r}, 0.0]\nv = 0.0\nw = 0.0',
        '[[followers]]\nname = "R1"\nlaw = "l-psi"\nleader = "R0"\nl = 0.15\npsi = 3.14159\n'
        "start = [0.0, 0.0, 0.0]",
        '[[followers]]\nname = "R2"\nlaw = "l-psi"\nleader = "R1"\nl = 0.15\npsi = 3.14159\n'
        f"start = [{-c!r}, {s!r}, 0.0]",
    ]
    head = f'name = "file"\nduration = 0.5\ndt = 0.01\n[robot]\nd = 0.1\nradius = {RADIUS}\n'
    return head + "\n".join(robots) + "\n"


@pytest.mark.parametrize("tilt", [0.005, 5e-5])
def test_a_pinched_file_without_limits_is_not_spun(tilt):
    """The middle robot of a file pressed together, without limits: its QP's only commands
    turned it at up to 417 rad/s at a tilt of 0.005 rad, and at 5e-5 the rollout diverged at
    its first sample (|ω| above 10,000 rad/s). Within its own box no robot turns faster than
    1 rad/s."""
    trajectory = run(loads_scenario(_file(tilt))).trajectory
    assert trajectory.diverged is None
    assert len(trajectory.t) == 51
    assert np.max(np.abs(trajectory.control[..., 1])) < 1.0


def test_the_figures_crowd_without_limits_runs():
    """docs/make_figures.py's crowd of 101 without its robots' limits: the filter's commands
    grew to hundreds of rad/s and the rollout diverged at 1.01 s. Within its own box it runs
    its 2 s, no robot faster than 5 m/s or 50 rad/s."""
    trajectory = run(loads_scenario(_crowd(101, limits=False, duration=2.0))).trajectory
    assert trajectory.diverged is None
    assert len(trajectory.t) == 201
    assert np.max(np.abs(trajectory.control[..., 0])) < 5.0
    assert np.max(np.abs(trajectory.control[..., 1])) < 50.0

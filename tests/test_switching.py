"""Obstacle switching beyond discs and castors: walls known to the followers, the robot's body
measured, and the ramp after a switch back."""

import numpy as np

from formation.control import Follower, Formation, LoopSettings, LPsiLaw, SegmentMotion, Simulator
from formation.control.analysis.collision import check_collisions
from formation.control.analysis.shape import shape_errors
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.safety import Safety
from formation.control.laws.switching import Switching
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Wall

MOTION = SegmentMotion.constant(0.5, 0.0, 24.0)
# A wall beside the lead robot's straight path, into which the wing follower's place falls.
WALL = Wall((6.0, 0.75), (2.0, 0.3))


def _wing(d: float) -> tuple[Formation, np.ndarray]:
    formation = Formation("L", (Follower("W", LPsiLaw("L", 1.0, 2.5)),), d, v_max=1.5, w_max=3.0)
    return formation, np.array([[0.0, 0.0, 0.0], [-0.8 - d, 0.6, 0.0]])


def _run(formation, start, switching, radius):
    # Switching alone: the safety filter (off) would keep the robots off the wall itself.
    off = SafetyFilter(enabled=False)
    settings = LoopSettings((WALL,), switching, Safety(), radius=radius, barrier=off)
    trajectory = Simulator(formation, settings).run(MOTION, start, 0.01, 2400)
    return trajectory, check_collisions(trajectory, radius=radius, walls=(WALL,))


def test_a_follower_goes_round_a_wall_and_back_to_its_place():
    formation, start = _wing(0.2)
    _, hit = _run(formation, start, None, 0.15)
    assert hit.contacts  # not knowing the wall, the follower drives into it
    trajectory, report = _run(formation, start, Switching(0.3), 0.15)
    assert not report.contacts and report.clearance.robot_obstacle > 0.2
    mode, used = trajectory.mode[:, 1], trajectory.obstacle[:, 1]
    assert set(used[mode == Mode.L_OBSTACLE]) == {0}  # the wall is the followers' obstacle 0
    assert mode[-1] == Mode.L_PSI
    assert np.abs(shape_errors(formation, trajectory)[-1]).max() < 1e-6


def test_switching_by_the_body_keeps_a_wide_robot_off_the_wall():
    # The body (radius 0.3 m) reaches past the castor (0.1 m ahead of the axle): the castor
    # rule lets the body touch, measuring and holding the body's clearance does not.
    formation, start = _wing(0.1)
    castor_only = Switching(0.15, hysteresis=0.1)
    body = Switching(0.15, hysteresis=0.1, body=True)
    _, touched = _run(formation, start, castor_only, 0.3)
    assert touched.contacts and touched.clearance.robot_obstacle < -0.1
    _, clear = _run(formation, start, body, 0.3)
    assert not clear.contacts and clear.clearance.robot_obstacle > 0.05


def test_the_shape_ramps_after_a_switch_back():
    """Back in l–ψ, the shape ramps from where the obstacle law left the follower instead of
    jumping to its place: the commands change by far less from step to step."""
    formation, start = _wing(0.2)
    jumps = []
    for rule in (Switching(0.3), Switching(0.3, ramp_rate=1e3, ramp_min=1e-3)):
        trajectory, report = _run(formation, start, rule, 0.15)
        assert not report.contacts
        mode = trajectory.mode[:, 1]
        back = int(np.flatnonzero((mode[1:] == Mode.L_PSI) & (mode[:-1] == Mode.L_OBSTACLE))[0])
        change = np.abs(np.diff(trajectory.control[:, 1], axis=0))[back : back + 100]
        jumps.append(change.max(axis=0))
    ramped, jumped = jumps
    assert (ramped < 0.5 * jumped).all()

"""The safety filter with obstacle switching: followers that switch to the obstacle law on the
same leader and disc never merge, and the filter does not keep a follower from switching."""

import numpy as np

from formation.control.model.modes import Mode
from formation.scenarios import RunResult, loads_scenario, run

# Two l–ψ followers behind a leader driving straight; a disc comes down on them from the left
# at about the formation's speed: both followers are on the same side of the line from the
# leader to the disc, so the obstacle law on (leader, disc) steers both to the same place.
CLOSING = """
name = "closing"
duration = 14.0
dt = 0.01
[robot]
d = 0.2
radius = 0.15
v_max = 1.0
w_max = 2.0
rate = 50.0
a_max = 2.0
alpha_max = 8.0
[leader]
name = "R1"
start = [0.0, 0.0, 0.0]
v = 0.4
w = 0.0
[[obstacles]]
center = [-0.9, 2.5]
radius = 0.5
velocity = [0.4, -0.3]
[switching]
distance = 0.3
hysteresis = 0.2
[[followers]]
name = "R2"
law = "l-psi"
leader = "R1"
l = 1.0
psi = 2.6
start = [-0.86, 0.52, 0.0]
[[followers]]
name = "R3"
law = "l-psi"
leader = "R1"
l = 1.0
psi = -2.6
start = [-0.86, -0.52, 0.0]
"""
OFF = "\n[safety_filter]\nenabled = false\n"


def _on_the_same_disc(result: RunResult) -> tuple[int, float]:
    """The samples at which R2 and R3 both run the obstacle law on the same obstacle, and the
    least gap between their bodies then (m)."""
    trajectory = result.trajectory
    mode, used = trajectory.mode, trajectory.obstacle
    both = (mode[:, 1] == Mode.L_OBSTACLE) & (mode[:, 2] == Mode.L_OBSTACLE)
    both &= used[:, 1] == used[:, 2]
    centres = trajectory.pose[:, 1, :2] - trajectory.pose[:, 2, :2]
    gap = np.hypot(centres[:, 0], centres[:, 1]) - 2 * result.scenario.robot.radius
    return int(both.sum()), float(gap[both].min()) if both.any() else np.inf


def test_followers_switched_on_the_same_leader_and_disc_never_merge():
    """The laws alone: both followers switch to l–l on (R1, the disc), drive to the same place
    and overlap by 0.30 m (the issue's crossing_walk seed 40, −0.30 m). With the filter they
    still both switch, and stay apart by more than its margin; nobody touches anything."""
    alone = run(loads_scenario(CLOSING + OFF, "closing.toml"))
    samples, gap = _on_the_same_disc(alone)
    assert samples > 300 and gap < -0.25
    assert {frozenset((c.a, c.b)) for c in alone.summary.contacts} == {frozenset(("R2", "R3"))}
    filtered = run(loads_scenario(CLOSING, "closing.toml"))
    samples, gap = _on_the_same_disc(filtered)
    assert samples > 100 and gap > filtered.scenario.safety_filter.margin
    assert filtered.summary.collisions == 0
    assert filtered.summary.min_clearance.robot_robot > filtered.scenario.safety_filter.margin

"""The safety filter with obstacle switching: followers that switch to the obstacle law on the
same leader and disc never merge, and the filter does not keep a follower from switching."""

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from formation.control import Follower, Formation, LoopSettings, LPsiLaw, SegmentMotion, Simulator
from formation.control.analysis.collision import check_collisions
from formation.control.engine.trajectory import Trajectory
from formation.control.events.phases import PhasedRun, World, simulate_phases
from formation.control.laws.barrier import SafetyFilter, held_off
from formation.control.laws.safety import Safety
from formation.control.laws.switching import Switching
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Disc
from formation.scenarios import RunResult, builtin_names, load_scenario, loads_scenario, run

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


# A follower behind a disc, its place beyond it (clear of it by more than any entry distance):
# only its castor's clearance can make it switch, and the filter holds that off.
BEHIND = Formation(
    "L", (Follower("F", LPsiLaw("L", 1.0, math.pi)),), 0.2, v_max=1.0, w_max=2.0, a_max=2.0,
    alpha_max=8.0,
)  # fmt: skip
BEHIND_START = np.array([[2.0, 0.0, 0.0], [-1.5, 0.01, 0.0]])
IN_THE_WAY = Disc((0.3, 0.0), 0.2)


def _behind(distance: float) -> Trajectory:
    settings = LoopSettings((IN_THE_WAY,), Switching(distance), Safety(), radius=0.15, rate=50.0)
    motion = SegmentMotion(((12.0, 0.2, 0.0),))
    return Simulator(BEHIND, settings).run(motion, BEHIND_START, 0.01, 1200)


def test_a_follower_the_filter_holds_off_switches_where_the_entry_distance_exceeds_the_hold():
    """The filter holds F's point 0.25 m (radius + projection + margin) off the disc, its
    castor up to that: entered at 0.3 m, F switches and goes round, touching nothing; at
    0.15 m (above the head-on hold, 0.1 m) it switches, switches back beside the disc and
    stands there; at 0.08 m it never switches and stands behind the disc for the whole run."""
    hold = held_off(SafetyFilter(), radius=0.15, d=0.2, body=False)
    assert hold == pytest.approx(0.25)
    for distance, passes in ((0.3, True), (0.15, False), (0.08, False)):
        trajectory = _behind(distance)
        switched = (trajectory.mode[:, 1] == Mode.L_OBSTACLE).any()
        assert switched == (distance > 0.1), distance
        beyond = trajectory.pose[-1, 1, 0] > IN_THE_WAY.center[0] + 1.0
        assert beyond == passes == (distance > hold), distance
        report = check_collisions(trajectory, 0.15, (IN_THE_WAY,))
        assert not report.contacts


def test_every_builtin_switches_before_its_filter_can_hold_a_follower_off():
    for name in builtin_names():
        scenario = load_scenario(name)
        settings = scenario.loop_settings
        if settings.switching is None or not settings.barrier.enabled:
            continue
        hold = held_off(
            settings.barrier, radius=settings.radius, d=scenario.formation.d,
            body=settings.switching.body,
        )  # fmt: skip
        assert settings.switching.distance > hold, (name, hold)


@dataclass(frozen=True)
class _Cut:
    """An event that changes nothing: it only ends a phase at ``step``."""

    step: int

    def apply(self, world: World) -> tuple[()]:
        return ()


@pytest.mark.parametrize("backend", ["c", "casadi"])
@pytest.mark.parametrize("rate", [50.0, None])
def test_a_cut_while_the_filter_acts_on_a_moving_disc_changes_nothing(backend, rate):
    """Cut at 4 s and 7.54 s, where the filters change commands for the closing disc: the run
    is as it was, bit for bit (a phase measured the disc's velocity afresh, as standing at
    its first step, and moved the run by 0.42 m)."""
    scenario = loads_scenario(CLOSING, "closing.toml")
    settings = replace(scenario.loop_settings, rate=rate)
    start = np.array(scenario.initial_poses())

    def rolled(events: tuple[_Cut, ...]) -> PhasedRun:
        return simulate_phases(
            scenario.formation, scenario.motion, start, scenario.dt, 1000, events,
            radius=scenario.robot.radius, settings=settings, backend=backend,
        )  # fmt: skip

    whole = rolled(()).trajectory
    cut = rolled((_Cut(400), _Cut(754)))
    assert len(cut.phases) == 3 and cut.backend == backend
    assert whole.filtered is not None and (whole.filtered[[400, 754]] != 0).any(axis=1).all()
    for name in ("pose", "control", "mode", "obstacle", "filtered"):
        np.testing.assert_array_equal(getattr(whole, name), getattr(cut.trajectory, name))

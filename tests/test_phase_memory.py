"""A follower's memory survives the phases of a rollout (control/events/memory.py): a cut that
changes nothing leaves the run bit for bit as it was, on the C engine and on the VM, and a
fault or a transition leaves the switching hysteresis, the stop timer and the trail frame of
the followers it does not touch where they were; a follower it does change keeps its command
and what else still means something."""

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest

from formation.control import (
    Disc,
    Follower,
    Formation,
    LLaw,
    LPsiLaw,
    SegmentMotion,
    Simulator,
    TrailLaw,
)
from formation.control.engine.layout import formation_data
from formation.control.engine.settings import LoopSettings
from formation.control.events.faults import Fault, StoppedMotion, fault_events
from formation.control.events.memory import Memory, carried
from formation.control.events.phases import Event, PhasedRun, World, simulate_phases
from formation.control.events.transitions import Transition, transition_events
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.follower import Config, Kind
from formation.control.laws.safety import Safety
from formation.control.laws.slots import DECISIONS, NO_RAMP, Decision
from formation.control.laws.switching import Switching
from formation.control.model.leader import LeaderMotion
from formation.control.model.modes import Mode
from formation.control.model.unicycle import castor_np

DT = 0.01


@dataclass(frozen=True)
class Cut:
    """An event that changes nothing: it only ends a phase at ``step``."""

    step: int

    def apply(self, world: World) -> tuple[Event, ...]:
        return ()


# F passes a disc (switching), T trails L round a bend, B runs l–l on F and T (guarded), G is
# the follower the faults and transitions act on; every command is acceleration-limited.
TEAM = Formation(
    "L",
    (
        Follower("F", LPsiLaw("L", 1.0, 2.2)),
        Follower("T", TrailLaw("L", 0.6, math.pi)),
        Follower("B", LLaw(("F", "T"), (1.0, 1.1))),
        Follower("G", LPsiLaw("L", 1.0, -2.2)),
    ),
    0.25,
    v_max=1.5,
    w_max=3.0,
    a_max=2.0,
    alpha_max=8.0,
)
START = [[0, 0, 0], [-0.85, 0.8, 0.0], [-0.85, 0.0, 0.0], [-1.9, 0.6, 0.0], [-0.85, -0.8, 0.0]]
BEND = SegmentMotion(((4.0, 0.5, 0.0), (3.0, 0.5, 0.35), (3.0, 0.5, 0.0)))
DISC = Disc((3.0, 1.05), 0.2)
MOVING = Disc((6.5, 4.0), 0.2, (0.0, -0.4))
# The safety filter on (its memory, the lead robot's last command, is carried across a cut too):
# the lead robot's plan passes DISC inside the filter's margin, so its filter stops it there
# from 6.67 s on, and every cut after that falls where the filter is changing its command.
SETTINGS = LoopSettings((DISC, MOVING), Switching(0.3, 0.2), Safety(), radius=0.1)
LAWS_ONLY = replace(SETTINGS, barrier=SafetyFilter(enabled=False))
"""The laws alone: where the lead robot's filter would stop it short of DISC, F would never
switch."""


def _phased(
    events, *, motion: LeaderMotion = BEND, settings=SETTINGS, backend="c", steps=1000
) -> PhasedRun:
    return simulate_phases(
        TEAM, motion, np.array(START, float), DT, steps, events, radius=0.1,
        settings=settings, backend=backend,
    )  # fmt: skip


def _same(a, b, robots=slice(None)):
    """Whether two trajectories are equal bit for bit (NaN where NaN) for ``robots``."""
    for name in ("pose", "control", "sin_gap", "mode", "obstacle"):
        np.testing.assert_array_equal(
            getattr(a, name)[:, robots], getattr(b, name)[:, robots], err_msg=name
        )


@pytest.mark.parametrize("backend", ["c", "casadi"])
@pytest.mark.parametrize(
    "settings",
    [
        SETTINGS,
        LoopSettings(SETTINGS.obstacles, Switching(0.3, 0.2), Safety(), radius=0.1, rate=20),
    ],
)
def test_a_cut_that_changes_nothing_leaves_the_run_as_it_was(backend, settings):
    """With the safety filter on (it restarted its memory of the lead robot's command at each
    cut: the run moved by 0.30 m, 0.11 m at 20 Hz)."""
    motion = StoppedMotion(BEND, 8.75)
    whole = _phased((), motion=motion, settings=settings, backend=backend).trajectory
    steps = [*range(100, 1000, 100), 950]
    cut = _phased([Cut(k) for k in steps], motion=motion, settings=settings, backend=backend)
    assert len(cut.phases) == 11 and cut.backend == backend
    # The memories in use at the cuts: T's frame at every one, F's and T's switching or stop
    # timer at 900, B's stop timer before the end, and a filter changing a command at some.
    mode = {n: whole.mode[:, TEAM.names.index(n)] for n in "FTB"}
    assert {mode["F"][900], mode["T"][900]} <= {Mode.L_OBSTACLE, Mode.HOLD}
    assert (mode["F"] == Mode.HOLD).any() and (mode["B"] == Mode.HOLD).any()
    assert whole.filtered is not None and (whole.filtered[steps] != 0).any()
    _same(whole, cut.trajectory)
    assert cut.trajectory.filtered is not None
    np.testing.assert_array_equal(whole.filtered, cut.trajectory.filtered)


@dataclass(frozen=True)
class _From:
    """``motion`` from step ``start`` on."""

    motion: LeaderMotion
    start: int

    def stage_controls(self, dt: float, steps: int) -> np.ndarray:
        return np.asarray(self.motion.stage_controls(dt, self.start + steps))[self.start :]


@pytest.mark.parametrize("rate", [None, 20.0])
@pytest.mark.parametrize("backend", ["c", "casadi"])
def test_a_rollout_continued_from_the_decisions_it_gave_back_is_the_whole(backend, rate):
    settings = LoopSettings((DISC,), Switching(0.3, 0.2), Safety(), rate=rate)
    simulator = Simulator(TEAM, settings, backend=backend)
    whole = simulator.run(BEND, START, DT, 900)
    first = simulator.run(BEND, START, DT, 850)
    assert first.decisions is not None and first.decisions.shape == (4, DECISIONS)
    rest = simulator.run(_From(BEND, 850), first.pose[-1], DT, 50, decisions=first.decisions)
    np.testing.assert_array_equal(whole.pose[850:], rest.pose)
    np.testing.assert_array_equal(whole.control[850:], rest.control)
    np.testing.assert_array_equal(whole.decisions, rest.decisions)
    with pytest.raises(ValueError, match=r"decisions must be \(4, 48\), not \(3, 48\)"):
        simulator.run(BEND, START, DT, 10, decisions=first.decisions[:3])


def test_the_backends_agree_across_cuts():
    cuts = [Cut(k) for k in (250, 600)]
    on_c = _phased(cuts, backend="c", steps=700).trajectory
    _same(on_c, _phased(cuts, backend="casadi", steps=700).trajectory)


def _switched_band() -> int:
    """A step where F holds the obstacle law only by the hysteresis: its measure is past the
    entry distance and within the exit one (the laws alone)."""
    whole = _phased((), settings=LAWS_ONLY).trajectory
    f = TEAM.names.index("F")
    switched = np.flatnonzero(whole.mode[:, f] == Mode.L_OBSTACLE)
    assert switched.size > 50
    leave = int(switched[-1]) + 1
    k = leave - 10
    me = castor_np(whole.pose[k, f], TEAM.d)
    lead = whole.pose[k, 0]
    place = lead[:2] + 1.0 * np.array([math.cos(lead[2] + 2.2), math.sin(lead[2] + 2.2)])
    measure = min(float(np.hypot(*(p - DISC.center))) - DISC.radius for p in (me, place))
    assert 0.3 < measure <= 0.5
    return k


def _transition_at(k: int, steps: int = 1000, settings: LoopSettings = SETTINGS) -> PhasedRun:
    target = Follower("G", LPsiLaw("L", 1.2, -2.0))
    transition = Transition((target,), over=1.0, at=k * DT)
    path = np.array(_phased((), settings=settings).trajectory.pose[:, 0])
    starts = transition_events([transition], path, DT, None)
    assert [s.step for s in starts] == [k]
    return _phased(starts, steps=steps, settings=settings)


def test_the_hysteresis_survives_a_transition():
    """F is switched, held only by the hysteresis, when G's transition cuts the run: it stays
    on the obstacle law, and runs as it would have without the cut (it started afresh in its
    own law, 0.3 < clearance ≤ 0.5 being no reason to switch)."""
    k = _switched_band()
    whole, moved = _phased((), settings=LAWS_ONLY).trajectory, _transition_at(k, settings=LAWS_ONLY)
    assert [c.robot for c in moved.changes] == ["G"] and moved.phases[1].start == k
    f = TEAM.names.index("F")
    assert moved.trajectory.mode[k - 1, f] == moved.trajectory.mode[k, f] == Mode.L_OBSTACLE
    _same(whole, moved.trajectory, slice(0, 4))


def test_the_trail_frame_survives_a_transition():
    """Mid-bend, T's frame lags its leader's heading; G's transition cuts the run there and T
    runs on in the same frame, bit for bit (it restarted at the leader's heading)."""
    k = 550
    whole, moved = _phased(()).trajectory, _transition_at(k)
    t = TEAM.names.index("T")
    assert abs(whole.pose[k, 0, 2] - whole.pose[k, t, 2]) > 0.05  # the frame lags
    _same(whole, moved.trajectory, slice(0, 4))


def test_the_stop_timer_survives_a_fault():
    """The lead robot stops at 3 s (its filter brakes it within a_max: slow from 3.23 s);
    G is removed a quarter into the dwell. The others hold
    when the dwell after the stop ends, not a dwell after the removal."""
    settings = LoopSettings(safety=Safety(dwell=0.5))
    halt = Fault("L", 3.0, "stop")
    stopped, _ = fault_events(TEAM, [halt], BEND, DT)
    motion, removal = fault_events(TEAM, [halt, Fault("G", 3.36, "remove")], BEND, DT)
    whole = _phased((), motion=stopped, settings=settings, steps=500).trajectory
    faulted = _phased(removal, motion=motion, settings=settings, steps=500)
    assert faulted.phases[1].start == 336
    slow = 300 + int(np.flatnonzero(whole.control[300:, 0, 0] < Safety().stop_speed)[0])
    assert slow == 323
    for name in ("F", "T"):  # the lead robot's followers: they time its speed
        held = np.flatnonzero(faulted.trajectory.mode[:, TEAM.names.index(name)] == Mode.HOLD)
        # Slow from step `slow` on, its timer reaches the dwell at the 50th decision (it
        # restarted at the removal, and held a dwell after it).
        assert held.size and held[0] == slow + round(0.5 / DT) - 1
    _same(whole, faulted.trajectory, slice(0, 4))


def _memory(law, config: Config, **slots: float) -> Memory:
    row = np.zeros(DECISIONS)
    for name, value in slots.items():
        row[Decision[name]] = value
    return Memory(law, config, row, (DISC,))


def test_a_changed_follower_keeps_its_command_and_what_else_still_means_something():
    """G, given a new leader, keeps its command and its switching mode (the same obstacle,
    renumbered), holds the distance it has to its new leader, and starts its stop timer and
    ramp afresh; T, its trail law unchanged, keeps its frame; a trail follower given a new
    leader does not."""
    moved = Formation(
        "L",
        (
            Follower("F", LPsiLaw("L", 1.0, 2.2)),
            Follower("T", TrailLaw("L", 0.6, math.pi)),
            Follower("G", LPsiLaw("F", 1.0, -2.2)),
            Follower("U", TrailLaw("F", 0.6, math.pi)),
        ),
        0.25,
    )
    settings = LoopSettings((MOVING, DISC), Switching(0.3, 0.2), Safety())
    data = formation_data(moved, settings)
    switching = Config(Kind.L_PSI, switch=True, stop=True)
    trail = Config(Kind.TRAIL, switch=True, stop=True)
    frame = dict(FRAME=0.3, FRAME_SET=1.0, LINKS=0.25)
    memory = {
        "G": _memory(
            LPsiLaw("L", 1.0, -2.2), switching, MODE=1, HELD=0.9, SINCE=2.0, OFFSET_A=0.1,
            STOP=1, TIMER=0.7, APPLIED_V=0.4, APPLIED_W=-0.2,
        ),
        "T": _memory(TrailLaw("L", 0.6, math.pi), trail, APPLIED_V=0.5, **frame),
        "U": _memory(TrailLaw("L", 0.6, math.pi), trail, APPLIED_V=0.5, **frame),
    }  # fmt: skip
    poses = np.array([[0, 0, 0], [-0.85, 0.8, 0], [-0.85, 0, 0], [-1.5, 0.2, 0], [-2, 1, 0]])
    got = carried(moved, data, settings.obstacles, memory, {"G", "U"}, poses)
    g, t, u = 2, 1, 3
    assert got[g, Decision.APPLIED_V] == 0.4 and got[g, Decision.APPLIED_W] == -0.2
    assert got[g, Decision.MODE] == 2  # DISC, now the second obstacle
    to_f = np.hypot(*(castor_np(poses[3], 0.25) - poses[1, :2]))
    assert got[g, Decision.HELD] == pytest.approx(to_f)
    assert got[g, Decision.STOP] == got[g, Decision.TIMER] == 0.0
    assert got[g, Decision.SINCE] == NO_RAMP and got[g, Decision.OFFSET_A] == 0.0
    assert got[t, Decision.FRAME_SET] == 1.0 and got[t, Decision.LINKS] == 0.25
    assert got[u, Decision.FRAME_SET] == 0.0 and got[u, Decision.APPLIED_V] == 0.5
    np.testing.assert_array_equal(got[0], data.decisions[0])  # F: nothing remembered


def test_the_memory_shrinks_and_grows_with_the_configurations_at_a_transition():
    """T leaves the trail law for l–ψ while F is held on the obstacle law only by the
    hysteresis: no follower trails after, and each is given 11 slots, not 48. F's memory,
    re-laid into them, keeps it switched: it runs bit for bit as without the cut (afresh it
    would leave the obstacle law); back to the trail law, 48 slots again."""
    k = _switched_band()
    path = np.array(_phased((), settings=LAWS_ONLY).trajectory.pose[:, 0])
    moves = [Transition((Follower("T", LPsiLaw("L", 0.6, math.pi)),), over=1.0, at=k * DT)]
    moves.append(
        Transition((Follower("T", TrailLaw("L", 0.6, math.pi)),), over=1.0, at=0.1 + k * DT)
    )
    starts = transition_events(moves, path, DT, None)
    f = TEAM.names.index("F")
    for backend in ("c", "casadi"):
        moved = _phased(starts, backend=backend, settings=LAWS_ONLY)
        sizes = [formation_data(p.formation, LAWS_ONLY).memory for p in moved.phases]
        assert sizes[0] == DECISIONS and 11 in sizes and sizes[-1] == DECISIONS
        assert moved.phases[1].start == k and moved.trajectory.mode[k, f] == Mode.L_OBSTACLE
        whole = _phased((), backend=backend, settings=LAWS_ONLY).trajectory
        _same(whole, moved.trajectory, slice(0, 2))


def test_a_follower_keeps_the_blocks_both_its_configurations_have():
    """Out of 48 slots (trail) into 11 (l–ψ switching) and back: the command and switching
    memory are carried by slot, the trail frame neither way."""
    lpsi = Formation("L", (Follower("T", LPsiLaw("L", 0.6, math.pi)),), 0.25)
    trail = Formation("L", (Follower("T", TrailLaw("L", 0.6, math.pi)),), 0.25)
    settings = LoopSettings((DISC,), Switching(0.3, 0.2))
    config = {f: formation_data(f, settings).configs[0] for f in (lpsi, trail)}
    poses = np.array([[0, 0, 0], [-0.85, 0.8, 0]])
    was = _memory(TrailLaw("L", 0.6, math.pi), config[trail], MODE=1, HELD=0.7, APPLIED_V=0.4)
    was.decisions[Decision.FRAME_SET] = 1.0
    got = carried(lpsi, formation_data(lpsi, settings), (DISC,), {"T": was}, {"T"}, poses)
    assert got.shape == (1, 11)
    assert got[0, Decision.APPLIED_V] == 0.4 and got[0, Decision.MODE] == 1
    small = Memory(lpsi.followers[0].law, config[lpsi], got[0], (DISC,))
    again = carried(trail, formation_data(trail, settings), (DISC,), {"T": small}, {"T"}, poses)
    assert again.shape == (1, DECISIONS) and again[0, Decision.FRAME_SET] == 0.0
    assert again[0, Decision.APPLIED_V] == 0.4 and again[0, Decision.MODE] == 1

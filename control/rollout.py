"""One entry for rolling a formation out: its faults, transitions and shape changes turned into
events and schedules, the rollout (in phases where the graph changes, else in one), and every
follower's shape error computed in one place, for the laws in force at each sample."""

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.analysis.shape import shape_errors
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Backend, Simulator
from formation.control.engine.trajectory import Trajectory
from formation.control.events.faults import Fault, fault_events
from formation.control.events.pacing import pace_shape_changes
from formation.control.events.phases import Event, LawChange, Phase, simulate_phases
from formation.control.events.shape_change import ShapeChange, desired_schedule
from formation.control.events.transitions import Transition, leader_path, transition_events
from formation.control.model.formation import Formation
from formation.control.model.leader import DrivenMotion, LeaderMotion

Progress = Callable[[str], None]


@dataclass(frozen=True)
class Events:
    """What happens during a rollout: robots' ``faults``, graph ``transitions`` (followers
    sense a new leader within ``sensing_range`` m; None: anywhere) and shape ``changes``."""

    faults: Sequence[Fault] = ()
    transitions: Sequence[Transition] = ()
    changes: Sequence[ShapeChange] = ()
    sensing_range: float | None = None


@dataclass(frozen=True)
class Body:
    """The robots' ``radius`` (m; a removed robot is a disc of it) and the lead robot's
    acceleration limits ``a_max`` (m/s²) and ``alpha_max`` (rad/s²) (None: none)."""

    radius: float = 0.0
    a_max: float | None = None
    alpha_max: float | None = None


@dataclass(frozen=True)
class Lengthened:
    """A change asked to take ``asked`` s that takes ``took`` s, so that no robot's place moves
    faster than the pacing allows (``what`` names it)."""

    what: str
    took: float
    asked: float


@dataclass(frozen=True)
class RolloutResult:
    """A formation's rollout: the ``trajectory`` of every robot, each follower's
    ``shape_error`` ``(T, F, 2)`` under the law in force (NaN once removed), the ``phases``
    (one unless the graph changed) and ``changes`` of law, the changes ``lengthened``, the
    ``backend`` that ran it, its wall time without compiling and the compile time (s), and
    why the compiled engine was not used (``fallback``, None if it was)."""

    trajectory: Trajectory
    shape_error: NDArray[np.float64]
    phases: tuple[Phase, ...]
    changes: tuple[LawChange, ...]
    lengthened: tuple[Lengthened, ...]
    backend: str
    wall_time_s: float
    compile_time_s: float
    fallback: str | None = None

    @property
    def final_shape_error(self) -> float:
        """The largest error at the end of the followers still in the formation."""
        return largest_error(self.shape_error[-1])


def largest_error(errors: NDArray[np.float64]) -> float:
    """The largest magnitude of shape ``errors`` of one sample, ignoring removed followers'
    (NaN); 0 where none is left."""
    last = np.abs(errors)
    return float(np.nanmax(last)) if np.isfinite(last).any() else 0.0


def rollout(
    formation: Formation,
    motion: LeaderMotion,
    initial: ArrayLike,
    dt: float,
    steps: int,
    *,
    settings: LoopSettings = LoopSettings(),
    events: Events = Events(),
    body: Body = Body(),
    backend: Backend = "auto",
    progress: Progress | None = None,
) -> RolloutResult:
    """Roll ``formation`` out ``steps`` steps of ``dt`` from ``initial`` poses (R, 3) among
    ``settings``, its lead robot driving ``motion`` as a robot does (at the settings' rate,
    within the ``body``'s acceleration limits: :class:`DrivenMotion`, a stop fault braking
    too), through ``events`` (each shape change or transition step lengthened where it would
    be undrivable); ``progress`` hears what it does. Raises TransitionError for a transition
    that cannot be ordered."""
    report = progress or (lambda _: None)
    faults, transitions, changes = events.faults, events.transitions, events.changes
    radius, a_max, alpha_max = body.radius, body.a_max, body.alpha_max
    start = np.asarray(initial, dtype=float)
    phased = bool(faults or transitions)
    queued: list[Event] = []
    if faults:
        motion, removals = fault_events(formation, faults, motion, dt)
        queued += removals
    motion = DrivenMotion(motion, rate=settings.rate, a_max=a_max, alpha_max=alpha_max)
    path = leader_path(motion, start[0], dt, steps) if (changes or transitions) else None
    lengthened: list[Lengthened] = []
    desired = None
    if changes:
        assert path is not None
        paced = pace_shape_changes(formation, changes, start, path, dt)
        for k, (given, kept) in enumerate(zip(changes, paced, strict=True)):
            if kept.duration > given.duration:
                lengthened.append(
                    Lengthened(f"changes[{k}] ({kept.robot})", kept.duration, given.duration)
                )
        desired = desired_schedule(formation, paced, dt, steps)
    robots = len(formation.names)
    if phased:
        assert not transitions or path is not None
        if path is not None:
            queued += transition_events(transitions, path, dt, events.sensing_range)
        report(f"simulating {robots} robots for {steps} steps in phases")
        began = time.perf_counter()
        run = simulate_phases(
            formation,
            motion,
            start,
            dt,
            steps,
            queued,
            radius=radius,
            desired=desired,
            settings=settings,
            backend=backend,
        )
        wall = time.perf_counter() - began - run.compile_time_s
        for change in run.changes:
            if change.asked is not None and change.over is not None:
                what = f"{change.robot}'s transition step at t = {change.t:g} s"
                lengthened.append(Lengthened(what, change.over, change.asked))
        trajectory, phases, law_changes = run.trajectory, run.phases, run.changes
        used, compiled, fallback = run.backend, run.compile_time_s, None
    else:
        simulator = Simulator(formation, settings, backend=backend)
        if simulator.fallback is not None:
            report(f"warning: {simulator.fallback}; rolling out on CasADi's virtual machine")
        elif simulator.compile_time_s > 0:
            report(f"compiled the rollout in {simulator.compile_time_s:.2f} s")
        report(f"simulating {robots} robots for {steps} steps ({simulator.backend})")
        began = time.perf_counter()
        trajectory = simulator.run(motion, start, dt, steps, desired)
        wall = time.perf_counter() - began
        samples = len(trajectory.t)
        laws = np.array([f.law.desired for f in formation.followers], float).reshape(-1, 2)
        wanted = (
            np.broadcast_to(laws, (samples, *laws.shape))
            if desired is None
            else np.concatenate([desired, desired[-1:]])[:samples, :, :2]
        )
        phases = (Phase(0, samples - 1, formation, np.asarray(wanted)),)
        law_changes = ()
        used, compiled, fallback = simulator.backend, simulator.compile_time_s, simulator.fallback
    return RolloutResult(
        trajectory,
        phase_shape_errors(formation, trajectory, phases),
        phases,
        law_changes,
        tuple(lengthened),
        used,
        wall,
        compiled,
        fallback,
    )


def members(trajectory: Trajectory, phase: Phase) -> Trajectory:
    """The part of ``trajectory`` that ``phase`` ran: its samples and its robots."""
    rows = slice(phase.start, phase.stop + 1)
    cols = [trajectory.names.index(n) for n in phase.formation.names]
    return Trajectory(
        t=trajectory.t[rows],
        pose=trajectory.pose[rows][:, cols],
        control=trajectory.control[rows][:, cols],
        sin_gap=trajectory.sin_gap[rows][:, cols],
        mode=trajectory.mode[rows][:, cols],
        obstacle=trajectory.obstacle[rows][:, cols],
        names=phase.formation.names,
    )


def phase_shape_errors(
    formation: Formation, trajectory: Trajectory, phases: Sequence[Phase]
) -> NDArray[np.float64]:
    """Shape errors ``(T, F, 2)`` of ``formation``'s followers under the laws in force in each
    of ``phases`` (NaN where a follower is in none: removed)."""
    names = [f.name for f in formation.followers]
    error = np.full((len(trajectory.t), len(names), 2), np.nan)
    for phase in phases:
        part = shape_errors(phase.formation, members(trajectory, phase), phase.desired)
        cols = [names.index(f.name) for f in phase.formation.followers]
        error[phase.start : phase.stop + 1, cols] = part
    return error

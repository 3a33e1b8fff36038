"""A rollout in phases: structural events (a robot removed, a follower changing its law) cut the
run into segments, each rolled out by the one compiled engine (only the formation's data
changes between them) from where the last one ended, each follower's decisions (its
switching, stop timer, fallback, trail frame and last command) carried over by name as
:mod:`~formation.control.events.memory` says, and the lead robot's last command with them
(what its safety filter moves from, and every filter assumes it keeps), and the moving discs a
step before (whence the filters measure their velocities). An event acts on the
:class:`World` at its step and may schedule further events (a transition schedules its law
changes one after another). Measurement delays restart at each segment. With a control rate,
an event takes effect at the first control tick at or after its step, and each segment's
first tick is its first step."""

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field, is_dataclass, replace
from typing import Protocol, cast

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.divergence import Divergence
from formation.control.engine.layout import obstacle_rows
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Backend, Simulator, with_rates
from formation.control.engine.trajectory import Trajectory
from formation.control.events.memory import Memory, carried, remembered
from formation.control.laws.slots import DESIRED, Decision
from formation.control.model.formation import Formation
from formation.control.model.leader import LeaderMotion
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Disc


@dataclass(frozen=True)
class LawChange:
    """At sample ``step`` (time ``t``), ``robot`` left ``old_law`` on ``old_leaders`` for
    ``new_law`` on ``leaders`` (re-attached after a removal, or a step of a transition, its
    shape ramped over ``over`` s; ``asked``: the transition's ``over`` when the step had to be
    longer)."""

    step: int
    t: float
    robot: str
    old_law: str
    old_leaders: tuple[str, ...]
    new_law: str
    leaders: tuple[str, ...]
    over: float | None = None
    asked: float | None = None


@dataclass(frozen=True)
class Phase:
    """Samples ``start`` to ``stop`` (inclusive) ran ``formation`` with ``desired`` shapes
    ``(stop - start + 1, F, 2)``."""

    start: int
    stop: int
    formation: Formation
    desired: NDArray[np.float64]


@dataclass
class World:
    """What events change: the formation in force, every robot's latest pose (R, 3; all the
    scenario's robots), each follower's desired shapes and rates ``(steps, 4)``, the discs of
    removed robots, the robots removed, the law changes so far, and every robot's latest
    command ``[v, ω]`` (R, 2; the one held over the last step)."""

    formation: Formation
    names: tuple[str, ...]
    pose: NDArray[np.float64]
    schedule: dict[str, NDArray[np.float64]]
    dt: float
    steps: int
    radius: float
    velocity: NDArray[np.float64]
    still: list[Disc] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    changes: list[LawChange] = field(default_factory=list)

    def poses_of(self, formation: Formation) -> NDArray[np.float64]:
        """Poses ``(R', 3)`` of ``formation``'s robots in its order."""
        where = {n: i for i, n in enumerate(self.names)}
        return self.pose[[where[n] for n in formation.names]]


class Event(Protocol):
    """Something that changes the formation's structure at step ``step``."""

    @property
    def step(self) -> int: ...

    def apply(self, world: World) -> Sequence["Event"]:
        """Change ``world``; return events to schedule (at or after this step)."""
        ...


@dataclass(frozen=True)
class PhasedRun:
    """The stitched trajectory of every robot (a removed one standing still, its mode
    ``"removed"``), the phases, the law changes, the total compile time and the backend."""

    trajectory: Trajectory
    phases: tuple[Phase, ...]
    changes: tuple[LawChange, ...]
    compile_time_s: float
    backend: str


@dataclass(frozen=True)
class _Shifted:
    """The lead robot's stage controls of the whole run (computed once), seen from step
    ``start`` on."""

    lead: NDArray[np.float64]
    start: int

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        return self.lead[self.start : self.start + steps]


class _Queue:
    """Pending events by the step they take effect at: the first control tick (every
    ``ticks`` steps) at or after their own, in the order they were scheduled."""

    def __init__(self, ticks: int, steps: int) -> None:
        self.ticks, self.steps = ticks, steps
        self.pending: list[tuple[int, int, Event]] = []
        self.count = 0

    def push(self, event: Event, earliest: int) -> None:
        step = min(-(-max(event.step, earliest) // self.ticks) * self.ticks, self.steps)
        heapq.heappush(self.pending, (step, self.count, event))
        self.count += 1

    def apply_due(self, start: int, world: World) -> None:
        """Apply every event due at ``start`` (each as of ``start``) and queue what they
        schedule."""
        while self.pending and self.pending[0][0] <= start:
            _, _, event = heapq.heappop(self.pending)
            if event.step != start and is_dataclass(event):
                event = cast(Event, replace(event, step=start))
            for later in event.apply(world):
                self.push(later, start)

    def next_step(self) -> int:
        return min(self.pending[0][0], self.steps) if self.pending else self.steps


def _applied(decisions: NDArray[np.float64], lead: NDArray[np.float64]) -> NDArray[np.float64]:
    """The command (R, 2) each robot of a phase applied just before it: the lead robot's
    ``lead``, each follower's as its carried ``decisions`` hold it."""
    # a phase of no followers carries memory of no slots: (0, 0)
    followers = np.reshape(decisions[:, Decision.APPLIED_V : Decision.APPLIED_W + 1], (-1, 2))
    return np.vstack([np.reshape(lead, (1, 2)), followers])


def simulate_phases(
    formation: Formation,
    motion: LeaderMotion,
    initial: NDArray[np.float64],
    dt: float,
    steps: int,
    events: Sequence[Event],
    *,
    radius: float,
    desired: NDArray[np.float64] | None = None,
    settings: LoopSettings = LoopSettings(),
    backend: Backend = "auto",
) -> PhasedRun:
    """Roll ``formation`` out through ``events``; ``desired`` as in :meth:`Simulator.run`
    (``(steps, F, 2)`` or None)."""
    names = formation.names
    laws = np.array([f.law.desired for f in formation.followers], float).reshape(-1, 2)
    given = with_rates(laws if desired is None else desired)
    shapes = np.broadcast_to(given, (steps, len(formation.followers), DESIRED))
    world = World(
        formation,
        names,
        np.asarray(initial, dtype=float).copy(),
        {f.name: np.array(shapes[:, j]) for j, f in enumerate(formation.followers)},
        dt,
        steps,
        radius,
        np.zeros((len(names), 2)),
    )
    lead = np.asarray(motion.stage_controls(dt, steps), dtype=float)
    queue = _Queue(settings.ticks(dt), steps)
    for event in events:
        queue.push(event, 0)
    pose = np.full((steps + 1, len(names), 3), np.nan)
    control = np.zeros((steps + 1, len(names), 2))
    sin_gap = np.full((steps + 1, len(names)), np.nan)
    mode = np.full((steps + 1, len(names)), Mode.REMOVED, dtype=np.int64)
    obstacle = np.full((steps + 1, len(names)), -1, dtype=np.int64)
    nominal = np.zeros((steps + 1, len(names), 2))
    filtered = np.zeros((steps + 1, len(names)))
    recorded = True
    phases: list[Phase] = []
    compile_time, used, start, segment = 0.0, "c", 0, 0
    diverged: Divergence | None = None
    memory: dict[str, Memory] = {}
    while True:
        before = len(world.changes)
        queue.apply_due(start, world)
        changed = {c.robot for c in world.changes[before:]}
        stop = queue.next_step()
        for name in world.removed:
            control[start:, names.index(name)] = 0.0
            mode[start:, names.index(name)] = Mode.REMOVED
        if stop == start and start == steps:
            break
        current = world.formation
        where = {n: i for i, n in enumerate(names)}
        members = [where[n] for n in current.names]
        sensing = settings.sensing
        seeded = None if sensing is None else replace(sensing, seed=sensing.seed + segment)
        phase_settings = replace(settings.with_obstacles(world.still), sensing=seeded)
        simulator = Simulator(current, phase_settings, backend=backend)
        compile_time += simulator.compile_time_s
        used = simulator.backend
        schedules = [world.schedule[f.name][start:stop] for f in current.followers]
        wanted = np.stack(schedules, axis=1) if schedules else np.zeros((stop - start, 0, DESIRED))
        around = phase_settings.obstacles
        timed = obstacle_rows(around, dt, steps)  # at the whole run's times, as uncut
        decisions = carried(current, simulator.data, around, memory, changed, world.pose[members])
        part = simulator.run(
            _Shifted(lead, start),
            world.pose[members],
            dt,
            stop - start,
            wanted,
            None if timed is None else timed[start:stop],
            start_time=start * dt,
            command=None if segment == 0 else _applied(decisions, world.velocity[members[0]]),
            decisions=decisions,
            obstacles_before=None if timed is None or start == 0 else timed[start - 1],
        )
        if part.decisions is not None:
            memory = remembered(current, simulator.data, part.decisions, around)
        if part.diverged is not None:
            stop = start + len(part.t) - 1
        held = np.concatenate([wanted, wanted[-1:]])[: stop - start + 1, :, :2]
        phases.append(Phase(start, stop, current, held))
        rows = slice(start, stop + 1)
        pose[rows, members] = part.pose
        control[rows, members] = part.control
        sin_gap[rows, members] = part.sin_gap
        mode[rows, members] = part.mode
        if part.nominal is None or part.filtered is None:
            recorded = False
        else:
            nominal[rows, members] = part.nominal
            filtered[rows, members] = part.filtered
        # An obstacle index past the scenario's is a removed robot: reported as -1.
        obstacle[rows, members] = np.where(
            part.obstacle < len(settings.obstacles), part.obstacle, -1
        )
        world.pose[members] = part.pose[-1]
        world.velocity[members] = part.control[max(len(part.t) - 2, 0)]
        for other in range(len(names)):
            if other not in members:
                pose[rows, other] = world.pose[other]
        start, segment = stop, segment + 1
        if part.diverged is not None:
            diverged = replace(part.diverged, step=start + 1, t=(start + 1) * dt)
            break
        if start >= steps:
            break
    trajectory = Trajectory(
        t=np.arange(steps + 1, dtype=float) * dt,
        pose=pose,
        control=control,
        sin_gap=sin_gap,
        mode=mode,
        obstacle=obstacle,
        names=names,
        diverged=diverged,
        nominal=nominal if recorded else None,
        filtered=filtered if recorded else None,
    )
    if diverged is not None:
        trajectory = trajectory.until(start + 1)
    return PhasedRun(trajectory, tuple(phases), tuple(world.changes), compile_time, used)

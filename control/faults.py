"""Faults during a rollout: the lead robot stopping, and a follower removed from the formation.

A removed robot stops where it is and stays there, a disc of the robot's radius that the others
treat as an obstacle (they switch around it where switching is on, and contacts with it count).
Each of its followers re-attaches to the nearest valid leader up the graph, keeping the place it
has at that moment: an l–ψ follower (or a follower of an obstacle law) takes the removed robot's
first leader, an l–l follower keeps its other leader, both as l–ψ at the current distance and
bearing. The rollout runs in segments between removals, each with its own compiled structure
(cached like any other); measurement delays restart at each segment."""

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from control.formation import Formation, LPsiLaw
from control.graph import FormationError
from control.leader import LeaderMotion
from control.obstacles import Disc
from control.rollout import Backend, Simulator, Trajectory
from control.safety import Safety
from control.sensing import Sensing
from control.shape import lpsi_shape_np
from control.switching import LAWS, Switching

FaultKind = Literal["remove", "stop"]


@dataclass(frozen=True)
class Fault:
    """At time ``at`` (s), ``robot`` is removed (a follower) or stops (the lead robot)."""

    robot: str
    at: float
    kind: FaultKind


@dataclass(frozen=True)
class Reattachment:
    """At ``t``, ``robot`` left ``old_leaders`` (one of them removed) for l–ψ on ``leader``."""

    t: float
    robot: str
    old_law: str
    old_leaders: tuple[str, ...]
    leader: str


@dataclass(frozen=True)
class StoppedMotion:
    """A leader motion that stops dead at ``at`` seconds."""

    motion: LeaderMotion
    at: float

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        controls = np.array(self.motion.stage_controls(dt, steps), dtype=float)
        times = np.arange(steps)[:, None] * dt + np.array([0.0, 0.5, 1.0]) * dt
        controls[times >= self.at - 1e-12] = 0.0
        return controls


@dataclass(frozen=True)
class _Shifted:
    """A leader motion seen from step ``start`` on."""

    motion: LeaderMotion
    start: int

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        return self.motion.stage_controls(dt, self.start + steps)[self.start :]


def check_faults(formation: Formation, faults: Sequence[Fault]) -> None:
    """Raise FormationError for a fault the formation cannot take."""
    removed: set[str] = set()
    for fault in sorted(faults, key=lambda f: f.at):
        if fault.robot not in formation.names:
            raise FormationError(fault.robot, "robot", "no robot of that name")
        if fault.kind == "stop" and fault.robot != formation.leader:
            raise FormationError(fault.robot, "kind", "only the lead robot can stop")
        if fault.kind == "remove":
            if fault.robot == formation.leader:
                raise FormationError(
                    fault.robot, "kind", "the lead robot cannot be removed: no one is above it"
                )
            if fault.robot in removed:
                raise FormationError(fault.robot, "robot", "removed twice")
            removed.add(fault.robot)


def reattach(
    formation: Formation, removed: str, pose: NDArray[np.float64], t: float
) -> tuple[Formation, list[Reattachment]]:
    """The formation without ``removed``, its followers re-attached at their places in ``pose``
    (R, 3; robots in ``formation.names`` order)."""
    gone = next(f for f in formation.followers if f.name == removed)
    up = gone.law.leaders[0]
    followers, events = [], []
    for f in formation.followers:
        if f.name == removed:
            continue
        leaders = f.law.leaders
        if removed not in leaders:
            followers.append(f)
            continue
        others = [n for n in leaders if n != removed]
        leader = others[0] if others else up
        l, psi = lpsi_shape_np(
            pose[formation.index(f.name)], pose[formation.index(leader)], formation.d
        )
        if not float(l) > formation.d:
            raise FormationError(
                f.name, "leaders", f"too close to {leader} to re-attach after {removed} left"
            )
        followers.append(replace(f, law=LPsiLaw(leader, float(l), float(psi))))
        events.append(Reattachment(t, f.name, f.law.kind, leaders, leader))
    kept = Formation(
        formation.leader, tuple(followers), formation.d, formation.v_max, formation.w_max
    )
    return kept, events


@dataclass(frozen=True)
class Phase:
    """Samples ``start`` to ``stop`` (inclusive) ran ``formation`` with ``desired`` shapes
    ``(stop - start + 1, F, 2)``."""

    start: int
    stop: int
    formation: Formation
    desired: NDArray[np.float64]


@dataclass(frozen=True)
class FaultedRun:
    """The stitched trajectory of every robot (a removed one standing still, its mode
    ``"removed"``), the phases between removals and the re-attachments."""

    trajectory: Trajectory
    phases: tuple[Phase, ...]
    reattachments: tuple[Reattachment, ...]
    compile_time_s: float
    backend: str


def simulate_with_faults(
    formation: Formation,
    motion: LeaderMotion,
    initial: NDArray[np.float64],
    dt: float,
    steps: int,
    faults: Sequence[Fault],
    radius: float,
    desired: NDArray[np.float64] | None = None,
    backend: Backend = "auto",
    obstacles: Sequence[Disc] = (),
    switching: Switching | None = None,
    safety: Safety | None = None,
    sensing: Sensing | None = None,
) -> FaultedRun:
    """Roll ``formation`` out through ``faults`` (see the module's notes); ``desired`` as in
    :meth:`Simulator.run` (``(steps, F, 2)`` or None)."""
    check_faults(formation, faults)
    for halt in (f for f in faults if f.kind == "stop"):
        motion = StoppedMotion(motion, halt.at)
    names = formation.names
    laws = np.array([f.law.desired for f in formation.followers], float).reshape(-1, 2)
    given = laws if desired is None else np.asarray(desired, dtype=float)
    shapes = np.broadcast_to(given, (steps, len(formation.followers), 2))
    schedule = {f.name: shapes[:, j] for j, f in enumerate(formation.followers)}
    removals = sorted((f for f in faults if f.kind == "remove"), key=lambda f: f.at)
    cuts = [min(max(round(f.at / dt), 0), steps) for f in removals]
    bounds = [0, *cuts, steps]
    pose = np.full((steps + 1, len(names), 3), np.nan)
    control = np.zeros((steps + 1, len(names), 2))
    sin_gap = np.full((steps + 1, len(names)), np.nan)
    mode = np.full((steps + 1, len(names)), LAWS.index("removed"), dtype=np.int64)
    obstacle = np.full((steps + 1, len(names)), -1, dtype=np.int64)
    current, state = formation, np.asarray(initial, dtype=float).copy()
    still: list[Disc] = []
    events: list[Reattachment] = []
    phases: list[Phase] = []
    compile_time, used = 0.0, "c"
    for segment, (start, stop) in enumerate(itertools.pairwise(bounds)):
        if segment > 0:
            fault = removals[segment - 1]
            at = formation.index(fault.robot)
            here = [names.index(n) for n in current.names]
            still.append(Disc((float(state[at, 0]), float(state[at, 1])), radius))
            control[start:, at] = 0.0
            mode[start:, at] = LAWS.index("removed")
            current, made = reattach(current, fault.robot, state[here], start * dt)
            events += made
            for e in made:
                law = next(f.law for f in current.followers if f.name == e.robot)
                schedule[e.robot] = np.broadcast_to(np.array(law.desired, float), (steps, 2))
        if stop == start:
            continue
        members = [names.index(n) for n in current.names]
        seeded = None if sensing is None else replace(sensing, seed=sensing.seed + segment)
        simulator = Simulator(current, backend, (*obstacles, *still), switching, safety, seeded)
        compile_time += simulator.compile_time_s
        used = simulator.backend
        wanted = np.stack([schedule[f.name][start:stop] for f in current.followers], axis=1)
        part = simulator.run(_Shifted(motion, start), state[members], dt, stop - start, wanted)
        phases.append(Phase(start, stop, current, np.concatenate([wanted, wanted[-1:]])))
        rows = slice(start, stop + 1)
        pose[rows, members] = part.pose
        control[rows, members] = part.control
        sin_gap[rows, members] = part.sin_gap
        mode[rows, members] = part.mode
        # An obstacle index past the scenario's is a removed robot: reported as -1.
        obstacle[rows, members] = np.where(part.obstacle < len(obstacles), part.obstacle, -1)
        state[members] = part.pose[-1]
        for other in range(len(names)):
            if other not in members:
                pose[rows, other] = state[other]
    trajectory = Trajectory(
        t=np.arange(steps + 1, dtype=float) * dt,
        pose=pose,
        control=control,
        sin_gap=sin_gap,
        mode=mode,
        obstacle=obstacle,
        names=names,
    )
    return FaultedRun(trajectory, tuple(phases), tuple(events), compile_time, used)

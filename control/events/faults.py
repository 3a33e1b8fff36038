"""Faults during a rollout: the lead robot stopping, and a follower removed from the formation.

A removed robot stops where it is and stays there, a disc of the robot's radius that the others
treat as an obstacle (they switch around it where switching is on, and contacts with it count).
Each of its followers re-attaches to the nearest valid leader up the graph, keeping the place it
has at that moment: an l–ψ follower (or a follower of an obstacle law) takes the removed robot's
first leader, an l–l follower keeps its other leader, both as l–ψ at the current distance and
bearing. The rollout runs in phases between removals (``control.phases``)."""

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.shape import lpsi_shape_np
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Backend
from formation.control.events.phases import Event, LawChange, PhasedRun, World, simulate_phases
from formation.control.model.formation import Formation, LPsiLaw, TrailLaw
from formation.control.model.graph import FormationError
from formation.control.model.leader import LeaderMotion
from formation.control.model.obstacles import Disc

FaultKind = Literal["remove", "stop"]


@dataclass(frozen=True)
class Fault:
    """At time ``at`` (s), ``robot`` is removed (a follower) or stops (the lead robot)."""

    robot: str
    at: float
    kind: FaultKind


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
    formation: Formation, removed: str, pose: NDArray[np.float64], step: int, dt: float
) -> tuple[Formation, list[LawChange]]:
    """The formation without ``removed`` at sample ``step`` (of ``dt`` s), its followers
    re-attached at their places in ``pose`` (R, 3; robots in ``formation.names`` order)."""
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
        me, lead = pose[formation.index(f.name)], pose[formation.index(leader)]
        l, psi = lpsi_shape_np(me, lead, formation.d)
        if not float(l) > formation.d:
            raise FormationError(
                f.name, "leaders", f"too close to {leader} to re-attach after {removed} left"
            )
        bearing = TrailLaw if isinstance(f.law, TrailLaw) else LPsiLaw
        law = bearing(leader, float(l), float(psi))
        followers.append(replace(f, law=law))
        events.append(LawChange(step, step * dt, f.name, f.law.kind, leaders, law.kind, (leader,)))
    kept = replace(formation, followers=tuple(followers))
    return kept, events


@dataclass(frozen=True)
class Removal:
    """The event of ``robot`` leaving the formation at ``step``."""

    step: int
    robot: str

    def apply(self, world: World) -> Sequence[Event]:
        at = world.names.index(self.robot)
        world.still.append(Disc((float(world.pose[at, 0]), float(world.pose[at, 1])), world.radius))
        world.removed.append(self.robot)
        here = world.poses_of(world.formation)
        world.formation, made = reattach(world.formation, self.robot, here, self.step, world.dt)
        world.changes += made
        for change in made:
            law = next(f.law for f in world.formation.followers if f.name == change.robot)
            world.schedule[change.robot] = np.tile([*law.desired, 0.0, 0.0], (world.steps, 1))
        return ()


def fault_events(
    formation: Formation, faults: Sequence[Fault], motion: LeaderMotion, dt: float
) -> tuple[LeaderMotion, list[Removal]]:
    """The leader's motion with its stops applied, and the removals as events (the faults
    checked against ``formation`` first)."""
    check_faults(formation, faults)
    for halt in (f for f in faults if f.kind == "stop"):
        motion = StoppedMotion(motion, halt.at)
    removals = [Removal(round(f.at / dt), f.robot) for f in faults if f.kind == "remove"]
    return motion, removals


def simulate_with_faults(
    formation: Formation,
    motion: LeaderMotion,
    initial: NDArray[np.float64],
    dt: float,
    steps: int,
    faults: Sequence[Fault],
    *,
    radius: float,
    desired: NDArray[np.float64] | None = None,
    settings: LoopSettings = LoopSettings(),
    backend: Backend = "auto",
) -> PhasedRun:
    """Roll ``formation`` out through ``faults`` (see the module's notes); ``desired`` as in
    :meth:`Simulator.run` (``(steps, F, 2)`` or None)."""
    motion, removals = fault_events(formation, faults, motion, dt)
    return simulate_phases(
        formation,
        motion,
        initial,
        dt,
        steps,
        removals,
        radius=radius,
        desired=desired,
        settings=settings,
        backend=backend,
    )

"""Variants of one structure rolled out as one batch of the engine
(:meth:`~formation.control.engine.simulator.Simulator.run_batch`): the formation's data and
the simulator built once, the lead robot's motion driven once (a given motion once per worker
process), each variant its own start, shapes and noise seed. Each is checked as its separate
run is (:func:`formation.scenarios.jobs.pipeline.run`), to the outcome that run gives (the
final shape errors of all at once); a variant's wall time is its share of the batch's rollout
and of its checks."""

import dataclasses
import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.collision import check_collisions
from formation.control.analysis.shape import shape_errors
from formation.control.engine.layout import FormationData, formation_data
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import BatchRun, Simulator
from formation.control.engine.trajectory import Trajectory
from formation.control.model.formation import Formation
from formation.control.model.leader import DrivenMotion, LeaderMotion, SegmentMotion
from formation.control.rollout import largest_error
from formation.scenarios.report.findings import saturated_time, switches, with_changes
from formation.scenarios.spec.scenario import Scenario
from formation.scenarios.sweep.outcome import Found, Outcome, outcome_of


def batchable(scenario: Scenario) -> bool:
    """Whether ``scenario`` rolls out in one phase (no faults, transitions or shape changes)
    with a leader that does not replan: what a batch of the engine runs."""
    events = scenario.faults or scenario.transitions or scenario.changes
    return not events and scenario.replanning is None


@dataclass(frozen=True)
class Driven:
    """A lead robot's motion as its controller drives it: the stage velocities
    ``(steps, 3, 2)`` of :class:`~formation.control.model.leader.DrivenMotion`."""

    stages: NDArray[np.float64]

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        if len(self.stages) != steps:
            raise ValueError(f"driven for {len(self.stages)} steps, not {steps}")
        return self.stages


@functools.lru_cache(maxsize=16)
def _driven_segments(
    motion: SegmentMotion,
    rate: float | None,
    a_max: float | None,
    alpha_max: float | None,
    dt: float,
    steps: int,
) -> NDArray[np.float64]:
    driven = DrivenMotion(motion, rate=rate, a_max=a_max, alpha_max=alpha_max)
    stages = np.asarray(driven.stage_controls(dt, steps), dtype=float)
    stages.setflags(write=False)
    return stages


def driven(scenario: Scenario, motion: LeaderMotion) -> Driven:
    """``motion`` driven by ``scenario``'s lead robot, as its rollout drives it (a given
    motion's once per process)."""
    robot, dt, steps = scenario.robot, scenario.dt, scenario.steps
    if isinstance(motion, SegmentMotion):
        return Driven(_driven_segments(motion, robot.rate, robot.a_max, robot.alpha_max, dt, steps))
    drive = DrivenMotion(motion, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max)
    return Driven(np.asarray(drive.stage_controls(dt, steps), dtype=float))


def _unseeded(settings: LoopSettings) -> LoopSettings:
    if settings.sensing is None:
        return settings
    return dataclasses.replace(settings, sensing=dataclasses.replace(settings.sensing, seed=0))


def _same_data(a: FormationData, b: FormationData) -> bool:
    return all(
        np.array_equal(getattr(a, f.name), getattr(b, f.name))
        if isinstance(getattr(a, f.name), np.ndarray)
        else getattr(a, f.name) == getattr(b, f.name)
        for f in dataclasses.fields(FormationData)
    )


@dataclass(frozen=True)
class Group:
    """Variants (``indices`` into a batch's scenarios) that one simulator rolls out: the same
    formation data, loop settings but for the noise seed (``settings``), names, robot, time
    grid and driven lead motion, as its first (``scenario``) has."""

    scenario: Scenario
    motion: Driven
    data: FormationData
    settings: LoopSettings
    indices: list[int] = dataclasses.field(default_factory=list)
    formations: list[Formation] = dataclasses.field(default_factory=list)
    """The formations of its variants (a setting's seeds share one): its data is theirs."""

    def takes(
        self, scenario: Scenario, motion: Driven, data: FormationData, settings: LoopSettings
    ) -> bool:
        """Whether ``scenario`` (driving ``motion``, its ``data`` and unseeded ``settings``)
        rolls out with this group's; the same objects, as a setting's seeds share, compared
        by identity first."""
        mine = self.scenario
        return (
            (mine.dt, mine.steps, mine.robot) == (scenario.dt, scenario.steps, scenario.robot)
            and mine.formation.names == scenario.formation.names
            and self.settings == settings
            and (
                self.motion.stages is motion.stages
                or np.array_equal(self.motion.stages, motion.stages)
            )
            and (self.data is data or _same_data(self.data, data))
        )


def group_of(groups: list[Group], scenario: Scenario, motion: Driven) -> Group:
    """The group of ``groups`` that takes ``scenario`` driving ``motion``; a new one (added to
    ``groups``) where none does."""
    settings, formation = _unseeded(scenario.loop_settings), scenario.formation
    data = next(  # a setting's seeds share its formation: its data is built once
        (
            g.data
            for g in groups
            if any(f is formation for f in g.formations) and g.settings == settings
        ),
        None,
    )
    if data is None:
        data = formation_data(formation, scenario.loop_settings)
    found = next((g for g in groups if g.takes(scenario, motion, data, settings)), None)
    if found is None:
        found = Group(scenario, motion, data, settings)
        groups.append(found)
    if not any(f is formation for f in found.formations):
        found.formations.append(formation)
    return found


def _laws(formation: Formation) -> NDArray[np.float64]:
    return np.array([f.law.desired for f in formation.followers], dtype=float).reshape(-1, 2)


def run_group(group: Group, scenarios: Sequence[Scenario]) -> list[Outcome]:
    """The outcome of each of ``scenarios`` (``group``'s, in its order), rolled out as one
    batch."""
    first = group.scenario
    simulator = Simulator(first.formation, first.loop_settings)
    variants = [
        BatchRun(
            s.initial_poses(),
            desired=_laws(s.formation),
            seed=None if s.sensing is None else s.sensing.seed,
        )
        for s in scenarios
    ]
    began = time.perf_counter()
    trajectories = simulator.run_batch(group.motion, first.dt, first.steps, variants)
    share = (time.perf_counter() - began) / max(len(scenarios), 1)
    return _checked(scenarios, trajectories, share)


def _final_errors(
    scenarios: Sequence[Scenario], trajectories: Sequence[Trajectory]
) -> NDArray[np.float64]:
    """Each rollout's final shape error ``(V, F, 2)``: the last sample's, as one phase, of all
    at once (a group's formations differ in their desired shapes alone)."""
    formation = scenarios[0].formation
    cols = [trajectories[0].names.index(n) for n in formation.names]
    last = [len(t.t) - 1 for t in trajectories]
    rows = [t.pose[k][cols] for t, k in zip(trajectories, last, strict=True)]
    pose = np.stack(rows)
    finals = Trajectory(
        t=np.array([t.t[k] for t, k in zip(trajectories, last, strict=True)]),
        pose=pose,
        control=np.zeros((len(rows), len(cols), 2)),
        sin_gap=np.zeros((len(rows), len(cols))),
        mode=np.zeros((len(rows), len(cols)), dtype=np.int8),
        obstacle=np.zeros((len(rows), len(cols)), dtype=np.int8),
        names=formation.names,
    )
    desired = np.stack([_laws(s.formation) for s in scenarios])
    errors: NDArray[np.float64] = shape_errors(formation, finals, desired)
    return errors


def _checked(
    scenarios: Sequence[Scenario], trajectories: Sequence[Trajectory], share: float
) -> list[Outcome]:
    """Each scenario's outcome from its batch's trajectory, checked as its run checks it (the
    final shape errors of all at once); each one's wall time its ``share`` of the rollout and
    of the checks."""
    began = time.perf_counter()
    finals = _final_errors(scenarios, trajectories)
    found = []
    for scenario, trajectory, final in zip(scenarios, trajectories, finals, strict=True):
        formation, robot = scenario.formation, scenario.robot
        # An outcome keeps the gaps at the samples, not the bound between them.
        gaps = check_collisions(
            trajectory, robot.radius, scenario.obstacles, scenario.walls, between_samples=False
        )
        saturated = saturated_time(trajectory, formation.v_max, formation.w_max, formation.v_min)
        found.append(
            Found(
                largest_error(final),
                gaps.clearance,
                len(gaps.contacts),
                len(with_changes(switches(trajectory), ())),
                max(saturated.values(), default=0.0),
            )
        )
    checks = (time.perf_counter() - began) / max(len(scenarios), 1)
    return [
        outcome_of(trajectory, f, scenario.dt, share + checks)
        for scenario, trajectory, f in zip(scenarios, trajectories, found, strict=True)
    ]

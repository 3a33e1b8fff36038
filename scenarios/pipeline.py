"""The run pipeline: plan the leader, roll the formation out (in phases through faults and
transitions), check it, and summarise."""

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.collision import check_collisions
from formation.control.analysis.shape import shape_errors, unreachable_shapes
from formation.control.engine.simulator import Backend, Simulator
from formation.control.engine.trajectory import Trajectory
from formation.control.events.faults import fault_events
from formation.control.events.pacing import RELATIVE_SPEED, pace_shape_changes
from formation.control.events.phases import Event, LawChange, Phase, PhasedRun, simulate_phases
from formation.control.events.shape_change import desired_schedule
from formation.control.events.transitions import TransitionError, leader_path, transition_events
from formation.control.model.formation import Formation
from formation.control.model.leader import DrivenMotion, LeaderMotion
from formation.planner import Planner, PlanResult
from formation.planner.receding import RecedingPlan, median_max, plan_receding
from formation.scenarios.errors import ScenarioError
from formation.scenarios.events import motion_table, singularities, switches, with_changes
from formation.scenarios.scenario import Scenario
from formation.scenarios.summary import (
    ContactEvent,
    Diverged,
    MinClearance,
    PlanSummary,
    Simulation,
    Summary,
)


@dataclass(frozen=True)
class RunResult:
    """A finished run: the scenario, its trajectory, the shape errors ``(T, F, 2)``, the
    summary, the leader's plan and, for a run through faults or transitions, its phases (each
    with the formation graph in force)."""

    scenario: Scenario
    trajectory: Trajectory
    shape_error: NDArray[np.float64]
    summary: Summary
    plan: PlanResult | None = None
    phases: tuple[Phase, ...] = ()


@dataclass(frozen=True)
class PlanOutcome:
    """A solved leader plan (the first, replanning) and the time spent building its NLP;
    ``receding`` the plans in force over the run when the leader replans."""

    result: PlanResult
    build_time_s: float
    receding: RecedingPlan | None = None

    @property
    def summary(self) -> PlanSummary:
        return PlanSummary.of(self.result, self.build_time_s, self.receding)

    @property
    def motion(self) -> LeaderMotion:
        return self.result if self.receding is None else self.receding


def plan_leader(
    scenario: Scenario,
    *,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
) -> PlanOutcome:
    """Plan the scenario's leader; raises planner.PlanError when no plan is found."""
    if scenario.planning is None:
        raise ScenarioError(scenario.source, "leader.goal", "the leader's motion is not planned")
    report = progress or (lambda _: None)
    mesh = scenario.planning.mesh
    report(f"planning the leader: {mesh.intervals} intervals of degree {mesh.degree}")
    start = time.perf_counter()
    planner = Planner(scenario.planning, verbose=verbose)
    build = time.perf_counter() - start
    if scenario.replanning is not None:
        every = scenario.replanning.every
        report(f"planning the leader every {every:g} s (receding horizon)")
        receding = plan_receding(planner, scenario.planning, scenario.replanning, scenario.duration)
        median, _ = median_max(receding.solve_times)
        report(
            f"plan: {receding.replans} re-solves ({receding.failures} failed), "
            f"median {1e3 * median:.1f} ms"
        )
        return PlanOutcome(receding.first, build, receding)
    result = planner.solve(scenario.planning)
    report(f"plan: {result.status} in {result.iterations} iterations, {result.solve_time_s:.3f} s")
    return PlanOutcome(result, build)


@dataclass(frozen=True)
class _Rolled:
    trajectory: Trajectory
    shape_error: NDArray[np.float64]
    backend: str
    wall_time_s: float
    compile_time_s: float
    phased: PhasedRun | None = None

    @property
    def final_shape_error(self) -> float:
        """The largest error at the end of the followers still in the formation."""
        last = np.abs(self.shape_error[-1])
        return float(np.nanmax(last)) if np.isfinite(last).any() else 0.0

    @property
    def changes(self) -> tuple[LawChange, ...]:
        return () if self.phased is None else self.phased.changes


def _lengthened(what: str, took: float, asked: float) -> str:
    return (
        f"warning: {what} takes {took:g} s, not {asked:g} s: no robot's place may move faster "
        f"than {RELATIVE_SPEED:g} × the leader's speed, or a follower reverses"
    )


def _report_build(simulator: Simulator, report: Callable[[str], None]) -> None:
    if simulator.fallback is not None:
        report(f"warning: {simulator.fallback}; rolling out on CasADi's virtual machine")
    elif simulator.compile_time_s > 0:
        report(f"compiled the rollout in {simulator.compile_time_s:.2f} s")


def _paced_schedule(
    scenario: Scenario,
    initial: NDArray[np.float64],
    path: NDArray[np.float64],
    report: Callable[[str], None],
) -> NDArray[np.float64]:
    """The desired shapes and rates ``(steps, F, 4)`` of the scenario's shape changes, each
    lengthened where the leader on ``path`` asks for it (with a warning)."""
    formation, dt = scenario.formation, scenario.dt
    changes = pace_shape_changes(formation, scenario.changes, initial, path, dt)
    for k, (given, kept) in enumerate(zip(scenario.changes, changes, strict=True)):
        if kept.duration > given.duration:
            report(_lengthened(f"changes[{k}] ({kept.robot})", kept.duration, given.duration))
    return desired_schedule(formation, changes, dt, scenario.steps)


def driven(scenario: Scenario, motion: LeaderMotion) -> DrivenMotion:
    """``motion`` as the scenario's lead robot drives it: at its rate, within its limits."""
    robot = scenario.robot
    return DrivenMotion(motion, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max)


def leader_motion(
    scenario: Scenario, *, progress: Callable[[str], None] | None = None, verbose: bool = False
) -> tuple[LeaderMotion, PlanOutcome | None]:
    """The leader's motion as given, or planned (with the plan)."""
    if scenario.planning is not None:
        planned = plan_leader(scenario, progress=progress, verbose=verbose)
        return planned.motion, planned
    if scenario.motion is None:
        raise ScenarioError(scenario.source, "leader", "no motion given or planned")
    return scenario.motion, None


def _rollout(
    scenario: Scenario, motion: LeaderMotion, backend: Backend, report: Callable[[str], None]
) -> _Rolled:
    formation = scenario.formation
    initial = scenario.initial_poses()
    phased = bool(scenario.faults or scenario.transitions)
    events: list[Event] = []
    if phased:
        motion, removals = fault_events(formation, scenario.faults, motion, scenario.dt)
        events += removals
    motion = driven(scenario, motion)
    path = None
    if scenario.changes or scenario.transitions:  # the leader as it will drive, stops and all
        path = leader_path(motion, scenario.start[0], scenario.dt, scenario.steps)
    desired = None
    if scenario.changes:
        assert path is not None
        desired = _paced_schedule(scenario, initial, path, report)
    robots = len(formation.names)
    if phased:
        report(f"simulating {robots} robots for {scenario.steps} steps in phases")
        start = time.perf_counter()
        if path is not None:
            events += transition_events(
                scenario.transitions, path, scenario.dt, scenario.sensing_range
            )
        try:
            run = simulate_phases(
                formation,
                motion,
                initial,
                scenario.dt,
                scenario.steps,
                events,
                radius=scenario.robot.radius,
                desired=desired,
                settings=scenario.loop_settings,
                backend=backend,
            )
        except TransitionError as e:
            raise ScenarioError(scenario.source, f"transitions[{e.index}]", e.message) from None
        wall = time.perf_counter() - start - run.compile_time_s
        for change in run.changes:
            if change.asked is not None and change.over is not None:
                what = f"{change.robot}'s transition step at t = {change.t:g} s"
                report(_lengthened(what, change.over, change.asked))
        error = _phase_errors(formation, run)
        return _Rolled(run.trajectory, error, run.backend, wall, run.compile_time_s, run)
    simulator = Simulator(formation, scenario.loop_settings, backend=backend)
    _report_build(simulator, report)
    report(f"simulating {robots} robots for {scenario.steps} steps ({simulator.backend})")
    start = time.perf_counter()
    trajectory = simulator.run(motion, initial, scenario.dt, scenario.steps, desired)
    wall = time.perf_counter() - start
    samples = len(trajectory.t)
    wanted = None if desired is None else np.concatenate([desired, desired[-1:]])[:samples, :, :2]
    error = shape_errors(formation, trajectory, wanted)
    return _Rolled(trajectory, error, simulator.backend, wall, simulator.compile_time_s)


def _members(trajectory: Trajectory, phase: Phase) -> Trajectory:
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


def _phase_errors(formation: Formation, run: PhasedRun) -> NDArray[np.float64]:
    """Shape errors ``(T, F, 2)`` of the scenario's followers under the laws in force in each
    phase (NaN once removed)."""
    names = [f.name for f in formation.followers]
    error = np.full((len(run.trajectory.t), len(names), 2), np.nan)
    for phase in run.phases:
        part = shape_errors(phase.formation, _members(run.trajectory, phase), phase.desired)
        cols = [names.index(f.name) for f in phase.formation.followers]
        error[phase.start : phase.stop + 1, cols] = part
    return error


def run(
    scenario: Scenario,
    *,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
    backend: Backend = "auto",
) -> RunResult:
    """Plan the leader (if its goal is given), simulate the formation and check the result.
    Raises planner.PlanError when no plan is found."""
    report = progress or (lambda _: None)
    motion, planned = leader_motion(scenario, progress=report, verbose=verbose)
    rolled = _rollout(scenario, motion, backend, report)
    trajectory, error, formation = rolled.trajectory, rolled.shape_error, scenario.formation
    report("checking collisions (python-fcl)")
    gaps = check_collisions(trajectory, scenario.robot.radius, scenario.obstacles, scenario.walls)
    summary = Summary(
        scenario=scenario.name,
        robots=list(trajectory.names),
        plan=None if planned is None else planned.summary,
        simulate=Simulation(
            rolled.backend, scenario.steps, rolled.wall_time_s, rolled.compile_time_s
        ),
        final_shape_error=rolled.final_shape_error,
        min_clearance=MinClearance(gaps.robot_robot, gaps.robot_obstacle, gaps.between_samples),
        collisions=len(gaps.contacts),
        contacts=[ContactEvent(c.t, c.a, c.b) for c in gaps.contacts],
        switches=with_changes(switches(trajectory), rolled.changes),
        singularities=singularities(trajectory),
        unreachable=unreachable_shapes(formation),
        motion=motion_table(trajectory, formation, scenario.ticks * scenario.dt),
        diverged=None
        if trajectory.diverged is None
        else Diverged(trajectory.diverged.t, trajectory.diverged.robot, trajectory.diverged.reason),
    )
    plan = None if planned is None else planned.result
    phases = () if rolled.phased is None else rolled.phased.phases
    return RunResult(scenario, trajectory, error, summary, plan, phases)

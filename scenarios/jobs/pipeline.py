"""The run pipeline: plan the leader, roll the formation out (in phases through faults and
transitions), check it, and summarise."""

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.collision import check_collisions
from formation.control.analysis.shape import unreachable_shapes
from formation.control.engine.simulator import Backend
from formation.control.engine.trajectory import Trajectory
from formation.control.events.pacing import RELATIVE_SPEED
from formation.control.events.phases import Phase
from formation.control.events.transitions import TransitionError
from formation.control.model.leader import LeaderMotion
from formation.control.rollout import Body, Events, RolloutResult, rollout
from formation.planner.problem import PlanningProblem
from formation.scenarios.jobs.observer import DrivenLeader, known_pieces, piece_reference, tracking
from formation.scenarios.report.findings import motion_table, singularities, switches, with_changes
from formation.scenarios.report.summary import (
    Intervention,
    Limits,
    Loop,
    PlanSummary,
    Simulation,
    Summary,
)
from formation.scenarios.spec.errors import ScenarioError
from formation.scenarios.spec.scenario import Scenario

if TYPE_CHECKING:  # a run of a given motion imports none of the planner's solving modules
    from formation.control.laws.tracking import Reference, Tracked, Tracking
    from formation.planner.executed import ExecutedMotion
    from formation.planner.receding import Braked, RecedingPlan
    from formation.planner.result import PlanResult


@dataclass(frozen=True)
class RunResult:
    """A finished run: the scenario, its trajectory, the shape errors ``(T, F, 2)``, the
    summary, the leader's plan and, for a run through faults or transitions, its phases (each
    with the formation graph in force); ``receding`` the plans in force, and the discs each was
    planned among, when the leader replans."""

    scenario: Scenario
    trajectory: Trajectory
    shape_error: NDArray[np.float64]
    summary: Summary
    plan: "PlanResult | None" = None
    phases: tuple[Phase, ...] = ()
    receding: "RecedingPlan | None" = None


@dataclass(frozen=True)
class PlanOutcome:
    """A solved leader plan (the first, replanning) and the time spent building its NLP;
    ``receding`` the plans in force over the run when the leader replans; how the leader
    tracks them (``tracking``, None: it drives their commands) and the run it tracked
    (``tracked``); the certified clearance of the motion it executes, and the problem (its
    discs the scenario's true ones, for a tracked leader) it was certified in (``certified``)."""

    result: "PlanResult"
    build_time_s: float
    receding: "RecedingPlan | None" = None
    executed_clearance: float | None = None
    tracking: "Tracking | None" = None
    tracked: "Tracked | None" = None
    certified: PlanningProblem | None = None

    @property
    def summary(self) -> PlanSummary:
        return PlanSummary.of(
            self.result, self.build_time_s, self.receding, self.executed_clearance, self.tracked
        )

    @property
    def motion(self) -> LeaderMotion:
        """The leader's motion: the held commands it tracked its plans with, or the plans."""
        if self.tracked is not None:
            return self.tracked.motion
        return self.result if self.receding is None else self.receding


def _known_by_then(scenario: Scenario, receding: "RecedingPlan") -> "list[tuple[Reference, int]]":
    """The plans in force as the leader knew them while it drove (each re-solve's plan from
    its time on): the pieces :func:`~formation.control.laws.tracking.track` drives, each from
    the plan in force where it begins."""
    return [
        (piece_reference(receding, piece, scenario.dt), piece.steps)
        for piece in known_pieces(scenario, receding)
    ]


def _executed(
    scenario: Scenario,
    result: "PlanResult",
    build: float,
    receding: "RecedingPlan | None" = None,
    leader: DrivenLeader | None = None,
) -> PlanOutcome:
    """The outcome of a plan: tracked at the robot's rate, the certified clearance (from the
    scenario's discs as they move) of the held commands' motion; else of the plan's own. A
    replanning leader's tracking goes on from where the ``leader`` that observed its re-solves
    drove it to (see :meth:`~.observer.DrivenLeader.tracked`)."""
    from formation.control.laws.tracking import track
    from formation.planner.executed import certified_clearance, executed_clearance

    problem = scenario.planning
    assert problem is not None
    follow = tracking(scenario)
    if follow is None:
        return PlanOutcome(
            result, build, receding, executed_clearance(result, problem), certified=problem
        )
    record = None
    if receding is not None and leader is not None:
        record = leader.tracked(receding, known_pieces(scenario, receding))
    if record is None:
        pieces = (
            [(result, scenario.steps)] if receding is None else _known_by_then(scenario, receding)
        )
        record = track(follow, pieces, scenario.dt)
    among = replace(problem, obstacles=scenario.obstacles)
    clearance = certified_clearance(_held(follow, record), among)
    return PlanOutcome(result, build, receding, clearance, follow, record, among)


def _held(follow: "Tracking", record: "Tracked") -> "ExecutedMotion":
    from formation.planner.executed import held_motion

    held = record.motion
    return held_motion(follow.start, held.commands, held.tick)


def _certifying(scenario: Scenario, outcome: PlanOutcome) -> PlanningProblem:
    """The problem whose discs and walls ``scenario``'s leader's motion is certified among:
    the true discs for a tracked leader, the plan's own for one that drives its commands."""
    problem = scenario.planning
    assert problem is not None
    return problem if outcome.tracked is None else replace(problem, obstacles=scenario.obstacles)


def as_driven(scenario: Scenario, outcome: PlanOutcome) -> PlanOutcome:
    """``outcome`` as ``scenario``'s leader executes it: a plan shared among variants (a
    sweep's) or handed to :func:`run` is tracked again where a variant drives it at another
    rate, limit, step or length, and its motion certified again where its discs or walls
    differ."""
    from formation.planner.executed import certified_clearance, executed_clearance

    follow = tracking(scenario)
    record = outcome.tracked
    same = (record is None and follow is None) or (
        record is not None
        and follow == outcome.tracking
        and record.motion.dt == scenario.dt
        and len(record.pose) == scenario.steps + 1
    )
    if not same:
        return _executed(scenario, outcome.result, outcome.build_time_s, outcome.receding)
    among = _certifying(scenario, outcome)
    if among == outcome.certified:
        return outcome
    if record is None or outcome.tracking is None:
        clearance = executed_clearance(outcome.result, among)
    else:
        clearance = certified_clearance(_held(outcome.tracking, record), among)
    return replace(outcome, executed_clearance=clearance, certified=among)


def plan_leader(
    scenario: Scenario,
    *,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
) -> PlanOutcome:
    """Plan the scenario's leader; raises planner.PlanError when no plan is found."""
    from formation.planner.footprint import FootprintPlanner, footprint_of
    from formation.planner.receding import median_max, plan_receding
    from formation.planner.solve import Planner

    if scenario.planning is None:
        raise ScenarioError(
            scenario.source,
            "leader.goal",
            "`formation plan` plans to a [leader] goal, and this scenario's leader has none: it "
            "drives the motion its file gives (`formation run` simulates it)",
        )
    report = progress or (lambda _: None)
    mesh = scenario.planning.mesh
    report(f"planning the leader: {mesh.intervals} intervals of degree {mesh.degree}")
    start = time.perf_counter()
    if scenario.replanning is None:
        planner = Planner(scenario.planning, verbose=verbose, progress=report)
    else:  # the followers' places kept clear of the discs too
        footprint = footprint_of(scenario.formation, scenario.initial_poses())
        planner = FootprintPlanner(
            scenario.planning, footprint=footprint, verbose=verbose, progress=report
        )
    build = time.perf_counter() - start
    if scenario.replanning is not None:
        every = scenario.replanning.every
        report(f"planning the leader every {every:g} s (receding horizon)")
        leader = DrivenLeader(scenario)
        receding = plan_receding(
            planner,
            scenario.planning,
            scenario.replanning,
            scenario.duration,
            observe=leader,
            a_max=scenario.robot.a_max,
        )
        median, _ = median_max(receding.solve_times)
        wrong = max(receding.prediction_errors, default=0.0)
        report(
            f"plan: {receding.replans} re-solves, {_failed(receding.braked)}, "
            f"median {1e3 * median:.1f} ms; the discs strayed up to {wrong:.2f} m "
            "from their predictions"
        )
        return _executed(scenario, receding.first, build, receding, leader)
    result = planner.solve(scenario.planning)
    report(
        f"plan: {result.status} in {result.iterations} iterations ({result.solver.value}), "
        f"{result.solve_time_s:.3f} s"
    )
    return _executed(scenario, result, build)


def _failed(braked: Sequence["Braked"]) -> str:
    """The failed re-solves as the plan line says them: none, or when the leader braked."""
    if not braked:
        return "none failed"
    times = ", ".join(f"{b.t:g}" for b in braked[:3]) + (", ..." if len(braked) > 3 else "")
    return f"{len(braked)} failed (the leader braking along its last plan at {times} s)"


def _lengthened(what: str, took: float, asked: float) -> str:
    return (
        f"warning: {what} takes {took:g} s, not {asked:g} s: no robot's place may move faster "
        f"than {RELATIVE_SPEED:g} × the leader's speed, or a follower reverses"
    )


def leader_motion(
    scenario: Scenario, *, progress: Callable[[str], None] | None = None, verbose: bool = False
) -> tuple[LeaderMotion, PlanOutcome | None]:
    """The leader's motion as given, or planned (with the plan)."""
    if scenario.planning is not None:
        planned = as_driven(scenario, plan_leader(scenario, progress=progress, verbose=verbose))
        return planned.motion, planned
    if scenario.motion is None:
        raise ScenarioError(scenario.source, "leader", "no motion given or planned")
    return scenario.motion, None


def _rollout(
    scenario: Scenario, motion: LeaderMotion, backend: Backend, report: Callable[[str], None]
) -> RolloutResult:
    robot = scenario.robot
    try:
        rolled = rollout(
            scenario.formation,
            motion,
            scenario.initial_poses(),
            scenario.dt,
            scenario.steps,
            settings=scenario.loop_settings,
            events=Events(
                scenario.faults, scenario.transitions, scenario.changes, scenario.sensing_range
            ),
            body=Body(robot.radius, robot.a_max, robot.alpha_max),
            backend=backend,
            progress=report,
        )
    except TransitionError as e:
        raise ScenarioError(scenario.source, f"transitions[{e.index}]", e.message) from None
    for change in rolled.lengthened:
        report(_lengthened(change.what, change.took, change.asked))
    return rolled


def _checked_plan(
    scenario: Scenario,
    planned: PlanOutcome,
    trajectory: Trajectory,
    report: Callable[[str], None],
) -> PlanSummary:
    """``planned``'s summary, with how far the rolled-out leader got from the tracked motion
    (the safety filter sees the tracked command as the leader's nominal, and may move it):
    beyond :data:`~formation.planner.executed.DEVIATION_M` the certificate is not the run's.
    Warns then, and where the tracked leader strays from its plan beyond
    :data:`~formation.control.laws.tracking.TOLERANCE_M`."""
    from formation.control.laws.tracking import TOLERANCE_M
    from formation.planner.executed import DEVIATION_M

    summary = planned.summary
    record = planned.tracked
    if record is None:
        return summary
    if record.position_error > TOLERANCE_M:
        tick = record.motion.tick
        report(
            f"warning: the leader tracks its plan only to within {record.position_error:.3g} m "
            f"(more than {TOLERANCE_M:g} m): its controller's tick of {tick:g} s or its "
            "acceleration limits are too coarse for the plan's motion"
        )
    steps = np.rint(trajectory.t / scenario.dt).astype(int)
    inside = steps < len(record.pose)
    away = trajectory.pose[inside, 0, :2] - record.pose[steps[inside], :2]
    deviation = float(np.linalg.norm(away, axis=1).max(initial=0.0))
    holds = deviation <= DEVIATION_M
    if not holds and summary.executed_clearance is not None:
        report(
            f"warning: the leader left its tracked motion by up to {deviation:.3g} m (the "
            "safety filter moved it): plan.executed_clearance does not hold for this run"
        )
    return replace(summary, leader_deviation_m=deviation, executed_clearance_holds=holds)


def run(
    scenario: Scenario,
    *,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
    backend: Backend = "auto",
    leader_plan: PlanOutcome | None = None,
) -> RunResult:
    """Plan the leader (if its goal is given; ``leader_plan``: already planned, by
    :func:`plan_leader` of a scenario of the same planning problem), simulate the formation
    and check the result. Raises planner.PlanError when no plan is found."""
    report = progress or (lambda _: None)
    if leader_plan is None:
        motion, planned = leader_motion(scenario, progress=report, verbose=verbose)
    else:
        planned = as_driven(scenario, leader_plan)
        motion = planned.motion
    rolled = _rollout(scenario, motion, backend, report)
    trajectory, error, formation = rolled.trajectory, rolled.shape_error, scenario.formation
    plan_summary = None if planned is None else _checked_plan(scenario, planned, trajectory, report)
    report("checking collisions (python-fcl)")
    gaps = check_collisions(trajectory, scenario.robot.radius, scenario.obstacles, scenario.walls)
    summary = Summary(
        scenario=scenario.name,
        robots=list(trajectory.names),
        loop=Loop.of(scenario),
        limits=Limits.of(scenario),
        plan=plan_summary,
        simulate=Simulation(
            rolled.backend, scenario.steps, rolled.wall_time_s, rolled.compile_time_s
        ),
        final_shape_error=rolled.final_shape_error,
        min_clearance=gaps.clearance,
        collisions=len(gaps.contacts),
        contacts=list(gaps.contacts),
        switches=with_changes(switches(trajectory), rolled.changes),
        singularities=singularities(trajectory),
        unreachable=unreachable_shapes(formation),
        motion=motion_table(trajectory, formation, scenario.ticks * scenario.dt),
        diverged=trajectory.diverged,
        safety_filter=Intervention.of(trajectory, scenario.safety_filter),
    )
    plan = None if planned is None else planned.result
    phases = rolled.phases if (scenario.faults or scenario.transitions) else ()
    receding = None if planned is None else planned.receding
    return RunResult(scenario, trajectory, error, summary, plan, phases, receding)

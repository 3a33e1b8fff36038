"""The run pipeline: scenario → simulate → check → summary, and writing the results."""

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from formation.control.collision import check_collisions
from formation.control.faults import check_faults, fault_events
from formation.control.formation import Formation
from formation.control.leader import LeaderMotion
from formation.control.modes import MODE_LABELS, Mode
from formation.control.phases import Event, LawChange, Phase, PhasedRun, simulate_phases
from formation.control.rollout import Backend, Simulator, Trajectory
from formation.control.shape import shape_errors
from formation.control.shape_change import desired_schedule
from formation.control.transitions import TransitionError, transition_events
from formation.planner import Planner, PlanResult
from formation.scenarios.errors import ScenarioError
from formation.scenarios.output import Command, write_folder, write_json
from formation.scenarios.schema import Scenario
from numpy.typing import NDArray

SINGULAR_THRESHOLD = 1e-3
"""|sin(γ1 − γ2)| below which an l–l follower is reported as near its singular configuration."""


@dataclass(frozen=True)
class PlanSummary:
    """The leader's plan: Ipopt's ``status`` in words, its ``iterations``, the solve and build
    times, the ``cost``, the plan's ``duration`` (s) and the dense path's ``clearance`` (m) from
    the grown discs."""

    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    cost: float
    duration: float
    clearance: float | None

    @classmethod
    def of(cls, result: PlanResult, build_time_s: float) -> "PlanSummary":
        return cls(
            result.status,
            result.iterations,
            result.solve_time_s,
            build_time_s,
            result.cost,
            result.duration,
            result.clearance,
        )


@dataclass(frozen=True)
class Simulation:
    """How the rollout ran: ``backend`` ``"c"`` or ``"casadi"``, its ``steps``, the rollout's
    own ``wall_time_s`` and, apart, the C ``compile_time_s`` (0 on a cache hit)."""

    backend: str
    steps: int
    wall_time_s: float
    compile_time_s: float


@dataclass(frozen=True)
class MinClearance:
    """Smallest gaps (m) at the samples, and the certified lower bound between them."""

    robot_robot: float | None
    robot_obstacle: float | None
    between_samples: float | None


@dataclass(frozen=True)
class Switch:
    """Robot ``robot`` changing its law at time ``t`` (``obstacle``: the one an l-obstacle law
    steers by, or None; ``leaders``: its new leaders when it changed graph: re-attached after
    a removal, or in a transition)."""

    t: float
    robot: str
    from_: str
    to: str
    obstacle: int | None
    leaders: list[str] | None = None


@dataclass(frozen=True)
class ContactEvent:
    t: float
    a: str
    b: str


@dataclass(frozen=True)
class Singularity:
    """An l–l follower entering |sin(γ1 − γ2)| < SINGULAR_THRESHOLD at time ``t``."""

    t: float
    robot: str
    sin_gap: float


@dataclass(frozen=True)
class Diverged:
    """Where a rollout that left sane bounds was stopped: time ``t``, the first ``robot`` out
    and why (see :mod:`formation.control.divergence`)."""

    t: float
    robot: str
    reason: str


@dataclass(frozen=True)
class Summary:
    """What ``summary.json`` holds (see the README)."""

    scenario: str
    robots: list[str]
    plan: PlanSummary | None
    simulate: Simulation
    final_shape_error: float
    min_clearance: MinClearance
    collisions: int
    contacts: list[ContactEvent] = field(default_factory=list)
    switches: list[Switch] = field(default_factory=list)
    singularities: list[Singularity] = field(default_factory=list)
    saturated_s: dict[str, float] = field(default_factory=dict)
    diverged: Diverged | None = None

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        for switch in data["switches"]:
            switch["from"] = switch.pop("from_")
        return data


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
    """A solved leader plan and the time spent building its NLP."""

    result: PlanResult
    build_time_s: float

    @property
    def summary(self) -> PlanSummary:
        return PlanSummary.of(self.result, self.build_time_s)


def plan_leader(
    scenario: Scenario, verbose: bool = False, progress: Callable[[str], None] | None = None
) -> PlanOutcome:
    """Plan the scenario's leader; raises planner.PlanError when no plan is found."""
    if scenario.planning is None:
        raise ScenarioError(scenario.source, "leader.goal", "the leader's motion is not planned")
    report = progress or (lambda _: None)
    mesh = scenario.planning.mesh
    report(f"planning the leader: {mesh.intervals} intervals of degree {mesh.degree}")
    start = time.perf_counter()
    planner = Planner(scenario.planning, verbose)
    build = time.perf_counter() - start
    result = planner.solve(scenario.planning)
    report(f"plan: {result.status} in {result.iterations} iterations, {result.solve_time_s:.3f} s")
    return PlanOutcome(result, build)


def _singularities(trajectory: Trajectory) -> list[Singularity]:
    gap = np.abs(trajectory.sin_gap)
    events = []
    for r, name in enumerate(trajectory.names):
        near = np.nan_to_num(gap[:, r], nan=np.inf) < SINGULAR_THRESHOLD
        entering = np.flatnonzero(near & ~np.concatenate([[False], near[:-1]]))
        events += [
            Singularity(float(trajectory.t[k]), name, float(trajectory.sin_gap[k, r]))
            for k in entering
        ]
    return sorted(events, key=lambda e: e.t)


def switches(trajectory: Trajectory) -> list[Switch]:
    """Every change of a robot's law (or of the obstacle it steers by), in time order."""
    events = []
    law, obstacle = trajectory.mode, trajectory.obstacle
    changed = (law[1:] != law[:-1]) | (obstacle[1:] != obstacle[:-1])
    for k, r in zip(*np.nonzero(changed), strict=True):
        target = int(obstacle[k + 1, r])
        events.append(
            Switch(
                float(trajectory.t[k + 1]),
                trajectory.names[r],
                Mode(law[k, r]).label,
                Mode(law[k + 1, r]).label,
                None if target < 0 else target,
            )
        )
    return sorted(events, key=lambda e: (e.t, e.robot))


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


def _report_build(simulator: Simulator, report: Callable[[str], None]) -> None:
    if simulator.fallback is not None:
        report(f"warning: {simulator.fallback}; rolling out on CasADi's virtual machine")
    elif simulator.compile_time_s > 0:
        report(f"compiled the rollout in {simulator.compile_time_s:.2f} s")


def _rollout(
    scenario: Scenario, motion: LeaderMotion, backend: Backend, report: Callable[[str], None]
) -> _Rolled:
    formation = scenario.formation
    desired = None
    if scenario.changes:
        desired = desired_schedule(formation, scenario.changes, scenario.dt, scenario.steps)
    initial = scenario.initial_poses()
    robots = len(formation.names)
    if scenario.faults or scenario.transitions:
        report(f"simulating {robots} robots for {scenario.steps} steps in phases")
        start = time.perf_counter()
        check_faults(formation, scenario.faults)
        motion, removals = fault_events(scenario.faults, motion, scenario.dt)
        events: list[Event] = [*removals]
        events += transition_events(
            scenario.transitions,
            motion,
            scenario.start[0],
            scenario.dt,
            scenario.steps,
            scenario.sensing_range,
        )
        try:
            run = simulate_phases(
                formation,
                motion,
                initial,
                scenario.dt,
                scenario.steps,
                events,
                scenario.robot.radius,
                desired,
                backend,
                scenario.obstacles,
                scenario.switching,
                scenario.safety,
                scenario.sensing,
            )
        except TransitionError as e:
            raise ScenarioError(scenario.source, f"transitions[{e.index}]", e.message) from None
        wall = time.perf_counter() - start - run.compile_time_s
        error = _phase_errors(formation, run)
        return _Rolled(run.trajectory, error, run.backend, wall, run.compile_time_s, run)
    simulator = Simulator(
        formation,
        backend,
        scenario.obstacles,
        scenario.switching,
        scenario.safety,
        scenario.sensing,
    )
    _report_build(simulator, report)
    report(f"simulating {robots} robots for {scenario.steps} steps ({simulator.backend})")
    start = time.perf_counter()
    trajectory = simulator.run(motion, initial, scenario.dt, scenario.steps, desired)
    wall = time.perf_counter() - start
    samples = len(trajectory.t)
    wanted = None if desired is None else np.concatenate([desired, desired[-1:]])[:samples]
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


def _with_changes(found: list[Switch], moves: Sequence[LawChange]) -> list[Switch]:
    moved = {(round(m.t, 9), m.robot) for m in moves}
    kept = [s for s in found if (round(s.t, 9), s.robot) not in moved]
    kept += [Switch(m.t, m.robot, m.old_law, m.new_law, None, list(m.leaders)) for m in moves]
    return sorted(kept, key=lambda e: (e.t, e.robot))


def saturated_time(
    trajectory: Trajectory, v_max: float | None, w_max: float | None
) -> dict[str, float]:
    """Per robot, the time (s) its ``v`` or ``ω`` sat at its limit (within 1e-9), each step
    counted by the control held at its start."""
    control = trajectory.control[:-1]
    at_limit = np.zeros(control.shape[:2], dtype=bool)
    for k, limit in enumerate((v_max, w_max)):
        if limit is not None:
            at_limit |= np.abs(control[..., k]) >= limit * (1 - 1e-9)
    steps = np.diff(trajectory.t)
    seconds = (at_limit * steps[:, None]).sum(axis=0)
    return {name: float(s) for name, s in zip(trajectory.names, seconds, strict=True)}


def run(
    scenario: Scenario,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
    backend: Backend = "auto",
) -> RunResult:
    """Plan the leader (if its goal is given), simulate the formation and check the result.
    Raises planner.PlanError when no plan is found."""
    report = progress or (lambda _: None)
    planned = None if scenario.planning is None else plan_leader(scenario, verbose, report)
    motion: LeaderMotion
    if planned is not None:
        motion = planned.result
    elif scenario.motion is not None:
        motion = scenario.motion
    else:
        raise ScenarioError(scenario.source, "leader", "no motion given or planned")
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
        switches=_with_changes(switches(trajectory), rolled.changes),
        singularities=_singularities(trajectory),
        saturated_s=saturated_time(trajectory, formation.v_max, formation.w_max),
        diverged=None
        if trajectory.diverged is None
        else Diverged(trajectory.diverged.t, trajectory.diverged.robot, trajectory.diverged.reason),
    )
    plan = None if planned is None else planned.result
    phases = () if rolled.phased is None else rolled.phased.phases
    return RunResult(scenario, trajectory, error, summary, plan, phases)


def _save_plan(path: Path, plan: PlanResult) -> None:
    np.savez(
        path,
        t=plan.t,
        state=plan.state,
        velocity=plan.velocity,
        tau=plan.tau,
        state_nodes=plan.state_nodes,
        input_nodes=plan.input_nodes,
    )


def write_plan(outcome: PlanOutcome, scenario: Scenario, out: Path, *, force: bool = False) -> None:
    """Write ``plan.npz`` and ``summary.json`` (``scenario`` and ``plan``) to ``out`` (see
    :func:`formation.scenarios.output.write_folder` for when an existing ``out`` is replaced)."""

    def write(folder: Path) -> None:
        _save_plan(folder / "plan.npz", outcome.result)
        summary = {"scenario": scenario.name, "plan": asdict(outcome.summary)}
        write_json(folder / "summary.json", summary)

    write_folder(out, write, Command.PLAN, force=force)


def write_run(
    result: RunResult,
    out: Path,
    figures: Callable[[RunResult, Path], None] | None = None,
    *,
    force: bool = False,
) -> None:
    """Write ``summary.json``, ``trajectory.npz`` (and ``plan.npz`` for a planned leader) and
    the figures to ``out``, all or nothing (see
    :func:`formation.scenarios.output.write_folder` for when an existing ``out`` is replaced)."""

    def write(staging: Path) -> None:
        trajectory = result.trajectory
        np.savez(
            staging / "trajectory.npz",
            t=trajectory.t,
            pose=trajectory.pose,
            control=trajectory.control,
            names=np.array(trajectory.names, dtype=np.str_),
            shape_error=result.shape_error,
            mode=trajectory.mode,
            mode_names=np.array(MODE_LABELS, dtype=np.str_),
            obstacle=trajectory.obstacle,
        )
        write_json(staging / "summary.json", result.summary.to_dict())
        if result.plan is not None:
            _save_plan(staging / "plan.npz", result.plan)
        if figures is not None:
            figures(result, staging)

    write_folder(out, write, Command.RUN, force=force)

"""What a run reports, as typed records: the ``summary.json`` of every run (see the README's
*Outputs*)."""

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from formation.control.analysis.collision import Clearance, Contact
from formation.control.analysis.shape import UnreachableShape
from formation.control.engine.divergence import Divergence
from formation.control.engine.trajectory import Trajectory
from formation.control.laws.barrier import SafetyFilter, Status
from formation.scenarios.spec.scenario import Scenario

if TYPE_CHECKING:  # a run of a given motion imports none of the planner's solving modules
    from formation.control.laws.tracking import Tracked
    from formation.planner.receding import RecedingPlan
    from formation.planner.result import PlanResult


def sample_time(t: float) -> float:
    """A sample's time without the float noise of summing steps (7.1000000000000005 s)."""
    return round(t, 9)


@dataclass(frozen=True)
class PlanSummary:
    """The leader's plan: the solver's ``status`` in words, its ``iterations``, the solve and build
    times, the ``cost``, the plan's ``duration`` (s), the ``clearance`` (m) of its collocation
    polynomials from the grown discs and walls (exact), of the first plan; the certified least
    clearance of the motion the leader executes (``executed_clearance``:
    :mod:`formation.planner.executed`; a leader with a rate or acceleration limits tracks its
    plans, :mod:`formation.control.laws.tracking`, and this is its held commands' motion over
    the run among the discs as they move, else the first plan's commands'), and how far the
    tracked motion strayed from the plans (``tracking_error_m``, its position, and
    ``tracking_error_rad``, its heading; None untracked); replanning, the number of
    re-solves, how many failed (their plan kept), their times (s) {``median``, ``max``}, and
    how wrong the leader's prediction of the discs turned out (m, the most by which a disc was
    away from where the last prediction had it at a re-solve); the ``solver`` that made the
    first plan."""

    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    cost: float
    duration: float
    clearance: float | None
    executed_clearance: float | None = None
    replans: int | None = None
    replan_failures: int | None = None
    replan_time_s: dict[str, float] | None = None
    prediction_error_max: float | None = None
    solver: str = "ipopt"
    """The solver that made the first plan: ``fatrop`` or ``ipopt``."""
    replan_braked: list[float] | None = None
    """When (s) re-solves found no plan, the leader braking along its last feasible one."""
    tracking_error_m: float | None = None
    tracking_error_rad: float | None = None
    leader_deviation_m: float | None = None
    """How far (m) the rolled-out leader got from the tracked motion (the safety filter moved
    it; None untracked)."""
    executed_clearance_holds: bool | None = None
    """Whether ``executed_clearance`` is the rolled-out leader's: false where it deviated by
    more than :data:`~formation.planner.executed.DEVIATION_M` (None untracked)."""

    @classmethod
    def of(
        cls,
        result: "PlanResult",
        build_time_s: float,
        receding: "RecedingPlan | None" = None,
        executed_clearance: float | None = None,
        tracked: "Tracked | None" = None,
    ) -> "PlanSummary":
        replans = failures = None
        braked: list[float] | None = None
        times: dict[str, float] | None = None
        wrong = None
        if receding is not None:
            from formation.planner.receding import median_max

            wrong = max(receding.prediction_errors, default=0.0)
            median, largest = median_max(receding.solve_times)
            replans, failures = receding.replans, receding.failures
            braked = [b.t for b in receding.braked]
            times = None if receding.replans == 0 else {"median": median, "max": largest}
        return cls(
            result.status,
            result.iterations,
            result.solve_time_s,
            build_time_s,
            result.cost,
            result.duration,
            result.clearance,
            executed_clearance,
            replans,
            failures,
            times,
            wrong,
            result.solver.value,
            braked,
            None if tracked is None else tracked.position_error,
            None if tracked is None else tracked.heading_error,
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
class Loop:
    """How the closed loop ran: every controller's ``rate_hz`` (None: continuous time, a new
    command every step), the command's hold ``tick_s`` (``1/rate``, or ``dt``), the RK4 step
    ``dt_s`` and the simulated ``duration_s``, as the scenario sets them."""

    rate_hz: float | None
    tick_s: float
    dt_s: float
    duration_s: float

    @classmethod
    def of(cls, scenario: Scenario) -> "Loop":
        tick = scenario.ticks * scenario.dt
        return cls(scenario.robot.rate, tick, scenario.dt, scenario.duration)


@dataclass(frozen=True)
class Limits:
    """Every robot's limits, as the scenario sets them (None: unlimited): how fast it may
    reverse ``v_min`` (``−v_max`` unless set) and drive ``v_max`` (m/s), turn ``w_max``
    (rad/s), and accelerate, ``a_max`` (m/s²) and ``alpha_max`` (rad/s²)."""

    v_min_m_per_s: float | None
    v_max_m_per_s: float | None
    w_max_rad_per_s: float | None
    a_max_m_per_s2: float | None
    alpha_max_rad_per_s2: float | None

    @classmethod
    def of(cls, scenario: Scenario) -> "Limits":
        robot = scenario.robot
        reverse = robot.v_min
        if reverse is None and robot.v_max is not None:
            reverse = -robot.v_max
        return cls(reverse, robot.v_max, robot.w_max, robot.a_max, robot.alpha_max)


@dataclass(frozen=True)
class Switch:
    """Robot ``robot`` changing its law at sample ``step`` (time ``t``; ``obstacle``: the one
    an l-obstacle law steers by, or None; ``leaders``: its new leaders when it changed graph:
    re-attached after a removal, or in a transition; ``over``: how long (s) a transition's step
    ramped its shape, longer than the transition's ``over`` where the leader's speed asked for
    it)."""

    step: int
    t: float
    robot: str
    from_: str
    to: str
    obstacle: int | None
    leaders: list[str] | None = None
    over: float | None = None


@dataclass(frozen=True)
class Singularity:
    """An l–l follower entering |sin(γ1 − γ2)| < SINGULAR_THRESHOLD at time ``t``."""

    t: float
    robot: str
    sin_gap: float


@dataclass(frozen=True)
class Motion:
    """How one robot moved, over the samples it was in the formation: its largest ``|v|``
    (m/s) and ``|ω|`` (rad/s), the time it reversed (``v`` below −0.01 m/s) and its smallest
    ``v``, its largest heading offset from the lead robot (rad, headings unwrapped: a full
    turn counts 2π), its path length over the lead robot's (None when the lead robot stays
    put), the time its ``v`` or ``ω`` sat at a limit (s), and its largest acceleration
    ``|Δv|/T`` (m/s²) and ``|Δω|/T`` (rad/s²), ``T`` the control tick."""

    max_abs_v: float
    max_abs_w: float
    reverse_s: float
    min_v: float
    max_heading_offset: float
    path_ratio: float | None
    saturated_s: float
    max_abs_a: float
    max_abs_alpha: float


@dataclass(frozen=True)
class Acted:
    """What one robot's safety filter did: at how many ``samples`` it changed the robot's
    command, the first and last time (``first_t``, ``last_t``, s), and its largest change
    (in the filter's measure ``sqrt(Δv² + (turn Δω)²)``) at time ``t`` (s): ``dv`` (m/s)
    and ``dw`` (rad/s), filtered minus the law's; and at how many samples it found no safe
    command and braked (``braking_samples``), first and last at ``braking_first_t`` and
    ``braking_last_t`` (s, None where it never did)."""

    samples: int
    first_t: float
    last_t: float
    t: float
    dv: float
    dw: float
    braking_samples: int = 0
    braking_first_t: float | None = None
    braking_last_t: float | None = None


@dataclass(frozen=True)
class Intervention:
    """What the robots' safety filters did: whether they ran (``enabled``), at how many
    ``samples`` one changed some robot's command and at how many one found no safe command
    and braked (``braking_samples``), the first and last time one changed a command
    (``first_t``, ``last_t``, s), and the largest change, in the filter's own measure
    ``sqrt(Δv² + (turn Δω)²)``: its ``robot``, time ``t`` (s), ``dv`` (m/s) and ``dw``
    (rad/s) (None where nothing changed, or the rollout did not record it); and ``robots``,
    each robot whose command a filter changed by name, what its filter did."""

    enabled: bool
    samples: int
    braking_samples: int
    first_t: float | None = None
    last_t: float | None = None
    robot: str | None = None
    t: float | None = None
    dv: float | None = None
    dw: float | None = None
    robots: dict[str, Acted] = field(default_factory=dict)

    @classmethod
    def of(cls, trajectory: Trajectory, barrier: SafetyFilter) -> "Intervention":
        if trajectory.filtered is None or trajectory.nominal is None:
            return cls(barrier.enabled, 0, 0)
        changed = trajectory.filtered != Status.NOMINAL
        rows = np.flatnonzero(changed.any(axis=1))
        braking = int(np.count_nonzero((trajectory.filtered == Status.BRAKING).any(axis=1)))
        if rows.size == 0:
            return cls(barrier.enabled, 0, braking)
        change = trajectory.control - trajectory.nominal
        measure = np.where(changed, np.hypot(change[..., 0], barrier.turn * change[..., 1]), -1.0)
        t = [sample_time(float(at)) for at in trajectory.t]
        robots = {}
        for robot in np.flatnonzero(changed.any(axis=0)):
            mine = np.flatnonzero(changed[:, robot])
            braked = np.flatnonzero(trajectory.filtered[:, robot] == Status.BRAKING)
            peak = int(np.argmax(measure[:, robot]))
            robots[trajectory.names[robot]] = Acted(
                int(mine.size),
                t[mine[0]],
                t[mine[-1]],
                t[peak],
                float(change[peak, robot, 0]),
                float(change[peak, robot, 1]),
                int(braked.size),
                t[braked[0]] if braked.size else None,
                t[braked[-1]] if braked.size else None,
            )
        k, i = (int(n) for n in np.unravel_index(int(np.argmax(measure)), changed.shape))
        return cls(
            barrier.enabled,
            int(rows.size),
            braking,
            t[rows[0]],
            t[rows[-1]],
            trajectory.names[i],
            t[k],
            float(change[k, i, 0]),
            float(change[k, i, 1]),
            robots,
        )

    def line(self) -> str:
        """What the run's summary says of it: off, on and never acting, or on whom it acted,
        its largest change and where it braked."""
        if not self.enabled:
            return "safety filter: off"
        if not self.robots:
            return "safety filter: on, acted on nobody"
        said = f"safety filter: on, acted on {', '.join(self.robots)} at {self.samples} samples"
        if self.robot is not None and self.dv is not None and self.dw is not None:
            said += (
                f"; largest change {self.robot} at {self.t:g} s"
                f" (dv {self.dv:+.3f} m/s, dw {self.dw:+.3f} rad/s)"
            )
        braked = [
            f"{name} {acted.braking_samples} samples, {acted.braking_first_t:g}"
            f" to {acted.braking_last_t:g} s"
            for name, acted in self.robots.items()
            if acted.braking_samples
        ]
        if braked:
            said += f"; no safe command, braked: {', '.join(braked)}"
        return said


@dataclass(frozen=True)
class Summary:
    """What ``summary.json`` holds (every key: docs/scenarios.md, *Outputs*)."""

    scenario: str
    robots: list[str]
    loop: Loop
    limits: Limits
    plan: PlanSummary | None
    simulate: Simulation
    final_shape_error: float
    min_clearance: Clearance
    collisions: int
    contacts: list[Contact] = field(default_factory=list)
    switches: list[Switch] = field(default_factory=list)
    singularities: list[Singularity] = field(default_factory=list)
    unreachable: list[UnreachableShape] = field(default_factory=list)
    motion: dict[str, Motion] = field(default_factory=dict)
    diverged: Divergence | None = None
    safety_filter: Intervention | None = None

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["switches"] = [
            {"from" if key == "from_" else key: value for key, value in switch.items()}
            for switch in data["switches"]
        ]
        return data

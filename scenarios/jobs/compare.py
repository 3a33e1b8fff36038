"""Optimal vs feedback: the centralized plan of all robots against planning the leader and
letting the followers' laws hold the formation, on the same task, timed in one run.

The task, for a V formation of R robots (every follower l–ψ on the leader): drive from the
leader at (0, 0, 0) to the formation translated by 8 m in 20 s, past a disc at (4, 0.6) of
radius 0.3. Feedback: the leader's plan (its margin the formation's half-width) and the rollout
of all robots, l–ψ followers switching near the disc. Centralized: every robot in one NLP
(``planner.team``), every pair at least 2 radius + margin apart, the shape in the cost."""

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from formation.control.analysis.collision import CollisionReport, check_collisions
from formation.control.analysis.shape import shape_errors
from formation.control.analysis.stability import nominal
from formation.control.engine.settings import LoopSettings
from formation.control.engine.simulator import Simulator
from formation.control.engine.trajectory import Trajectory
from formation.control.laws.switching import Switching
from formation.control.model.formation import Follower, Formation, LPsiLaw
from formation.control.model.modes import Mode
from formation.control.model.obstacles import Disc
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.team import KeepBearing, TeamPlan, TeamPlanner, TeamProblem

D, RADIUS, SPACING, BEARING = 0.3, 0.15, 1.0, 2.5
DURATION, DT, SHIFT = 20.0, 0.01, 8.0
OBSTACLE = Disc((4.0, 0.6), 0.3)
V_MAX, W_MAX, SEPARATION_MARGIN = 1.5, 2.0, 0.05
LEADER_MARGIN = 0.7
SWITCHING = Switching(distance=0.3, hysteresis=0.2)

INTERVALS = 30
"""The mesh both the centralized problem and the leader alone are planned on."""

DEFAULT_OUT = Path("runs") / "compare"
"""Where ``formation compare`` writes ``compare.json`` and ``compare.png`` without ``--out``."""


def v_formation(robots: int, d: float = D) -> Formation:
    """A V of l–ψ followers that all measure the leader R0: R1, R3, ... on its left arm and R2,
    R4, ... on its right, ``SPACING`` apart along the arms. (Chained, each following the one
    ahead, the arms amplify a disturbance towards their tips: past the disc the tips of a
    12-robot V came into contact.)"""
    followers = []
    for i in range(1, robots):
        side = 1 if i % 2 else -1
        rank = (i + 1) // 2
        followers.append(Follower(f"R{i}", LPsiLaw("R0", rank * SPACING, side * BEARING)))
    return Formation("R0", tuple(followers), d)


def at_shape(formation: Formation) -> np.ndarray:
    """Start poses with every follower at its shape, heading the leader's (at the origin)."""
    return nominal(formation)


@dataclass(frozen=True)
class Row:
    """One team size: the centralized solve (``centralized_s``, its NLP build apart), its
    status, minimum gap between robots (m) and largest shape error; the feedback pipeline's
    time (leader plan and rollout; building the plan's NLP and compiling the rollout apart),
    its minimum gap and final shape error; the ratio of the two solve times (``ratio``) and of
    the times with each side's one-off builds (``ratio_with_builds``: the team NLP of this
    size, against the feedback's builds: the leader's NLP, ``feedback_plan_build_s``, and the
    rollout's engine, ``feedback_engine_build_s``, both shared by every team size and measured
    once before the rows, so every row is charged them alike, whatever its place); and the one
    mesh both sides plan on."""

    robots: int
    centralized_s: float
    centralized_build_s: float
    centralized_status: str
    centralized_iterations: int
    centralized_min_gap_m: float
    centralized_shape_error: float
    centralized_final_shape_error: float
    feedback_s: float
    feedback_plan_s: float
    feedback_rollout_s: float
    feedback_build_s: float
    feedback_plan_build_s: float
    feedback_engine_build_s: float
    feedback_min_gap_m: float
    feedback_final_shape_error: float
    ratio: float
    ratio_with_builds: float
    intervals: int


def leader_problem(intervals: int = INTERVALS) -> PlanningProblem:
    """The leader's own problem, on ``intervals`` (the centralized problem's mesh)."""
    return PlanningProblem(
        start=(0.0, 0.0, 0.0),
        goal=(SHIFT, 0.0, 0.0),
        duration=DURATION,
        obstacles=(OBSTACLE,),
        robot_radius=RADIUS,
        margin=LEADER_MARGIN,
        v_max=V_MAX,
        w_max=W_MAX,
        mesh=Mesh(intervals=intervals),
    )


@dataclass(frozen=True)
class FeedbackBuilds:
    """The feedback side's one-off builds (s): the leader's NLP and its solver (one leader, one
    mesh for every team size) and the rollout's engine (compiled, or loaded from the cache:
    one for every formation). A process that has them built already pays, and measures, what
    reusing them costs."""

    plan_s: float
    engine_s: float

    @property
    def total_s(self) -> float:
        return self.plan_s + self.engine_s


def feedback_builds(intervals: int = INTERVALS) -> FeedbackBuilds:
    """Build what every feedback row uses, timing each part."""
    t0 = time.perf_counter()
    Planner(leader_problem(intervals))
    t1 = time.perf_counter()
    Simulator(v_formation(2), LoopSettings((OBSTACLE,), SWITCHING))
    return FeedbackBuilds(t1 - t0, time.perf_counter() - t1)


def feedback_run(
    formation: Formation, start: np.ndarray, intervals: int = INTERVALS
) -> tuple[float, float, float, Trajectory]:
    """The leader planned on ``intervals`` (the centralized problem's mesh), then the feedback
    rollout: ``(plan solve s, rollout s, NLP build + C compile s, trajectory)`` (the builds
    are shared by later calls in this process: see :func:`feedback_builds`)."""
    leader = leader_problem(intervals)
    t0 = time.perf_counter()
    planner = Planner(leader)
    simulator = Simulator(formation, LoopSettings((OBSTACLE,), SWITCHING))
    build = time.perf_counter() - t0
    plan = planner.solve(leader)
    t0 = time.perf_counter()
    trajectory = simulator.run(plan, start, DT, round(DURATION / DT))
    rollout = time.perf_counter() - t0
    return plan.solve_time_s, rollout, build, trajectory


def centralized_run(
    formation: Formation, start: np.ndarray, intervals: int, time_limit: float | None = None
) -> tuple[TeamPlan, Trajectory]:
    keep = tuple(
        KeepBearing(formation.index(f.law.leaders[0]), j + 1, *f.law.desired)
        for j, f in enumerate(formation.followers)
    )
    starts = tuple((float(x), float(y), float(th)) for x, y, th in start)
    problem = TeamProblem(
        starts=starts,
        goals=tuple((x + SHIFT, y, th) for x, y, th in starts),
        duration=DURATION,
        keep=keep,
        d=formation.d,
        obstacles=(OBSTACLE,),
        robot_radius=RADIUS,
        margin=SEPARATION_MARGIN,
        v_max=V_MAX,
        w_max=W_MAX,
        mesh=Mesh(intervals=intervals),
    )
    plan = TeamPlanner(problem, time_limit=time_limit).solve()
    t = np.arange(round(DURATION / DT) + 1, dtype=float) * DT
    robots = len(formation.names)
    trajectory = Trajectory(
        t=t,
        pose=plan.pose_at(t),
        control=plan.velocity_at(t),
        sin_gap=np.full((len(t), robots), np.nan),
        mode=np.full((len(t), robots), Mode.L_PSI),
        obstacle=np.full((len(t), robots), -1),
        names=formation.names,
    )
    return plan, trajectory


def compare(
    team_sizes: list[int],
    intervals: int = INTERVALS,
    progress: Callable[[str], None] | None = None,
) -> list[Row]:
    """One row per team size; raises planner.PlanError if a centralized solve fails and
    RuntimeError if a plan it returns is not collision-free."""
    report = progress or (lambda _: None)
    report("building the leader's NLP and loading the rollout engine")
    builds = feedback_builds(intervals)
    rows = []
    for robots in team_sizes:
        formation = v_formation(robots)
        start = at_shape(formation)
        report(f"{robots} robots: feedback (leader plan + rollout)")
        plan_s, rollout_s, _, feedback = feedback_run(formation, start, intervals)
        report(f"{robots} robots: centralized plan of every robot (may take a while)")
        team, central = centralized_run(formation, start, intervals)
        checked = check_collisions(central, RADIUS, (OBSTACLE,))
        if checked.contacts:
            first = checked.contacts[0]
            raise RuntimeError(f"the centralized plan collides: {first.a}, {first.b} at {first.t}")
        fed = check_collisions(feedback, RADIUS, (OBSTACLE,))
        central_errors = np.abs(shape_errors(formation, central))
        final = np.abs(shape_errors(formation, feedback)[-1]).max()
        feedback_s = plan_s + rollout_s
        rows.append(
            Row(
                robots=robots,
                centralized_s=team.solve_time_s,
                centralized_build_s=team.build_time_s,
                centralized_status=team.status,
                centralized_iterations=team.iterations,
                centralized_min_gap_m=min(
                    checked.clearance.robot_robot or np.inf,
                    checked.clearance.robot_obstacle or np.inf,
                ),
                centralized_shape_error=float(central_errors.max()),
                centralized_final_shape_error=float(central_errors[-1].max()),
                feedback_s=feedback_s,
                feedback_plan_s=plan_s,
                feedback_rollout_s=rollout_s,
                feedback_build_s=builds.total_s,
                feedback_plan_build_s=builds.plan_s,
                feedback_engine_build_s=builds.engine_s,
                feedback_min_gap_m=_least_gap(fed),
                feedback_final_shape_error=float(final),
                ratio=team.solve_time_s / feedback_s,
                ratio_with_builds=(team.solve_time_s + team.build_time_s)
                / (feedback_s + builds.total_s),
                intervals=intervals,
            )
        )
        report(
            f"{robots} robots: centralized {team.solve_time_s:.2f} s, feedback {feedback_s:.3f} s"
        )
    return rows


def compare_figure(rows: list[Row], path: Path) -> None:
    """Compute time against team size, log–log."""
    robots = [r.robots for r in rows]
    fig = Figure(figsize=(7, 5), layout="constrained")
    ax = fig.subplots()
    ax.loglog(robots, [r.centralized_s for r in rows], "o-", label="centralized: solve")
    ax.loglog(robots, [r.centralized_build_s for r in rows], "o:", label="centralized: build NLP")
    ax.loglog(robots, [r.feedback_s for r in rows], "s-", label="feedback: leader plan + rollout")
    ax.loglog(
        robots,
        [r.feedback_build_s for r in rows],
        "s:",
        label="feedback: build the leader's NLP and the rollout",
    )
    for r in rows:
        ax.annotate(
            f"{r.ratio:.0f}×" if r.ratio >= 10 else f"{r.ratio:.1f}×",
            (r.robots, r.centralized_s),
            textcoords="offset points",
            xytext=(-10, 10),
            ha="right",
            fontsize=8,
            annotation_clip=False,
            arrowprops={"arrowstyle": "-", "color": "0.5", "lw": 0.6},
        )
    ax.margins(x=0.08, y=0.25)  # room for the labels above the top points
    ax.set_xlabel("robots")
    ax.set_ylabel("compute time [s]")
    ax.set_xticks(robots, [str(n) for n in robots])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(alpha=0.3, which="both")
    ax.legend(title="N× beside a point: centralized solve / feedback", title_fontsize=8, fontsize=8)
    ax.set_title("Optimal vs feedback: planning every robot against the leader alone")
    fig.savefig(path, dpi=130)


def _least_gap(report: CollisionReport) -> float:
    """The smallest robot–robot or robot–obstacle gap (m; inf with neither)."""
    gaps = (report.clearance.robot_robot, report.clearance.robot_obstacle)
    return min((g for g in gaps if g is not None), default=float(np.inf))

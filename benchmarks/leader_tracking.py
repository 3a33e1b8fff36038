"""The lead robot tracking its plan at 50 Hz (``formation.control.laws.tracking``) against the
plan's commands driven open loop (held at each tick, rate-limited), on ``corridor_bend``, on
the planner's disc problem started from rest (``planner_speed.py``'s, a_max 2 m/s²,
alpha_max 8 rad/s², the leader's commands [0, 0] before the start) and on the replanning
``crossing_turn``. Per case: the plan's clearance (m, exact, of its polynomials), the least
gap of the open-loop motion and of the motion the rollout executes (m, sampled at dt from the
grown discs and walls), the certified clearance of the held commands' arcs (m) and the
tracking error (position m, heading rad); JSON."""

import argparse
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from results_file import report

from formation.control import Follower, Formation, LoopSettings, LPsiLaw
from formation.control.laws.tracking import Box, TrackedMotion, Tracking
from formation.control.model.leader import DrivenMotion, Driver, drive
from formation.control.model.obstacles import Disc
from formation.control.rollout import Body, rollout
from formation.planner import Mesh, Planner, PlanningProblem
from formation.planner.executed import certified_clearance, held_motion
from formation.scenarios import run
from formation.scenarios.spec.load import load_scenario

DT, RATE, A_MAX, ALPHA_MAX = 0.01, 50.0, 2.0, 8.0
DISC_PROBLEM = PlanningProblem(
    (0.0, 0.0, 0.0),
    (8.0, 0.0, 0.0),
    10.0,
    obstacles=(Disc((4.0, 0.1), 1.0),),
    robot_radius=0.3,
    v_min=-1.5,
    v_max=1.5,
    w_max=2.0,
    mesh=Mesh(intervals=50),
)


@dataclass(frozen=True, eq=False)
class Replayed:
    """Stage velocities given in full (a ``LeaderMotion``)."""

    stages: NDArray[np.float64]

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        return self.stages[:steps]


def least_gap(pose: NDArray[np.float64], problem: PlanningProblem, dt: float) -> float:
    """The least sampled gap (m) of ``pose`` (T, 3), every ``dt`` s, from the grown obstacles."""
    xy, t = pose[:, :2], np.arange(len(pose)) * dt
    gaps = [float((w.distance(xy) - problem.wall_clearance).min()) for w in problem.walls]
    gaps += [
        float((np.linalg.norm(xy - d.center_at(t), axis=1) - problem.grown_radius(d)).min())
        for d in problem.obstacles
    ]
    return min(gaps)


def scene(name: str) -> dict[str, Any]:
    scenario = load_scenario(name)
    result = run(scenario)
    problem, plan, summary = scenario.planning, result.plan, result.summary.plan
    assert problem is not None and plan is not None and summary is not None
    truth = replace(problem, obstacles=scenario.obstacles)
    robot = scenario.robot
    driven = DrivenMotion(plan, robot.rate, robot.a_max, robot.alpha_max)
    row: dict[str, Any] = {
        "plan_clearance_m": plan.clearance,
        "executed_gap_m": least_gap(result.trajectory.pose[:, 0], truth, scenario.dt),
        "executed_clearance_m": summary.executed_clearance,
        "tracking_error_m": summary.tracking_error_m,
        "tracking_error_rad": summary.tracking_error_rad,
    }
    if result.receding is None:
        stages = driven.stage_controls(scenario.dt, scenario.steps)
        open_loop = drive(stages, scenario.start[0], scenario.dt)
        row["open_loop_gap_m"] = least_gap(open_loop, truth, scenario.dt)
    return row


def _engine_leader(motion: Any, steps: int) -> NDArray[np.float64]:
    """The lead robot's poses as the engine rolls it out, a follower far behind."""
    formation = Formation("R1", (Follower("R2", LPsiLaw("R1", 1.5, math.pi)),), 0.2)
    start = [[0.0, 0.0, 0.0], [-1.5, 0.0, 0.0]]
    body = Body(0.3, A_MAX, ALPHA_MAX)
    rolled = rollout(
        formation, motion, start, DT, steps, settings=LoopSettings(rate=RATE), body=body
    )
    pose: NDArray[np.float64] = rolled.trajectory.pose[:, 0]
    return pose


def disc_from_rest() -> dict[str, Any]:
    plan = Planner(DISC_PROBLEM).solve()
    steps = round(DISC_PROBLEM.duration / DT)
    driver = Driver(DT, rate=RATE, a_max=A_MAX, alpha_max=ALPHA_MAX)
    driver.command = np.zeros(2)
    open_loop = _engine_leader(Replayed(driver.drive(plan.stage_controls(DT, steps))), steps)
    follow = Tracking((0.0, 0.0, 0.0), RATE, A_MAX, ALPHA_MAX, Box(-1.5, 1.5, 2.0), initial=(0, 0))
    record = TrackedMotion(plan, follow).run(DT, steps)
    executed = _engine_leader(record.motion, steps)
    held = record.motion
    certified = certified_clearance(
        held_motion(follow.start, held.commands, held.tick), DISC_PROBLEM
    )
    return {
        "plan_clearance_m": plan.clearance,
        "open_loop_gap_m": least_gap(open_loop, DISC_PROBLEM, DT),
        "executed_gap_m": least_gap(executed, DISC_PROBLEM, DT),
        "executed_clearance_m": certified,
        "tracking_error_m": record.position_error,
        "tracking_error_rad": record.heading_error,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    result = {
        "rate_hz": RATE,
        "corridor_bend": scene("corridor_bend"),
        "disc_from_rest": disc_from_rest(),
        "crossing_turn": scene("crossing_turn"),
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

"""The run pipeline: scenario → simulate → check → summary, and writing the results."""

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from control.clearance import clearance
from control.rollout import Trajectory, simulate
from control.shape import shape_errors
from scenarios.errors import ScenarioError
from scenarios.schema import Scenario

SINGULAR_THRESHOLD = 1e-3
"""|sin(γ1 − γ2)| below which an l–l follower is reported as near its singular configuration."""


@dataclass(frozen=True)
class Simulation:
    backend: str
    steps: int
    wall_time_s: float


@dataclass(frozen=True)
class MinClearance:
    robot_robot: float | None
    robot_obstacle: float | None


@dataclass(frozen=True)
class Singularity:
    """An l–l follower entering |sin(γ1 − γ2)| < SINGULAR_THRESHOLD at time ``t``."""

    t: float
    robot: str
    sin_gap: float


@dataclass(frozen=True)
class Summary:
    """What ``summary.json`` holds (see the README)."""

    scenario: str
    robots: list[str]
    plan: None
    simulate: Simulation
    final_shape_error: float
    min_clearance: MinClearance
    collisions: int
    switches: list[dict[str, Any]] = field(default_factory=list)
    singularities: list[Singularity] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class RunResult:
    """A finished run: the scenario, its trajectory, the shape errors ``(T, F, 2)`` and the
    summary."""

    scenario: Scenario
    trajectory: Trajectory
    shape_error: NDArray[np.float64]
    summary: Summary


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


def run(scenario: Scenario, progress: Callable[[str], None] | None = None) -> RunResult:
    """Simulate a scenario and check the result."""
    report = progress or (lambda _: None)
    report(f"simulating {len(scenario.formation.names)} robots for {scenario.steps} steps")
    start = time.perf_counter()
    trajectory = simulate(
        scenario.formation,
        scenario.motion,
        scenario.initial_poses(),
        scenario.dt,
        scenario.steps,
    )
    wall = time.perf_counter() - start
    error = shape_errors(scenario.formation, trajectory)
    gaps = clearance(trajectory.pose, scenario.robot.radius, scenario.obstacles)
    summary = Summary(
        scenario=scenario.name,
        robots=list(trajectory.names),
        plan=None,
        simulate=Simulation("casadi", scenario.steps, wall),
        final_shape_error=float(np.abs(error[-1]).max()) if error.size else 0.0,
        min_clearance=MinClearance(gaps.robot_robot, gaps.robot_obstacle),
        collisions=gaps.contacts,
        singularities=_singularities(trajectory),
    )
    return RunResult(scenario, trajectory, error, summary)


def write_run(
    result: RunResult, out: Path, figures: Callable[[RunResult, Path], None] | None = None
) -> None:
    """Write ``summary.json``, ``trajectory.npz`` and the figures to ``out``, all or nothing:
    into a temporary folder beside it that then replaces ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ScenarioError(str(out), "", "exists and is not a folder")
    parent = out.resolve().parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as e:
        raise ScenarioError(str(out), "", f"cannot write: {e.strerror}") from None
    try:
        trajectory = result.trajectory
        np.savez(
            staging / "trajectory.npz",
            t=trajectory.t,
            pose=trajectory.pose,
            control=trajectory.control,
            names=np.array(trajectory.names, dtype=np.str_),
            shape_error=result.shape_error,
        )
        text = json.dumps(result.summary.to_dict(), indent=2)
        (staging / "summary.json").write_text(text + "\n", encoding="utf-8")
        if figures is not None:
            figures(result, staging)
        if out.exists():
            shutil.rmtree(out)
        os.replace(staging, out)
    finally:
        if staging.exists():
            shutil.rmtree(staging)

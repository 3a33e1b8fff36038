"""Writing a run's results: ``summary.json``, ``trajectory.npz``, ``plan.npz`` and the figures,
into an output folder replaced all or nothing (:mod:`formation.scenarios.report.folders`)."""

from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation.control.model.modes import MODE_LABELS, Mode
from formation.control.model.obstacles import Disc
from formation.scenarios.jobs.pipeline import PlanOutcome, RunResult
from formation.scenarios.report.folders import Command, write_folder, write_json
from formation.scenarios.spec.scenario import Scenario

if TYPE_CHECKING:  # a run of a given motion imports none of the planner's solving modules
    from formation.planner.result import PlanResult


def _save_plan(path: Path, plan: "PlanResult") -> None:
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
    :func:`~formation.scenarios.report.folders.write_folder` for when an existing ``out`` is
    replaced)."""

    def write(folder: Path) -> None:
        _save_plan(folder / "plan.npz", outcome.result)
        summary = {"scenario": scenario.name, "plan": asdict(outcome.summary)}
        write_json(folder / "summary.json", summary)

    write_folder(out, write, Command.PLAN, force=force, scenario=scenario.name)


def obstacle_centers(obstacles: Sequence[Disc], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Every disc's centre at each sample, ``(T, O, 2)`` (moving discs move)."""
    centres = [o.center_at(t) for o in obstacles]
    return np.stack(centres, axis=1) if centres else np.zeros((len(t), 0, 2))


def write_run(
    result: RunResult,
    out: Path,
    figures: Callable[[RunResult, Path], None] | None = None,
    *,
    force: bool = False,
) -> None:
    """Write ``summary.json``, ``trajectory.npz`` (and ``plan.npz`` for a planned leader) and
    the figures to ``out``, all or nothing (see
    :func:`~formation.scenarios.report.folders.write_folder` for when an existing ``out`` is
    replaced)."""

    def write(staging: Path) -> None:
        trajectory = result.trajectory
        present = trajectory.mode != Mode.REMOVED
        np.savez(
            staging / "trajectory.npz",
            t=trajectory.t,
            pose=trajectory.pose,  # a removed robot stays where it stopped, as in the API
            control=trajectory.control,
            names=np.array(trajectory.names, dtype=np.str_),
            in_formation=present,
            shape_error=np.where(present[:, 1:, None], result.shape_error, 0.0),
            mode=trajectory.mode,
            mode_names=np.array(MODE_LABELS, dtype=np.str_),
            obstacle=trajectory.obstacle,
            obstacle_center=obstacle_centers(result.scenario.obstacles, trajectory.t),
        )
        write_json(staging / "summary.json", result.summary.to_dict())
        if result.plan is not None:
            _save_plan(staging / "plan.npz", result.plan)
        if figures is not None:
            figures(result, staging)

    write_folder(out, write, Command.RUN, force=force, scenario=result.scenario.name)

"""What the planned leader observes when it replans: its own pose, integrated as the rollout
drives it (tracking the plans in force so far at its rate, within its acceleration limits),
and the discs as it predicts them from their measured centres; never their true future."""

import bisect
import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from formation.control.model.leader import DrivenMotion, Driver, LeaderMotion, drive
from formation.planner.prediction import Predicted, Predictor
from formation.scenarios.spec.scenario import Scenario

if TYPE_CHECKING:  # only a planned leader imports them
    from formation.control.laws.tracking import Tracked, Tracker, Tracking
    from formation.planner.receding import Observation, RecedingPlan


def driven(scenario: Scenario, motion: LeaderMotion) -> DrivenMotion:
    """``motion`` as the scenario's lead robot drives it: at its rate, within its limits."""
    robot = scenario.robot
    return DrivenMotion(motion, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max)


def tracking(scenario: Scenario) -> "Tracking | None":
    """How the scenario's planned lead robot tracks its plan
    (:mod:`formation.control.laws.tracking`): at its rate, within its acceleration limits and
    the plan's velocity bounds; None for a robot without a rate or acceleration limits (it
    drives the plan's commands exactly) or an unplanned one."""
    robot, problem = scenario.robot, scenario.planning
    if problem is None or (robot.rate is None and robot.a_max is None and robot.alpha_max is None):
        return None
    from formation.control.laws.tracking import Box, Tracking

    inf = math.inf
    box = Box(
        problem.v_min,
        inf if problem.v_max is None else problem.v_max,
        inf if problem.w_max is None else problem.w_max,
    )
    x, y, theta = (float(v) for v in scenario.start[0])
    return Tracking((x, y, theta), robot.rate, robot.a_max, robot.alpha_max, box)


def in_force_from(plans: "RecedingPlan", t: float) -> "RecedingPlan":
    """``plans`` from the one in force at ``t`` (s) on: the same poses and velocities at ``t``
    and after, each read from the same plan, without a pass over every plan before (a leader
    replanning at 10 Hz has hundreds by the end of its run)."""
    first = max(bisect.bisect_right(plans.starts, t) - 1, 0)
    if first == 0:
        return plans
    return replace(plans, plans=plans.plans[first:], starts=plans.starts[first:])


@dataclass(frozen=True)
class Piece:
    """Steps a replanning leader drives against the plans it knew then: ``steps`` from step
    ``first``, the first ``known`` plans made."""

    first: int
    steps: int
    known: int


def known_pieces(scenario: Scenario, receding: "RecedingPlan") -> list[Piece]:
    """The pieces of ``scenario``'s run: each re-solve's plan from its time on."""
    dt, steps = scenario.dt, scenario.steps
    ends = [min(max(round(t / dt), 0), steps) for t in receding.starts[1:]] + [steps]
    pieces, done = [], 0
    for i, end in enumerate(ends):
        pieces.append(Piece(done, max(end - done, 0), i + 1))
        done = max(done, end)
    return pieces


def piece_reference(receding: "RecedingPlan", piece: Piece, dt: float) -> "RecedingPlan":
    """What the leader tracks over ``piece`` (steps of ``dt``): the plans it knew, from the
    one in force at its first step on."""
    known = receding
    if piece.known < len(receding.plans):  # (every plan known: no copy to make)
        known = replace(
            receding, plans=receding.plans[: piece.known], starts=receding.starts[: piece.known]
        )
    return in_force_from(known, piece.first * dt)


class DrivenLeader:
    """An :data:`~formation.planner.receding.Observer` for ``scenario``'s leader, called at
    increasing times: each call drives the steps since the last (the plans in force before
    then never change) as the robot does and integrates the leader on; its tracker's drives
    are kept, for :meth:`tracked`."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        robot = scenario.robot
        self.driver = Driver(
            scenario.dt, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max
        )
        follow = tracking(scenario)
        self.tracker: Tracker | None = None if follow is None else follow.tracker(scenario.dt)
        self.predictor = Predictor(scenario.obstacles, scenario.prediction)
        self.step = 0
        self.pose = np.array(scenario.start[0], dtype=float)
        self.last: Predicted = self.predictor.predict(0.0, self.pose)
        self.driven: list[Piece] = []
        self.commands: list[NDArray[np.float64]] = [np.empty((0, 2))]
        self.poses: list[NDArray[np.float64]] = [self.pose[None]]
        self.states: list[Tracker] = [] if self.tracker is None else [copy.copy(self.tracker)]
        """The tracker as it was after each of ``driven`` (and before the first): a shallow
        copy holds it, its driving replacing its arrays, never writing into them."""

    def __call__(self, t: float, so_far: "RecedingPlan") -> "Observation":
        from formation.planner.receding import Observation

        dt = self.scenario.dt
        step = max(round(t / dt), self.step)
        if step > self.step:
            piece = Piece(self.step, step - self.step, len(so_far.plans))
            if self.tracker is not None:
                self._track(piece, piece_reference(so_far, piece, dt))
            else:
                new = np.arange(self.step, step)[:, None] * dt + np.array([0.0, 0.5, 1.0]) * dt
                known = in_force_from(so_far, self.step * dt)
                wanted = known.velocity_at(new.ravel()).reshape(-1, 3, 2)
                self.pose = drive(self.driver.drive(wanted), self.pose, dt)[-1]
            self.step = step
        now = self.step * dt  # the sample the pose is at: the new plan is in force from it
        error = self.last.error(self.scenario.obstacles, now)
        self.last = self.predictor.predict(now, self.pose)
        x, y, theta = (float(v) for v in self.pose)
        return Observation((x, y, theta), self.last.discs, error, now)

    def _track(self, piece: Piece, reference: "RecedingPlan") -> None:
        assert self.tracker is not None
        commands, poses = self.tracker.drive(reference, piece.steps)
        self.driven.append(piece)
        self.commands.append(commands)
        self.poses.append(poses)
        self.states.append(copy.copy(self.tracker))
        self.pose = poses[-1]

    def tracked(self, receding: "RecedingPlan", pieces: Sequence[Piece]) -> "Tracked | None":
        """The leader tracking ``pieces`` of ``receding`` to the end, as
        :func:`~formation.control.laws.tracking.track` tracks them: as far as this observer's
        drives were the pieces' own (a re-solve that failed while the leader braked drove
        part of one), those drives (the same calls, so the same numbers), the rest driven on
        from the tracker as it was then. None where it does not track."""
        from formation.control.laws.tracking import Tracked
        from formation.control.model.leader import HeldMotion

        if not self.states:
            return None
        moving = [p for p in pieces if p.steps > 0]
        same = 0
        while same < min(len(moving), len(self.driven)) and moving[same] == self.driven[same]:
            same += 1
        tracker = copy.copy(self.states[same])
        commands, poses = self.commands[: same + 1], self.poses[: same + 1]
        for piece in moving[same:]:
            decided, driven = tracker.drive(
                piece_reference(receding, piece, tracker.dt), piece.steps
            )
            commands.append(decided)
            poses.append(driven)
        held = HeldMotion(np.concatenate(commands), tracker.ticks, tracker.dt)
        return Tracked(held, np.concatenate(poses), tracker.position_error, tracker.heading_error)

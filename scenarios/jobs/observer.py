"""What the planned leader observes when it replans: its own pose, integrated as the rollout
drives it (at its rate, within its acceleration limits) along the plans in force so far, and
the discs as it predicts them from their measured centres; never their true future."""

import numpy as np

from formation.control.model.leader import DrivenMotion, Driver, LeaderMotion, drive
from formation.planner.prediction import Predicted, Predictor
from formation.planner.receding import Observation, RecedingPlan
from formation.scenarios.spec.scenario import Scenario


def driven(scenario: Scenario, motion: LeaderMotion) -> DrivenMotion:
    """``motion`` as the scenario's lead robot drives it: at its rate, within its limits."""
    robot = scenario.robot
    return DrivenMotion(motion, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max)


class DrivenLeader:
    """An :data:`~formation.planner.receding.Observer` for ``scenario``'s leader, called at
    increasing times: each call drives the steps since the last (the plans in force before
    then never change) as the robot does and integrates the leader on."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        robot = scenario.robot
        self.driver = Driver(
            scenario.dt, rate=robot.rate, a_max=robot.a_max, alpha_max=robot.alpha_max
        )
        self.predictor = Predictor(scenario.obstacles, scenario.prediction)
        self.step = 0
        self.pose = np.array(scenario.start[0], dtype=float)
        self.last: Predicted = self.predictor.predict(0.0, self.pose)

    def __call__(self, t: float, so_far: RecedingPlan) -> Observation:
        dt = self.scenario.dt
        step = max(round(t / dt), self.step)
        if step > self.step:
            new = np.arange(self.step, step)[:, None] * dt + np.array([0.0, 0.5, 1.0]) * dt
            wanted = so_far.velocity_at(new.ravel()).reshape(-1, 3, 2)
            self.pose = drive(self.driver.drive(wanted), self.pose, dt)[-1]
            self.step = step
        error = self.last.error(self.scenario.obstacles, t)
        self.last = self.predictor.predict(t, self.pose)
        x, y, theta = (float(v) for v in self.pose)
        return Observation((x, y, theta), self.last.discs, error)

"""The robot models the planner moves: the kinematic unicycle (inputs v, ω) and the dynamic
unicycle (states include v, ω; inputs are accelerations a, α)."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.model.unicycle import unicycle_rhs
from formation.planner.problem import PlanningProblem


@dataclass(frozen=True)
class Model:
    """``states``/``inputs`` sizes; the pose is ``state[:3]``. ``rest_at_ends`` pins the
    velocity states to zero at start and goal. Each state's rate depends on the inputs and on
    the states before it in ``solve_order`` only (a chain of integrators into the unicycle),
    so the collocation equations solve for the states in that order, one pass
    (:func:`~formation.planner.transcription.point_states`). ``bounded_states`` are those with
    bounds (the velocity states)."""

    name: str
    states: int
    inputs: int
    rest_at_ends: bool
    solve_order: tuple[int, ...]
    bounded_states: tuple[int, ...]

    def rhs(self, x: ca.SX, u: ca.SX) -> ca.SX:
        if self.states == 3:
            return unicycle_rhs(x, u)
        return ca.vertcat(unicycle_rhs(x[:3], x[3:5]), u)

    def running_cost(self, x: ca.SX, u: ca.SX) -> ca.SX:
        return ca.sumsqr(u)

    def bounds(
        self, problem: PlanningProblem
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(state_lower, state_upper, input_lower, input_upper)``."""
        v_hi = np.inf if problem.v_max is None else problem.v_max
        w_hi = np.inf if problem.w_max is None else problem.w_max
        velocity_lo, velocity_hi = np.array([problem.v_min, -w_hi]), np.array([v_hi, w_hi])
        pose_lo, pose_hi = np.full(3, -np.inf), np.full(3, np.inf)
        if self.states == 3:
            return pose_lo, pose_hi, velocity_lo, velocity_hi
        free = np.full(2, np.inf)
        return (
            np.concatenate([pose_lo, velocity_lo]),
            np.concatenate([pose_hi, velocity_hi]),
            -free,
            free,
        )

    @property
    def velocity_is_input(self) -> bool:
        """Whether ``[v, ω]`` are the inputs (the kinematic model), not states ``3:5``."""
        return self.states == 3

    def velocity(self, x: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``[v, ω]`` from states ``(..., states)`` and inputs ``(..., inputs)``."""
        return u if self.velocity_is_input else x[..., 3:5]


KINEMATIC = Model(
    "velocity", states=3, inputs=2, rest_at_ends=False, solve_order=(2, 0, 1), bounded_states=()
)
DYNAMIC = Model(
    "effort",
    states=5,
    inputs=2,
    rest_at_ends=True,
    solve_order=(3, 4, 2, 0, 1),
    bounded_states=(3, 4),
)


def model_for(problem: PlanningProblem) -> Model:
    return KINEMATIC if problem.cost == "velocity" else DYNAMIC

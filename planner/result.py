"""The immutable result of a plan: the mesh, the collocation polynomials for dense evaluation,
and the solver's account."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.planner.models import Model
from formation.planner.polynomials import evaluate
from formation.planner.solvers import Solver


@dataclass(frozen=True)
class PlanResult:
    """A solved plan.

    ``t`` (N+1,) mesh times; ``state`` (N+1, nx) there, the pose first; ``velocity`` (N+1, 2)
    the leader's ``[v, ω]`` there. ``tau`` (d+1,) the collocation points on [0, 1] with 0
    first, ``state_nodes`` (N, d+1, nx) the state polynomial's values at them in each interval,
    ``input_nodes`` (N, d, nu) the inputs at the collocation points. ``duration`` the final
    time; ``cost`` the objective; ``status`` the solver's status in words, ``solver`` which
    solved it; ``clearance`` the
    smallest gap (m) between the planned path and the grown discs and walls, the exact minimum
    of its collocation polynomials (None without obstacles);
    ``model`` the robot model planned (velocity or effort cost); ``command_range`` (2, 2) the
    planned ``[[v_lo, v_hi], [ω_lo, ω_hi]]``, the exact extrema of its polynomials over every
    interval, within the bounds (:mod:`formation.planner.limits`). A failed solve raises
    PlanError, so every result is a success."""

    t: NDArray[np.float64]
    state: NDArray[np.float64]
    velocity: NDArray[np.float64]
    tau: NDArray[np.float64]
    state_nodes: NDArray[np.float64]
    input_nodes: NDArray[np.float64]
    duration: float
    cost: float
    status: str
    iterations: int
    solve_time_s: float
    clearance: float | None
    model: Model
    solution: NDArray[np.float64]
    multipliers_x: NDArray[np.float64]
    multipliers_g: NDArray[np.float64]
    command_range: NDArray[np.float64] | None = None
    solver: Solver = Solver.IPOPT

    @property
    def intervals(self) -> int:
        return len(self.t) - 1

    def state_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """States ``(len(t), nx)`` on the collocation polynomials (held beyond the horizon)."""
        return evaluate(self.tau, self.state_nodes, t, self.duration)

    def input_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Inputs ``(len(t), nu)`` on the input polynomials through the collocation points."""
        return evaluate(self.tau[1:], self.input_nodes, t, self.duration)

    def velocity_at(self, t: ArrayLike) -> NDArray[np.float64]:
        """The leader's ``[v, ω]`` ``(len(t), 2)``; zero after the final time."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        if self.model.velocity_is_input:  # the states not evaluated
            source = self.input_at(times)
        else:
            source = self.model.velocity(self.state_at(times), self.input_at(times))
        return np.where((times > self.duration * (1 + 1e-12))[:, None], 0.0, source)

    def pose_at(self, t: ArrayLike) -> NDArray[np.float64]:
        return self.state_at(t)[:, :3]

    def stage_controls(self, dt: float, steps: int) -> NDArray[np.float64]:
        """The leader's ``[v, ω]`` at the RK4 stage times: the rollout's ``LeaderMotion``."""
        starts = np.arange(steps) * dt
        times = (starts[:, None] + np.array([0.0, 0.5, 1.0]) * dt).ravel()
        return self.velocity_at(times).reshape(steps, 3, 2)

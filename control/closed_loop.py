"""The symbolic closed loop of a formation's structure: every robot a unicycle, the followers'
controls computed at every RK4 stage in topological order of the formation graph, each leader's
velocity fed to its followers, l–ψ followers switching to l–l near obstacles.

The structure (graph, laws, number of obstacles, whether followers switch) is symbolic; every
number (shapes, gains, d, limits, obstacle positions and sizes, thresholds, dt) is a runtime
input, so one built closed loop serves every formation with the same structure."""

from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from control.formation import Formation, LLaw, LObstacleLaw, LPsiLaw
from control.ll import ll_control, ll_obstacle_control
from control.lpsi import lpsi_control
from control.obstacles import Disc
from control.switching import Switching, transition
from control.unicycle import unicycle_rhs

NO_LIMIT = 1e300
"""Stands for an absent actuator limit (finite, so generated C needs no infinity)."""
OPTIONS = {"cse": True}


def _column(items: list[ca.SX]) -> ca.SX:
    return ca.vertcat(*items) if items else ca.SX(0, 1)


class ClosedLoop:
    """The closed loop of a formation among ``obstacles``, with ``switching`` or without.

    The rolled-out ``state`` stacks every robot's pose (3R), then for each switching follower
    its mode (0: l–ψ, j + 1: l–l on obstacle j) and the leader distance it holds in l–l (2S).
    Functions take, in this order: the state, the leader's velocity ``[v, ω]`` (2, or 6 for the
    three RK4 stage times), the followers' ``desired`` shapes (2F), the ``params`` vector (see
    :meth:`params`), and for a step its length ``h`` (s). They return the next state (steps
    only), every robot's ``[v, ω]`` (2R), the l–l determinants sin(γ1 − γ2) (R, 0 for other
    laws) and the switching followers' modes in effect (S)."""

    def __init__(
        self,
        formation: Formation,
        obstacles: Sequence[Disc] = (),
        switching: Switching | None = None,
    ) -> None:
        self.formation = formation
        self.obstacles = tuple(obstacles)
        self.switching = switching
        self.robots = len(formation.names)
        self.followers = len(formation.followers)
        on = switching is not None and bool(self.obstacles)
        self.switchable = tuple(
            j for j, f in enumerate(formation.followers) if on and isinstance(f.law, LPsiLaw)
        )
        self.n_state = 3 * self.robots + 2 * len(self.switchable)
        self._param_slices = self._layout()
        self._shared = 2 + 2 + 3 * len(self.obstacles)
        self.n_params = self._shared + sum(stop - start for start, stop in self._param_slices)
        self.controls = self._controls_function()
        self.step = self._step_function()

    def _layout(self) -> list[tuple[int, int]]:
        slices, start = [], 4 + 3 * len(self.obstacles)
        for f in self.formation.followers:
            size = 6 if isinstance(f.law, LObstacleLaw) else 3
            slices.append((start, start + size))
            start += size
        return slices

    def params(self) -> NDArray[np.float64]:
        """``[v_max, w_max, distance, exit distance, (x, y, radius) per obstacle]``, then per
        follower ``[d, α1, α2]`` (and ``[x, y, radius]`` of its obstacle for l-obstacle).
        Switching's held clearance is the second desired value of l-obstacle mode."""
        fm, sw = self.formation, self.switching
        values = [
            NO_LIMIT if fm.v_max is None else fm.v_max,
            NO_LIMIT if fm.w_max is None else fm.w_max,
            0.0 if sw is None else sw.distance,
            0.0 if sw is None else sw.exit_distance,
        ]
        for o in self.obstacles:
            values += [*o.center, o.radius]
        for f in fm.followers:
            values += [fm.d, *f.gains]
            if isinstance(f.law, LObstacleLaw):
                values += [*f.law.obstacle.center, f.law.obstacle.radius]
        return np.asarray(values, dtype=float)

    def desired(self) -> NDArray[np.float64]:
        """The followers' desired shapes ``(F, 2)`` as given by their laws."""
        shapes = [f.law.desired for f in self.formation.followers]
        return np.array(shapes, dtype=float).reshape(-1, 2)

    def initial_state(self, poses: ArrayLike) -> NDArray[np.float64]:
        """The state of ``poses`` (R, 3), every switching follower in l–ψ."""
        pose = np.asarray(poses, dtype=float).reshape(self.robots, 3)
        held = [self.formation.followers[j].law.desired[0] for j in self.switchable]
        modes = np.zeros(len(self.switchable))
        return np.concatenate([pose.ravel(), modes, np.asarray(held, dtype=float)])

    def split_state(self, state: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """``(pose (..., R, 3), modes (..., S))`` of states ``(..., n_state)``."""
        lead = state.shape[:-1]
        pose = state[..., : 3 * self.robots].reshape(*lead, self.robots, 3)
        s = len(self.switchable)
        return pose, state[..., 3 * self.robots : 3 * self.robots + s]

    def _switch(
        self, state: ca.SX, desired: ca.SX, params: ca.SX
    ) -> tuple[list[ca.SX], list[ca.SX]]:
        """The modes and held distances in effect this step."""
        fm, r, s = self.formation, self.robots, len(self.switchable)
        obstacles = [params[4 + 3 * i : 7 + 3 * i] for i in range(len(self.obstacles))]
        modes, holds = [], []
        for k, j in enumerate(self.switchable):
            law = fm.followers[j].law
            lead = fm.index(law.leaders[0])
            d = params[self._param_slices[j][0]]
            mode, hold = transition(
                state[3 * r + k],
                state[3 * r + s + k],
                state[3 * (j + 1) : 3 * (j + 2)],
                state[3 * lead : 3 * lead + 3],
                desired[2 * j : 2 * j + 2],
                d,
                params[2:4],
                obstacles,
            )
            modes.append(mode)
            holds.append(hold)
        return modes, holds

    def _control_exprs(
        self,
        pose: ca.SX,
        modes: list[ca.SX],
        holds: list[ca.SX],
        lead: ca.SX,
        desired: ca.SX,
        params: ca.SX,
    ) -> tuple[ca.SX, ca.SX]:
        fm = self.formation
        poses = [pose[3 * i : 3 * i + 3] for i in range(self.robots)]
        velocity: dict[int, ca.SX] = {0: lead}
        sin_gap = [ca.SX(0.0) for _ in range(self.robots)]
        v_max, w_max = params[0], params[1]
        clearance = 0.0 if self.switching is None else self.switching.held_clearance
        for j in fm.order:
            f, me = fm.followers[j], j + 1
            start, stop = self._param_slices[j]
            gains = params[start : start + 3]
            wanted = desired[2 * j : 2 * j + 2]
            law = f.law
            if isinstance(law, LPsiLaw):
                lead_i = fm.index(law.leader)
                u = lpsi_control(poses[me], poses[lead_i], velocity[lead_i], wanted, gains)
                if j in self.switchable:
                    k = self.switchable.index(j)
                    for i in range(len(self.obstacles)):
                        obstacle = params[4 + 3 * i : 7 + 3 * i]
                        held = ca.vertcat(holds[k], clearance)
                        u_obstacle, gap = ll_obstacle_control(
                            poses[me], poses[lead_i], velocity[lead_i], obstacle, held, gains
                        )
                        u = ca.if_else(modes[k] == i + 1, u_obstacle, u)
                        sin_gap[me] = ca.if_else(modes[k] == i + 1, gap, sin_gap[me])
            elif isinstance(law, LLaw):
                a, b = (fm.index(n) for n in law.leaders)
                u, sin_gap[me] = ll_control(
                    poses[me], poses[a], velocity[a], poses[b], velocity[b], wanted, gains
                )
            else:
                lead_i = fm.index(law.leader)
                obstacle = params[start + 3 : stop]
                u, sin_gap[me] = ll_obstacle_control(
                    poses[me], poses[lead_i], velocity[lead_i], obstacle, wanted, gains
                )
            velocity[me] = ca.vertcat(
                ca.fmax(-v_max, ca.fmin(v_max, u[0])), ca.fmax(-w_max, ca.fmin(w_max, u[1]))
            )
        controls = ca.vertcat(*(velocity[i] for i in range(self.robots)))
        return controls, ca.vertcat(*sin_gap)

    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        return (
            ca.SX.sym("state", self.n_state),
            ca.SX.sym("desired", 2 * self.followers),
            ca.SX.sym("params", self.n_params),
        )

    def _rhs(self, pose: ca.SX, controls: ca.SX) -> ca.SX:
        return ca.vertcat(
            *(
                unicycle_rhs(pose[3 * i : 3 * i + 3], controls[2 * i : 2 * i + 2])
                for i in range(self.robots)
            )
        )

    def _controls_function(self) -> ca.Function:
        state, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 2)
        modes, holds = self._switch(state, desired, params)
        pose = state[: 3 * self.robots]
        controls, sin_gap = self._control_exprs(pose, modes, holds, lead, desired, params)
        return ca.Function(
            "formation_controls",
            [state, lead, desired, params],
            [controls, sin_gap, _column(modes)],
            ["state", "leader_velocity", "desired", "params"],
            ["velocity", "sin_gap", "modes"],
            OPTIONS,
        )

    def _step_function(self) -> ca.Function:
        state, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 6)
        h = ca.SX.sym("h")
        modes, holds = self._switch(state, desired, params)
        pose = state[: 3 * self.robots]
        stage_lead = [lead[0:2], lead[2:4], lead[2:4], lead[4:6]]
        stage_offset = [0.0, 0.5, 0.5, 1.0]
        first, first_gap = self._control_exprs(pose, modes, holds, stage_lead[0], desired, params)
        slopes = [self._rhs(pose, first)]
        for k in range(1, 4):
            x = pose + stage_offset[k] * h * slopes[-1]
            controls, _ = self._control_exprs(x, modes, holds, stage_lead[k], desired, params)
            slopes.append(self._rhs(x, controls))
        k1, k2, k3, k4 = slopes
        nxt = ca.vertcat(pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), *modes, *holds)
        return ca.Function(
            "formation_step",
            [state, lead, desired, params, h],
            [nxt, first, first_gap, _column(modes)],
            ["state", "leader_velocity", "desired", "params", "h"],
            ["next_state", "velocity", "sin_gap", "modes"],
            OPTIONS,
        )

    def rollout_function(self, steps: int) -> ca.Function:
        """``(state0, leader_velocity (6, steps), desired (2F, steps), params, h) -> (states
        (n_state, steps) after each step, velocity, sin_gap and modes at the start of each
        step)``, one CasADi call (the virtual machine's rollout)."""
        return self.step.mapaccum("formation_rollout", steps)

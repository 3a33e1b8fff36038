"""The closed-loop rollout: every robot a unicycle, the followers' controls computed at every
RK4 stage in topological order of the formation graph, each leader's velocity fed to its
followers. The structure (graph and laws) is symbolic; every number (shapes, gains, d, limits,
dt) is a runtime input, so one built rollout serves every formation with the same graph."""

from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from control.compiler import CompilerError
from control.crollout import CompiledRollout
from control.formation import Formation, LLaw, LObstacleLaw, LPsiLaw
from control.leader import LeaderMotion
from control.ll import ll_control, ll_obstacle_control
from control.lpsi import lpsi_control
from control.unicycle import unicycle_rhs

NO_LIMIT = 1e300
"""Stands for an absent actuator limit (finite, so generated C needs no infinity)."""


@dataclass(frozen=True)
class Trajectory:
    """A rollout sampled at ``t`` (T,): ``pose`` (T, R, 3) as [x, y, θ], ``control`` (T, R, 2)
    as [v, ω], ``sin_gap`` (T, R) the l–l determinant sin(γ1 − γ2) (NaN for other laws),
    robots ``names`` (R,) with the leader first."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    control: NDArray[np.float64]
    sin_gap: NDArray[np.float64]
    names: tuple[str, ...]


class ClosedLoop:
    """The symbolic closed loop of a formation's structure.

    Inputs of every function, in this order: ``pose`` (3R) of all robots stacked, the leader's
    velocity ``[v, ω]`` (2, or 6 for the three RK4 stage times), the followers' ``desired``
    shapes (2F), the ``params`` vector (see :meth:`params`), and for steps the step ``h`` (s).
    """

    def __init__(self, formation: Formation) -> None:
        self.formation = formation
        self.robots = len(formation.names)
        self.followers = len(formation.followers)
        self._param_slices = self._layout()
        self.n_params = 2 + sum(stop - start for start, stop in self._param_slices)
        self.controls = self._controls_function()
        self.step = self._step_function()

    def _layout(self) -> list[tuple[int, int]]:
        slices, start = [], 2
        for f in self.formation.followers:
            size = 6 if isinstance(f.law, LObstacleLaw) else 3
            slices.append((start, start + size))
            start += size
        return slices

    def params(self) -> NDArray[np.float64]:
        """The numbers of the formation: ``[v_max, w_max]`` then per follower
        ``[d, α1, α2]`` (and ``[x, y, radius]`` of the obstacle for l-obstacle)."""
        fm = self.formation
        values = [
            NO_LIMIT if fm.v_max is None else fm.v_max,
            NO_LIMIT if fm.w_max is None else fm.w_max,
        ]
        for f in fm.followers:
            values += [fm.d, *f.gains]
            if isinstance(f.law, LObstacleLaw):
                values += [*f.law.obstacle.center, f.law.obstacle.radius]
        return np.asarray(values, dtype=float)

    def desired(self) -> NDArray[np.float64]:
        """The followers' desired shapes ``(F, 2)`` as given by their laws."""
        return np.array([f.law.desired for f in self.formation.followers], dtype=float).reshape(
            -1, 2
        )

    def _control_exprs(
        self, pose: ca.SX, lead: ca.SX, desired: ca.SX, params: ca.SX
    ) -> tuple[ca.SX, ca.SX]:
        fm = self.formation
        poses = [pose[3 * i : 3 * i + 3] for i in range(self.robots)]
        velocity: dict[int, ca.SX] = {0: lead}
        sin_gap = [ca.SX(0.0) for _ in range(self.robots)]
        v_max, w_max = params[0], params[1]
        for j in fm.order:
            f = fm.followers[j]
            me = j + 1
            start, stop = self._param_slices[j]
            gains = params[start : start + 3]
            wanted = desired[2 * j : 2 * j + 2]
            law = f.law
            if isinstance(law, LPsiLaw):
                lead_i = fm.index(law.leader)
                u = lpsi_control(poses[me], poses[lead_i], velocity[lead_i], wanted, gains)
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
            ca.SX.sym("pose", 3 * self.robots),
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
        pose, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 2)
        controls, sin_gap = self._control_exprs(pose, lead, desired, params)
        return ca.Function(
            "formation_controls",
            [pose, lead, desired, params],
            [controls, sin_gap],
            ["pose", "leader_velocity", "desired", "params"],
            ["velocity", "sin_gap"],
            {"cse": True},
        )

    def _step_function(self) -> ca.Function:
        pose, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 6)
        h = ca.SX.sym("h")
        stage_lead = [lead[0:2], lead[2:4], lead[2:4], lead[4:6]]
        stage_offset = [0.0, 0.5, 0.5, 1.0]
        first_controls, first_gap = self._control_exprs(pose, stage_lead[0], desired, params)
        slopes = [self._rhs(pose, first_controls)]
        for k in range(1, 4):
            x = pose + stage_offset[k] * h * slopes[-1]
            controls, _ = self._control_exprs(x, stage_lead[k], desired, params)
            slopes.append(self._rhs(x, controls))
        k1, k2, k3, k4 = slopes
        nxt = pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function(
            "formation_step",
            [pose, lead, desired, params, h],
            [nxt, first_controls, first_gap],
            ["pose", "leader_velocity", "desired", "params", "h"],
            ["next_pose", "velocity", "sin_gap"],
            {"cse": True},
        )

    def rollout_function(self, steps: int) -> ca.Function:
        """``(pose0, leader_velocity (6, steps), desired (2F, steps), params, h) ->
        (poses (3R, steps) after each step, velocity (2R, steps) and sin_gap (R, steps) at the
        start of each step)``, one CasADi call."""
        return self.step.mapaccum("formation_rollout", steps)


Backend = Literal["auto", "c", "casadi"]


class Simulator:
    """Rolls out one formation structure, by generated C (``backend="c"``), by CasADi's virtual
    machine (``"casadi"``), or by C where a compiler works and the VM otherwise (``"auto"``).
    ``backend`` tells which runs; ``compile_time_s`` what building the C took (0 on a cache
    hit); ``fallback`` why ``auto`` fell back to the VM (None otherwise)."""

    def __init__(self, formation: Formation, backend: Backend = "auto") -> None:
        self.loop = ClosedLoop(formation)
        self.compiled: CompiledRollout | None = None
        self.fallback: str | None = None
        self.compile_time_s = 0.0
        if backend != "casadi":
            try:
                self.compiled = CompiledRollout(
                    self.loop.step, self.loop.controls, self.loop.robots
                )
                self.compile_time_s = self.compiled.build.compile_time_s
            except CompilerError as e:
                if backend == "c":
                    raise
                self.fallback = str(e)
        self.backend = "c" if self.compiled is not None else "casadi"

    def run(
        self,
        motion: LeaderMotion,
        initial: ArrayLike,
        dt: float,
        steps: int,
        desired: ArrayLike | None = None,
    ) -> Trajectory:
        """Roll out ``steps`` RK4 steps of ``dt`` seconds from ``initial`` poses (R, 3), the
        leader driven by ``motion``; ``desired`` shapes (F, 2), or (steps, F, 2) to change them
        in time (by default the laws' own)."""
        loop = self.loop
        pose0 = np.asarray(initial, dtype=float).reshape(loop.robots, 3)
        lead = motion.stage_controls(dt, steps)
        wanted = loop.desired() if desired is None else np.asarray(desired, dtype=float)
        params = loop.params()
        if self.compiled is not None:
            pose, control, sin_gap = self.compiled.run(pose0, lead, wanted, params, dt)
        else:
            pose, control, sin_gap = self._vm(pose0, lead, wanted, params, dt, steps)
        has_gap = np.array(
            [False] + [not isinstance(f.law, LPsiLaw) for f in loop.formation.followers]
        )
        sin_gap[:, ~has_gap] = np.nan
        return Trajectory(
            t=np.arange(steps + 1, dtype=float) * dt,
            pose=pose,
            control=control,
            sin_gap=sin_gap,
            names=loop.formation.names,
        )

    def _vm(
        self,
        pose0: NDArray[np.float64],
        lead: NDArray[np.float64],
        wanted: NDArray[np.float64],
        params: NDArray[np.float64],
        dt: float,
        steps: int,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        loop = self.loop
        wanted = np.broadcast_to(wanted, (steps, loop.followers, 2))
        poses, controls, gaps = loop.rollout_function(steps)(
            pose0.ravel(), lead.reshape(steps, 6).T, wanted.reshape(steps, -1).T, params, dt
        )
        last_controls, last_gap = loop.controls(
            poses[:, -1], lead[-1, 2], wanted[-1].ravel(), params
        )
        pose = np.concatenate([pose0[None], np.asarray(poses).T.reshape(steps, loop.robots, 3)])
        control = np.concatenate([np.asarray(controls).T, np.asarray(last_controls).T])
        sin_gap = np.concatenate([np.asarray(gaps).T, np.asarray(last_gap).T])
        return pose, control.reshape(steps + 1, loop.robots, 2), sin_gap


def simulate(
    formation: Formation,
    motion: LeaderMotion,
    initial: ArrayLike,
    dt: float,
    steps: int,
    desired: ArrayLike | None = None,
    backend: Backend = "auto",
) -> Trajectory:
    """One rollout of ``formation`` (see :meth:`Simulator.run`); build a :class:`Simulator`
    to roll the same structure out many times."""
    return Simulator(formation, backend).run(motion, initial, dt, steps, desired)

"""Rolling a formation out: the generated-C or virtual-machine backend of its closed loop, and
the resulting trajectory."""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from control.closed_loop import ClosedLoop
from control.compiler import CompilerError
from control.crollout import CompiledRollout
from control.formation import Formation
from control.leader import LeaderMotion
from control.obstacles import Disc
from control.switching import LAWS, Switching

Backend = Literal["auto", "c", "casadi"]


@dataclass(frozen=True)
class Trajectory:
    """A rollout sampled at ``t`` (T,): ``pose`` (T, R, 3) as [x, y, θ], ``control`` (T, R, 2)
    as [v, ω], ``sin_gap`` (T, R) the l–l determinant sin(γ1 − γ2) (NaN where no l–l law
    runs), ``mode`` (T, R) the law each robot runs (an index into ``control.switching.LAWS``:
    leader, l-psi, l-l, l-obstacle), ``obstacle`` (T, R) the scenario obstacle a switched
    follower's l–l law uses (−1 otherwise), robots ``names`` (R,) with the leader first."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    control: NDArray[np.float64]
    sin_gap: NDArray[np.float64]
    mode: NDArray[np.int64]
    obstacle: NDArray[np.int64]
    names: tuple[str, ...]


class Simulator:
    """Rolls out one formation structure, by generated C (``backend="c"``), by CasADi's virtual
    machine (``"casadi"``), or by C where a compiler works and the VM otherwise (``"auto"``).
    ``backend`` tells which runs; ``compile_time_s`` what building the C took (0 on a cache
    hit); ``fallback`` why ``auto`` fell back to the VM (None otherwise)."""

    def __init__(
        self,
        formation: Formation,
        backend: Backend = "auto",
        obstacles: Sequence[Disc] = (),
        switching: Switching | None = None,
    ) -> None:
        self.loop = ClosedLoop(formation, obstacles, switching)
        self.compiled: CompiledRollout | None = None
        self.fallback: str | None = None
        self.compile_time_s = 0.0
        if backend != "casadi":
            try:
                self.compiled = CompiledRollout(self.loop.step, self.loop.controls)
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
        state0 = loop.initial_state(initial)
        lead = motion.stage_controls(dt, steps)
        wanted = loop.desired() if desired is None else np.asarray(desired, dtype=float)
        params = loop.params()
        if self.compiled is not None:
            state, control, sin_gap, modes = self.compiled.run(state0, lead, wanted, params, dt)
        else:
            state, control, sin_gap, modes = self._vm(state0, lead, wanted, params, dt, steps)
        pose, _ = loop.split_state(state)
        mode, obstacle = self._laws(modes)
        sin_gap = np.where(mode >= LAWS.index("l-l"), sin_gap, np.nan)
        return Trajectory(
            t=np.arange(steps + 1, dtype=float) * dt,
            pose=pose,
            control=control.reshape(steps + 1, loop.robots, 2),
            sin_gap=sin_gap,
            mode=mode,
            obstacle=obstacle,
            names=loop.formation.names,
        )

    def _laws(self, modes: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Per sample and robot, the law code and the obstacle index from the switching
        followers' ``modes`` (T, S)."""
        loop = self.loop
        static = [LAWS.index("leader"), *(LAWS.index(f.law.kind) for f in loop.formation.followers)]
        samples = modes.shape[0]
        mode = np.tile(np.array(static, dtype=np.int64), (samples, 1))
        obstacle = np.full((samples, loop.robots), -1, dtype=np.int64)
        for k, j in enumerate(loop.switchable):
            switched = modes[:, k] > 0.5
            mode[switched, j + 1] = LAWS.index("l-obstacle")
            obstacle[:, j + 1] = np.where(switched, np.rint(modes[:, k]).astype(np.int64) - 1, -1)
        return mode, obstacle

    def _vm(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        wanted: NDArray[np.float64],
        params: NDArray[np.float64],
        dt: float,
        steps: int,
    ) -> tuple[NDArray[np.float64], ...]:
        loop = self.loop
        wanted = np.broadcast_to(wanted, (steps, loop.followers, 2))
        states, controls, gaps, modes = loop.rollout_function(steps)(
            state0, lead.reshape(steps, 6).T, wanted.reshape(steps, -1).T, params, dt
        )
        last = loop.controls(states[:, -1], lead[-1, 2], wanted[-1].ravel(), params)
        state = np.concatenate([state0[None], np.asarray(states).T])
        rest = [
            np.concatenate([np.asarray(a).T.reshape(steps, -1), np.asarray(b).T.reshape(1, -1)])
            for a, b in zip((controls, gaps, modes), last, strict=True)
        ]
        return (state, *rest)


def simulate(
    formation: Formation,
    motion: LeaderMotion,
    initial: ArrayLike,
    dt: float,
    steps: int,
    desired: ArrayLike | None = None,
    backend: Backend = "auto",
    obstacles: Sequence[Disc] = (),
    switching: Switching | None = None,
) -> Trajectory:
    """One rollout of ``formation`` (see :meth:`Simulator.run`); build a :class:`Simulator`
    to roll the same structure out many times."""
    simulator = Simulator(formation, backend, obstacles, switching)
    return simulator.run(motion, initial, dt, steps, desired)

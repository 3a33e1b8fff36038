"""Rolling a formation out: the generated-C or virtual-machine backend of its closed loop, and
the resulting trajectory."""

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from formation.control.engine.closed_loop import ClosedLoop
from formation.control.engine.compiler import CompilerError
from formation.control.engine.crollout import CompiledRollout
from formation.control.engine.divergence import Divergence, find_divergence
from formation.control.engine.settings import LoopSettings
from formation.control.model.formation import Formation
from formation.control.model.leader import LeaderMotion
from formation.control.model.modes import Mode
from numpy.typing import ArrayLike, NDArray

Backend = Literal["auto", "c", "casadi"]
AUTO_COMPILE_MAX_ROBOTS = 200
"""The largest formation that ``backend="auto"`` compiles: a larger one's generated C takes
gcc minutes (about 0.1 s a robot), so ``auto`` rolls it out on CasADi's VM at once."""


@dataclass(frozen=True)
class Trajectory:
    """A rollout sampled at ``t`` (T,): ``pose`` (T, R, 3) as [x, y, θ], ``control`` (T, R, 2)
    as [v, ω], ``sin_gap`` (T, R) the l–l determinant sin(γ1 − γ2) (NaN where no l–l law
    runs), ``mode`` (T, R) the law each robot runs (a :class:`formation.control.model.modes.Mode`:
    leader, l-psi, l-l, l-obstacle, hold), ``obstacle`` (T, R) the scenario obstacle a switched
    follower's l–l law uses (−1 otherwise), robots ``names`` (R,) with the leader first.
    ``diverged`` says where a rollout that left sane bounds was stopped (the arrays end at the
    last sample before it), None for one that ran to the end."""

    t: NDArray[np.float64]
    pose: NDArray[np.float64]
    control: NDArray[np.float64]
    sin_gap: NDArray[np.float64]
    mode: NDArray[np.int64]
    obstacle: NDArray[np.int64]
    names: tuple[str, ...]
    diverged: Divergence | None = None

    def until(self, samples: int) -> "Trajectory":
        """The first ``samples`` samples."""
        return Trajectory(
            t=self.t[:samples],
            pose=self.pose[:samples],
            control=self.control[:samples],
            sin_gap=self.sin_gap[:samples],
            mode=self.mode[:samples],
            obstacle=self.obstacle[:samples],
            names=self.names,
            diverged=self.diverged,
        )


def stopped_at_divergence(
    trajectory: Trajectory, active: NDArray[np.bool_] | None = None
) -> Trajectory:
    """``trajectory`` ending before the first sample out of sane bounds, with ``diverged`` set
    (itself if none is)."""
    found = find_divergence(
        trajectory.t, trajectory.pose, trajectory.control, trajectory.names, active
    )
    if found is None:
        return trajectory
    cut = replace(trajectory, diverged=found)
    return cut.until(max(found.step, 1))


class Simulator:
    """Rolls out one formation structure, by generated C (``backend="c"``), by CasADi's virtual
    machine (``"casadi"``), or by C where a compiler works and the VM otherwise (``"auto"``).
    ``backend`` tells which runs; ``compile_time_s`` what building the C took (0 on a cache
    hit); ``fallback`` why ``auto`` fell back to the VM (None otherwise). ``switching``,
    ``safety``, ``sensing`` and ``inline`` as in :class:`control.closed_loop.ClosedLoop`."""

    def __init__(
        self,
        formation: Formation,
        settings: LoopSettings = LoopSettings(),
        *,
        backend: Backend = "auto",
        inline: bool | None = None,
    ) -> None:
        self.loop = ClosedLoop(formation, settings, inline=inline)
        sensing = settings.sensing
        self.compiled: CompiledRollout | None = None
        self.fallback: str | None = None
        self.compile_time_s = 0.0
        robots = len(formation.names)
        if backend == "auto" and robots > AUTO_COMPILE_MAX_ROBOTS:
            backend = "casadi"
            self.fallback = (
                f"{robots} robots: compiling a formation of more than "
                f"{AUTO_COMPILE_MAX_ROBOTS} takes minutes"
            )
        if backend != "casadi":
            controls = None if sensing is not None else self.loop.controls
            try:
                self.compiled = CompiledRollout(self.loop.step, controls)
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
        sampling = None
        if loop.sensing is not None:
            noise = loop.sensing.noise(steps + 1, loop.followers).reshape(steps + 1, -1)
            prior = np.tile(lead[0, 0], loop.robots)
            sampling = (noise, loop.sensing.delay, loop.sensing.window, prior)
        if self.compiled is not None:
            outputs = self.compiled.run(state0, lead, wanted, params, dt, sampling)
        elif sampling is not None:
            outputs = self._vm_sampled(state0, lead, wanted, params, dt, sampling)
        else:
            outputs = self._vm(state0, lead, wanted, params, dt, steps)
        state, control, sin_gap, modes = outputs
        pose = loop.split_state(state)
        mode, obstacle = self._laws(modes)
        two_leaders = (mode == Mode.L_L) | (mode == Mode.L_OBSTACLE)
        sin_gap = np.where(two_leaders, sin_gap, np.nan)
        trajectory = Trajectory(
            t=np.arange(steps + 1, dtype=float) * dt,
            pose=pose,
            control=control.reshape(steps + 1, loop.robots, 2),
            sin_gap=sin_gap,
            mode=mode,
            obstacle=obstacle,
            names=loop.formation.names,
        )
        return stopped_at_divergence(trajectory)

    def _laws(self, modes: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Per sample and robot, the law code and the obstacle index from the switching
        followers' ``modes`` (T, S)."""
        loop = self.loop
        static = [Mode.LEADER, *(Mode.from_label(f.law.kind) for f in loop.formation.followers)]
        samples = modes.shape[0]
        mode = np.tile(np.array(static, dtype=np.int64), (samples, 1))
        obstacle = np.full((samples, loop.robots), -1, dtype=np.int64)
        switchable, stoppable, guarded = loop.flag_layout()
        for k, j in enumerate(switchable):
            switched = modes[:, k] > 0.5
            mode[switched, j + 1] = Mode.L_OBSTACLE
            obstacle[:, j + 1] = np.where(switched, np.rint(modes[:, k]).astype(np.int64) - 1, -1)
        first = len(switchable) + len(stoppable)
        for k, j in enumerate(guarded):
            mode[modes[:, first + k] > 0.5, j + 1] = Mode.L_PSI
        for k, j in enumerate(stoppable):
            held = modes[:, len(switchable) + k] > 0.5
            mode[held, j + 1] = Mode.HOLD
            obstacle[held, j + 1] = -1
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

    def _vm_sampled(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        wanted: NDArray[np.float64],
        params: NDArray[np.float64],
        dt: float,
        sampling: tuple[NDArray[np.float64], int, int, NDArray[np.float64]],
    ) -> tuple[NDArray[np.float64], ...]:
        """The sampled rollout step by step on the VM, as ``sampled_driver.c`` does it."""
        loop, steps = self.loop, lead.shape[0]
        noise, delay, window, prior = sampling
        wanted = np.broadcast_to(wanted, (steps, loop.followers, 2)).reshape(steps, -1)
        stages = lead.reshape(steps, 6)
        last = np.tile(lead[-1, 2], 3)
        step = loop.step
        state = np.empty((steps + 1, loop.n_state))
        outputs = [np.empty((steps + 1, int(step.numel_out(i)))) for i in (1, 2, 3)]
        state[0] = state0
        for k in range(steps + 1):
            m = max(k - delay, 0)
            e = max(m - window, 0)
            heard = outputs[0][m] if delay > 0 and k - delay >= 0 else prior
            result = step(
                state[k],
                state[m, : 3 * loop.robots],
                state[e, : 3 * loop.robots],
                heard,
                noise[k],
                noise[max(k - window, 0)],
                (m - e) * dt,
                stages[k] if k < steps else last,
                wanted[min(k, steps - 1)],
                params,
                dt,
            )
            if k < steps:
                state[k + 1] = np.asarray(result[0]).ravel()
            for out, value in zip(outputs, result[1:], strict=True):
                out[k] = np.asarray(value).ravel()
        return (state, *outputs)


def simulate(
    formation: Formation,
    motion: LeaderMotion,
    initial: ArrayLike,
    dt: float,
    steps: int,
    *,
    desired: ArrayLike | None = None,
    settings: LoopSettings = LoopSettings(),
    backend: Backend = "auto",
) -> Trajectory:
    """One rollout of ``formation`` (see :meth:`Simulator.run`); build a :class:`Simulator`
    to roll the same structure out many times."""
    simulator = Simulator(formation, settings, backend=backend)
    return simulator.run(motion, initial, dt, steps, desired)

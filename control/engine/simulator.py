"""Rolling a formation out: the formation as data (:mod:`.layout`) run by the engine compiled
once per machine (:mod:`.binding`), or by the same kernels on CasADi's VM (:mod:`.vm`)."""

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation.control.engine.binding import CompiledEngine, Records, Rollout, Sampling, Start
from formation.control.engine.boundary import check_steps
from formation.control.engine.compiler import CompilerError, usable_cache
from formation.control.engine.divergence import Divergence, Insane
from formation.control.engine.kernels import KernelSet
from formation.control.engine.layout import FormationData, formation_data, obstacle_rows
from formation.control.engine.settings import LoopSettings
from formation.control.engine.trajectory import Trajectory, cut_at, stopped_at_divergence
from formation.control.engine.vm import VirtualMachine
from formation.control.laws.barrier import FilterParam
from formation.control.laws.follower import Kind, configs
from formation.control.laws.sensing import Sensing
from formation.control.laws.slots import DESIRED, OBSTACLE, Decision
from formation.control.model.formation import Formation
from formation.control.model.leader import LeaderMotion
from formation.control.model.modes import Mode

Backend = Literal["auto", "c", "casadi"]


@functools.cache
def kernel_set() -> KernelSet:
    """The kernels, built once per process."""
    return KernelSet()


@functools.cache
def compiled_engine(cache: Path) -> CompiledEngine:
    """The engine of the compile cache ``cache``, loaded (or built) once per process."""
    return CompiledEngine()


@dataclass(frozen=True)
class BatchRun:
    """One rollout of a batch: its start poses (R, 3) and, where given, its desired shapes
    ((F, 2) or (steps, F, 2)), gains (F, 2) as ``[α1, α2]``, noise seed and obstacles ((O, 6)
    or (steps, O, 6) rows, as :func:`~formation.control.engine.layout.obstacle_row`); the
    formation's own otherwise."""

    initial: ArrayLike
    desired: ArrayLike | None = None
    gains: ArrayLike | None = None
    seed: int | None = None
    obstacles: ArrayLike | None = None


def records(data: FormationData) -> Records:
    """What a rollout of ``data`` can make beside poses, commands and modes: l–l determinants
    and obstacle indices only where a follower has two leaders or switches, the safety
    filter's records only with it on."""
    every = configs()
    runs = [every[int(k)] for k in set(data.kernel.tolist())]
    return Records(
        sin_gap=any(c.kind in (Kind.L_L, Kind.L_OBSTACLE) or c.switch for c in runs),
        obstacle=any(c.switch for c in runs),
        filter=bool(data.filter[FilterParam.ENABLED] > 0.5),
    )


def with_rates(desired: ArrayLike) -> NDArray[np.float64]:
    """Desired shapes ``(..., F, 2)`` with zero rates, as ``(..., F, 4)``; shapes given with
    their rates ``(..., F, 4)`` as they are."""
    shapes = np.asarray(desired, dtype=float)
    if shapes.shape[-1] == DESIRED:
        return shapes
    return np.concatenate([shapes, np.zeros_like(shapes)], axis=-1)


class Simulator:
    """Rolls out one formation among ``settings``, by the compiled engine (``backend="c"``), by
    CasADi's virtual machine (``"casadi"``), or by C where a compiler works and the VM
    otherwise (``"auto"``). ``backend`` tells which runs; ``compile_time_s`` what building the
    engine took here (0 once it is built: it serves every formation); ``fallback`` why
    ``auto`` fell back to the VM (None otherwise)."""

    def __init__(
        self,
        formation: Formation,
        settings: LoopSettings = LoopSettings(),
        *,
        backend: Backend = "auto",
    ) -> None:
        self.formation = formation
        self.settings = settings
        self.data: FormationData = formation_data(formation, settings)
        laws = np.array([f.law.desired for f in formation.followers], dtype=float)
        self.laws = with_rates(laws.reshape(-1, 2))
        """The laws' own shapes, with zero rates ``(F, 4)``."""
        self.engine: CompiledEngine | None = None
        self.fallback: str | None = None
        self.compile_time_s = 0.0
        self._vm: VirtualMachine | None = None
        if backend != "casadi":
            cache = usable_cache()
            built = compiled_engine.cache_info().currsize
            try:
                self.engine = compiled_engine(cache)
            except CompilerError as e:
                if backend == "c":
                    raise
                self.fallback = str(e)
            else:
                if compiled_engine.cache_info().currsize > built:
                    self.compile_time_s = self.engine.build.compile_time_s
        self.backend = "c" if self.engine is not None else "casadi"

    def run(
        self,
        motion: LeaderMotion,
        initial: ArrayLike,
        dt: float,
        steps: int,
        desired: ArrayLike | None = None,
        obstacles: ArrayLike | None = None,
        *,
        start_time: float = 0.0,
        command: ArrayLike | None = None,
        decisions: ArrayLike | None = None,
        obstacles_before: ArrayLike | None = None,
    ) -> Trajectory:
        """Roll out ``steps`` RK4 steps of ``dt`` seconds from ``initial`` poses (R, 3), the
        leader driven by ``motion``; ``desired`` shapes (F, 2), or (steps, F, 2) to change them
        in time, each step's held (by default the laws' own), or with their rates fed forward
        ``(steps, F, 4)`` as ``[a, b, ȧ, ḃ]`` at each step's start (the shape is then
        followed along its rate within the step); ``obstacles`` (O, 6) or (steps, O, 6) as
        :func:`~formation.control.engine.layout.obstacle_row`, where the followers see them at
        each step (by default the settings' obstacles, moving discs where they are at each step
        from ``start_time``); ``command`` (R, 2) the ``[v, ω]`` each robot applied just
        before the start, from which acceleration limits move (by default none: the first
        command is free); ``decisions`` (F, ``data.memory``) the followers' memory at the start
        (by default fresh; ``command`` overrides its applied command), as a rollout's
        :attr:`Trajectory.decisions` gives it back at its end; ``obstacles_before`` (O, 6) the
        obstacles a step before the start, whence the safety filter measures the discs'
        velocities at the first step (by default none: they are taken as standing then)."""
        check_steps(dt, steps)
        lead = np.asarray(motion.stage_controls(dt, steps), dtype=float).reshape(steps, 6)
        variant = BatchRun(initial, desired, obstacles=obstacles)
        data = self.data
        if decisions is not None:
            data = replace(data, decisions=_memory(decisions, data.decisions.shape))
        if obstacles_before is not None:
            rows = np.asarray(obstacles_before, dtype=float).reshape(-1, OBSTACLE)
            data = replace(data, obstacle_before=rows)
        if command is not None:
            applied = np.asarray(command, dtype=float).reshape(data.robots, 2)
            decisions = np.array(data.decisions)
            if len(applied) > 1:  # followers, whose memory holds the applied command
                decisions[:, Decision.APPLIED_V : Decision.APPLIED_W + 1] = applied[1:]
            data = replace(data, decisions=decisions, leader_command=np.array(applied[0]))
        sampling = self.sampling(lead, dt, steps)
        return self._run(data, lead, dt, steps, variant, sampling, start_time)

    def run_batch(
        self, motion: LeaderMotion, dt: float, steps: int, variants: Sequence["BatchRun"]
    ) -> list[Trajectory]:
        """One rollout of each of ``variants`` of this formation (its start, shapes, gains,
        noise seed, obstacles: by default the settings', moving discs moving), the leader
        driven by ``motion``: the formation's data is edited between rollouts, nothing is built
        or compiled again, the noise of one seed is drawn once, and the variants of the same
        data and obstacles go to the driver together (:meth:`CompiledEngine.run_many`)."""
        check_steps(dt, steps)
        lead = np.asarray(motion.stage_controls(dt, steps), dtype=float).reshape(steps, 6)
        samplings: dict[int | None, Sampling | None] = {}
        rows = obstacle_rows(self.settings.obstacles, dt, steps)
        runs: list[tuple[FormationData, NDArray[np.float64], Start]] = []
        for variant in variants:
            data = self.data
            if variant.gains is not None:
                gains = np.array(data.gains)
                gains[:, 1:] = np.asarray(variant.gains, dtype=float).reshape(-1, 2)
                data = replace(data, gains=gains)
            if variant.seed not in samplings:
                samplings[variant.seed] = self.sampling(lead, dt, steps, variant.seed)
            given = rows if variant.obstacles is None else variant.obstacles
            discs = data.obstacles if given is None else np.asarray(given, dtype=float)
            runs.append((data, discs, self._start(data, variant, samplings[variant.seed])))
        if self.engine is None:
            return [
                self._rolled(data, lead, dt, steps, discs, start) for data, discs, start in runs
            ]
        rollouts: list[Rollout] = []
        for _, group in itertools.groupby(runs, key=lambda run: (id(run[0]), id(run[1]))):
            same = list(group)  # consecutive variants of one data and obstacles
            data, discs, _ = same[0]
            starts = [start for _, _, start in same]
            rollouts += self.engine.run_many(data, lead, discs, dt, starts, records(data))
        return [self._finished(out, dt, steps) for out in rollouts]

    def _start(self, data: FormationData, variant: "BatchRun", sampling: Sampling | None) -> Start:
        pose0 = np.asarray(variant.initial, dtype=float).reshape(data.robots, 3)
        wanted = self.laws if variant.desired is None else with_rates(variant.desired)
        return Start(pose0, wanted, sampling)

    def _run(
        self,
        data: FormationData,
        lead: NDArray[np.float64],
        dt: float,
        steps: int,
        variant: "BatchRun",
        sampling: Sampling | None,
        start_time: float = 0.0,
    ) -> Trajectory:
        obstacles = variant.obstacles
        if obstacles is None:  # moving discs where they are at each step, still ones as rows
            obstacles = obstacle_rows(self.settings.obstacles, dt, steps, start_time)
        discs = data.obstacles if obstacles is None else np.asarray(obstacles, dtype=float)
        return self._rolled(data, lead, dt, steps, discs, self._start(data, variant, sampling))

    def _rolled(
        self,
        data: FormationData,
        lead: NDArray[np.float64],
        dt: float,
        steps: int,
        discs: NDArray[np.float64],
        start: Start,
    ) -> Trajectory:
        if self.engine is not None:
            (out,) = self.engine.run_many(data, lead, discs, dt, [start], records(data))
        else:
            vm = self._machine(data, discs.shape[-2])
            out = vm.run(start.pose0, lead, start.desired, discs, dt, start.sampling)
        return self._finished(out, dt, steps)

    def _finished(self, out: Rollout, dt: float, steps: int) -> Trajectory:
        """The trajectory of the rollout ``out``, cut where it left sane bounds."""
        trajectory = self._trajectory(out, dt, steps)
        if out.samples is None:  # the VM runs every step: its samples are checked here
            return stopped_at_divergence(trajectory)
        trajectory = trajectory.until(out.samples)
        if out.diverged_reason == Insane.NONE:  # the driver checked every sample
            return trajectory
        k = out.samples - 1  # the driver stopped at the first sample out of bounds, and says why
        found = Divergence(
            k,
            float(trajectory.t[k]),
            trajectory.names[out.diverged_robot],
            Insane(out.diverged_reason).reason,
        )
        return cut_at(trajectory, found)

    def sampling(
        self, lead: NDArray[np.float64], dt: float, steps: int, seed: int | None = None
    ) -> Sampling | None:
        """How the followers sample the ``lead`` (steps, 6) rollout: at every step with
        sensing, every tick with a rate (the delay and the velocity estimate's window then
        count ticks); None: continuously."""
        if not self.settings.sampled:
            return None
        sensing = self.settings.sensing or Sensing()
        if seed is not None:
            sensing = replace(sensing, seed=seed)
        ticks = self.settings.ticks(dt)
        return Sampling(
            noise=sensing.noise(steps + 1, self.data.followers).reshape(steps + 1, -1),
            delay=sensing.delay * ticks,
            window=sensing.window * ticks,
            estimate=sensing.estimate_velocity,
            prior_velocity=np.tile(lead[0, 0:2], (self.data.robots, 1)),
            ticks=ticks,
        )

    def _machine(self, data: FormationData, obstacles: int) -> VirtualMachine:
        vm = self._vm
        if vm is None or vm.obstacles != obstacles or vm.data is not data:
            vm = VirtualMachine(data, kernel_set(), obstacles)
            self._vm = vm
        return vm

    def _trajectory(self, out: Rollout, dt: float, steps: int) -> Trajectory:
        """The rollout's series; one a formation cannot make (:func:`records`) a read-only
        constant view of no memory: no l–l determinant (NaN), no obstacle (−1), commands as
        the laws made them, the safety filter nowhere changing one."""
        shape = out.mode.shape
        mode = out.mode.astype(np.int8, copy=False)
        sin_gap = np.broadcast_to(np.nan, shape)
        if out.sin_gap is not None:
            sin_gap = out.sin_gap
            sin_gap[(mode != Mode.L_L) & (mode != Mode.L_OBSTACLE)] = np.nan
        obstacle: NDArray[np.integer] = np.broadcast_to(np.int8(-1), shape)
        if out.obstacle is not None:
            obstacle = out.obstacle
        return Trajectory(
            t=np.arange(steps + 1, dtype=float) * dt,
            pose=out.pose,
            control=out.control,
            sin_gap=sin_gap,
            mode=mode,
            obstacle=obstacle,
            names=self.formation.names,
            nominal=out.control if out.nominal is None else out.nominal,
            filtered=np.broadcast_to(np.int8(0), shape) if out.filtered is None else out.filtered,
            decisions=out.decisions,
        )


def _memory(decisions: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """``decisions`` as a fresh (F, ``data.memory``) array; ValueError if they are not."""
    given = np.array(decisions, dtype=float)
    if given.shape != shape:
        raise ValueError(f"decisions must be {shape}, not {given.shape}")
    return given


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
    to roll the same formation out many times."""
    simulator = Simulator(formation, settings, backend=backend)
    return simulator.run(motion, initial, dt, steps, desired)

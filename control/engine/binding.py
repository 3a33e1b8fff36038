"""The compiled engine: the kernel set and the driver built once (``source.py``), loaded from
the compile cache, and called through ctypes on NumPy arrays."""

import ctypes
import os
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from formation.control.engine.boundary import EngineStatus, check_rollout, check_start
from formation.control.engine.compiler import FLAGS, Build, CompilerConfigError, build_shared
from formation.control.engine.kernels import stage_ids
from formation.control.engine.layout import FormationData
from formation.control.engine.source import LIBRARY, SYMBOLS, VERSION, engine_recipe
from formation.control.interface.structs import OUTPUTS, PROBLEM, ctypes_structure
from formation.control.laws.slots import DESIRED, OBSTACLE

ENGINE_FLAGS = (
    *FLAGS,
    "-O3",
    "-fno-semantic-interposition",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-DCASADI_SYMBOL_EXPORT=",
)
"""No fused multiply-adds: the C computes what CasADi's VM computes, bit for bit. Only the
driver's entry points are exported (``FORMATION_API``); the kernels stay inside."""

_D = ctypes.POINTER(ctypes.c_double)
_L = ctypes.POINTER(ctypes.c_longlong)
_INT = ctypes.c_int32
_I = ctypes.POINTER(_INT)
CODE_DTYPE = np.int32
"""What the driver writes an obstacle index as (C's ``int``: ``_INT``)."""
_SMALL = ctypes.c_int8
_B = ctypes.POINTER(_SMALL)
MODE_DTYPE = np.int8
"""What the driver writes a mode code and the safety filter's status as (C's ``signed char``:
``_SMALL``)."""


_Problem = ctypes_structure(PROBLEM)
_Outputs = ctypes_structure(OUTPUTS)
"""The driver's structures, as :mod:`formation.control.interface.structs` declares them."""


@dataclass(frozen=True)
class Sampling:
    """What a sampled rollout adds: ``noise`` (steps + 1, F, 8), the ``delay`` and ``window``
    in steps, whether followers ``estimate`` leaders' velocities, the velocity heard
    before the first delayed sample (R, 2), and the steps per control tick (the followers
    measure and decide every ``ticks`` steps and hold their commands between)."""

    noise: NDArray[np.float64]
    delay: int
    window: int
    estimate: bool
    prior_velocity: NDArray[np.float64]
    ticks: int = 1


@dataclass(frozen=True)
class Start:
    """What one rollout of a batch has of its own: its start poses ``pose0`` (R, 3), desired
    shapes and rates ``desired`` (F, 4) or (steps, F, 4) and its ``sampling`` (None:
    continuous)."""

    pose0: NDArray[np.float64]
    desired: NDArray[np.float64]
    sampling: Sampling | None = None


@dataclass(frozen=True)
class Records:
    """Which series a rollout keeps beside poses, commands and modes: the l–l determinants
    (``sin_gap``), the obstacle indices, the safety filter's (``nominal`` and ``filtered``);
    a series a formation cannot make (no follower with two leaders or that switches, the
    filter off) is not worth its memory."""

    sin_gap: bool = True
    obstacle: bool = True
    filter: bool = True


@dataclass(frozen=True)
class Rollout:
    """Samples ``(steps + 1, ...)``: ``pose`` (R, 3), ``control`` (R, 2), ``sin_gap`` (R,),
    ``mode`` (R,) and ``obstacle`` (R,), the laws' ``nominal`` commands (R, 2) before the
    safety filter and what it did (R,) (a :class:`~formation.control.laws.barrier.Status`
    code), None where not kept (:class:`Records`); ``samples`` of them are filled (fewer than
    steps + 1 when the last filled one left sane bounds and the driver stopped there; None: not
    checked), and where one did, its first robot and why (an ``Insane`` code; 0: none)."""

    pose: NDArray[np.float64]
    control: NDArray[np.float64]
    sin_gap: NDArray[np.float64] | None
    mode: NDArray[np.int8]
    obstacle: NDArray[np.int32] | None
    nominal: NDArray[np.float64] | None
    filtered: NDArray[np.int8] | NDArray[np.float64] | None
    samples: int | None = None
    diverged_robot: int = -1
    diverged_reason: int = 0
    decisions: NDArray[np.float64] | None = None
    """(F, memory slots): the followers' memory a rollout from the last sample starts with."""


def _rows(array: NDArray[np.float64], per_row: int) -> tuple[NDArray[np.float64], int]:
    """A contiguous copy of ``array`` and its row stride: 0 if it is one row for all steps."""
    kept = np.ascontiguousarray(array, dtype=float)
    return kept, (0 if kept.size == per_row else per_row)


def engine_flags() -> tuple[str, ...]:
    """:data:`ENGINE_FLAGS` and then ``$FORMATION_ENGINE_CFLAGS`` (for instrumented builds:
    ``-O1 -fsanitize=address,undefined``; they are part of the cache key)."""
    extra = os.environ.get("FORMATION_ENGINE_CFLAGS", "")
    try:
        return (*ENGINE_FLAGS, *shlex.split(extra))
    except ValueError as e:
        raise CompilerConfigError(f"$FORMATION_ENGINE_CFLAGS = {extra!r}: {e}") from None


class CompiledEngine:
    """The engine's library (raises CompilerError without a working C compiler)."""

    def __init__(self) -> None:
        self.build: Build = build_shared(
            engine_recipe(),
            LIBRARY,
            flags=engine_flags(),
            symbols=SYMBOLS,
            version=("formation_engine_version", VERSION),
        )
        library = self.build.handle
        self._exact = library.formation_engine_exact
        self._sampled = library.formation_engine_sampled
        for f in (self._exact, self._sampled):
            f.argtypes = [ctypes.POINTER(_Problem), ctypes.POINTER(_Outputs)]
            f.restype = ctypes.c_int

    def run(
        self,
        data: FormationData,
        pose0: NDArray[np.float64],
        lead: NDArray[np.float64],
        desired: NDArray[np.float64],
        obstacles: NDArray[np.float64],
        h: float,
        sampling: Sampling | None = None,
        records: Records = Records(),
    ) -> Rollout:
        """Roll out ``lead`` (steps, 6) steps from ``pose0`` (R, 3); ``desired`` shapes and
        rates (F, 4) or (steps, F, 4) and ``obstacles`` (O, 6) or (steps, O, 6), keeping
        ``records``."""
        (rollout,) = self.run_many(
            data, lead, obstacles, h, [Start(pose0, desired, sampling)], records
        )
        return rollout

    def run_many(
        self,
        data: FormationData,
        lead: NDArray[np.float64],
        obstacles: NDArray[np.float64],
        h: float,
        starts: Sequence[Start],
        records: Records = Records(),
    ) -> list[Rollout]:
        """:meth:`run` from each of ``starts``: the formation's arrays, the lead robot's and
        the obstacles' checked and handed to the driver once for all (a batch's rollouts
        differ in nothing else)."""
        if not starts:
            return []
        first = starts[0]
        check_rollout(data, first.pose0, lead, first.desired, obstacles, h, first.sampling)
        for start in starts[1:]:
            check_start(data, lead.shape[0], start.pose0, start.desired, start.sampling)
        keep: list[NDArray[np.float64] | NDArray[np.int64]] = []

        def ptr(array: NDArray[np.float64] | NDArray[np.int64], kind: type) -> object:
            keep.append(array)
            return array.ctypes.data_as(kind)

        moving, obstacle_stride = _rows(obstacles, obstacles.shape[-2] * OBSTACLE)
        problem = _Problem(
            size=ctypes.sizeof(_Problem),
            robots=data.robots,
            followers=data.followers,
            obstacles=obstacles.shape[-2],
            steps=lead.shape[0],
            order=ptr(np.ascontiguousarray(data.order), _L),
            kernel=ptr(np.ascontiguousarray(data.kernel), _L),
            leaders=ptr(np.ascontiguousarray(data.leaders), _L),
            switching=ptr(np.ascontiguousarray(data.switching), _L),
            gains=ptr(np.ascontiguousarray(data.gains), _D),
            own_obstacle=ptr(np.ascontiguousarray(data.own_obstacle), _D),
            shared=ptr(np.ascontiguousarray(data.shared), _D),
            decisions=ptr(np.ascontiguousarray(data.decisions), _D),
            obstacle_rows=ptr(moving, _D),
            obstacle_stride=obstacle_stride,
            lead=ptr(np.ascontiguousarray(lead, dtype=float), _D),
            h=h,
            obstacle_steps=1 if obstacle_stride == 0 else moving.size // obstacle_stride,
            filter=ptr(np.ascontiguousarray(data.filter, dtype=float), _D),
            leader_command=ptr(np.ascontiguousarray(data.leader_command, dtype=float), _D),
            obstacle_before=ptr(np.ascontiguousarray(data.obstacle_before, dtype=float), _D)
            if data.obstacle_before.size
            else None,
            stage=ptr(stage_ids(data.kernel, data.shared), _L),
        )
        return [self._roll(problem, data, start, records) for start in starts]

    def _roll(
        self, problem: ctypes.Structure, data: FormationData, start: Start, records: Records
    ) -> Rollout:
        """One rollout of ``problem`` (all but ``start``'s fields set) from ``start``."""
        steps, robots, count = problem.steps, data.robots, data.followers
        sampling = start.sampling
        wanted, desired_stride = _rows(start.desired, DESIRED * count)
        noise = np.zeros(1) if sampling is None else np.ascontiguousarray(sampling.noise, float)
        prior = np.zeros(1) if sampling is None else np.ascontiguousarray(sampling.prior_velocity)
        pose0 = np.ascontiguousarray(start.pose0, dtype=float)
        problem.pose0 = pose0.ctypes.data_as(_D)
        problem.desired = wanted.ctypes.data_as(_D)
        problem.desired_stride = desired_stride
        problem.desired_rows = 1 if desired_stride == 0 else wanted.size // desired_stride
        problem.delay = 0 if sampling is None else sampling.delay
        problem.window = 0 if sampling is None else sampling.window
        problem.estimate = 0 if sampling is None else int(sampling.estimate)
        problem.noise = noise.ctypes.data_as(_D)
        problem.prior_velocity = prior.ctypes.data_as(_D)
        problem.ticks = 1 if sampling is None else sampling.ticks
        problem.noise_rows = 0 if sampling is None else noise.shape[0]
        samples = steps + 1
        result = Rollout(
            pose=np.empty((samples, robots, 3)),
            control=np.empty((samples, robots, 2)),
            sin_gap=np.empty((samples, robots)) if records.sin_gap else None,
            mode=np.empty((samples, robots), dtype=MODE_DTYPE),
            obstacle=np.empty((samples, robots), dtype=CODE_DTYPE) if records.obstacle else None,
            nominal=np.empty((samples, robots, 2)) if records.filter else None,
            filtered=np.empty((samples, robots), dtype=MODE_DTYPE) if records.filter else None,
        )

        def out(array: NDArray[np.float64] | NDArray[np.integer] | None, kind: type) -> object:
            return None if array is None else array.ctypes.data_as(kind)

        outputs = _Outputs(
            pose=out(result.pose, _D),
            control=out(result.control, _D),
            sin_gap=out(result.sin_gap, _D),
            mode=out(result.mode, _B),
            obstacle=out(result.obstacle, _I),
        )
        kept = np.array(data.decisions, dtype=float, order="C")
        outputs.decisions = kept.ctypes.data_as(_D)
        outputs.nominal = out(result.nominal, _D)
        outputs.filtered = out(result.filtered, _B)
        run = self._exact if sampling is None else self._sampled
        status = run(ctypes.byref(problem), ctypes.byref(outputs))
        if status != EngineStatus.OK:
            known = status in EngineStatus.__members__.values()
            why = EngineStatus(status).why if known else "an unknown status"
            raise RuntimeError(f"the compiled rollout failed (status {status}: {why})")
        return replace(
            result,
            samples=int(outputs.samples),
            diverged_robot=int(outputs.diverged_robot),
            diverged_reason=int(outputs.diverged_reason),
            decisions=kept,
        )

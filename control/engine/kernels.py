"""The kernel set: every piece of a follower's control as a CasADi function of fixed size, built
once for every formation. The C driver (``driver.c``) and the VM (:mod:`.vm`) both call these
same functions; nothing about a formation's structure is in them.

- ``follower_<id>_<decide>``: one follower's whole control (:func:`follower_control`), one per
  :class:`Config` and per ``decide`` (the first RK4 stage of a step makes the decisions);
  ``(pose 3, leader 3, its velocity 2, second leader 3, its velocity 2, desired and rate 4,
  gains 3, obstacle 6, shared, decisions, h, tau) -> (velocity 2, sin_gap, decisions, mode,
  obstacle)`` (its decisions :func:`memory_size` slots, its configuration's own; each
  leader's pose and velocity apart, so the driver passes pointers into its arrays);
- ``stage_<id>_<free>`` and ``decider_<id>_<free>``: the driver's stage kernels
  (:func:`_stage_kernel`, inputs :class:`StageIn`), ``free`` of limits where the shared numbers
  set none; ``bearing``:
  the desired bearing's cosine and sine at a stage, for the VM;
- ``measure``: switching's measure for one obstacle, ``(pose, leader, desired, d, obstacle,
  shared)``;
- ``decide``: switching's decision from the measures, ``(decisions, current, nearest, pose,
  leader, desired, d, shared, h, frame) -> decisions`` (the memory's first ``SWITCH_MEMORY``
  slots, and a trail follower's frame apart);
- ``sense``: a leader's pose as a follower measures it, ``(own, other, noise [l, ψ], d)``;
- ``estimate``: a leader's velocity from two measured poses, ``(now, before, span)``;
- ``filter``: the safety filter (:mod:`.filter_kernels`), ``(pose, nominal, last, span,
  neighbours, obstacles, before, used, obstacle span, shared, params, the headings' cos and
  sin: own and neighbour rows') -> (command, status)``; ``screen`` and ``clear_screens`` its
  fast path, the latter where no obstacle row and only their first neighbour rows are used;
- ``clearance``: the filter's castor clearance from one obstacle, ``(pose, obstacle,
  params)``."""

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.engine.filter_kernels import (
    clearance_kernel,
    filter_kernel,
    screen_kernel,
)
from formation.control.engine.kernel_ports import OPTIONS, declared, named
from formation.control.interface.signals import (
    DecideIn,
    EstimateIn,
    EstimateOut,
    FollowerIn,
    FollowerOut,
    MeasureIn,
    SenseIn,
    SenseOut,
    StageIn,
    StageOut,
)
from formation.control.interface.sizes import memory_size, memory_stride
from formation.control.laws.barrier import NEIGHBOURS
from formation.control.laws.follower import Config, Inputs, Output, configs, follower_control
from formation.control.laws.sensing import estimated_velocity, measured_leader
from formation.control.laws.slots import NO_LIMIT, Shared
from formation.control.laws.switching import decide, measure


def kernel_id(config: Config, decides: bool) -> int:
    """The index of ``config``'s kernel (deciding or not) in :attr:`KernelSet.followers`."""
    return 2 * configs().index(config) + int(decides)


def _follower_outputs(out: Output) -> list[ca.SX]:
    """A follower's control as a deciding kernel's outputs, in :class:`FollowerOut` order."""
    results = {
        FollowerOut.COMMAND: out.velocity,
        FollowerOut.SIN_GAP: out.sin_gap,
        FollowerOut.DECIDED: out.decided,
        FollowerOut.MODE: out.mode,
        FollowerOut.OBSTACLE_INDEX: out.obstacle,
    }
    return [results[p] for p in FollowerOut]


def _port_size(port: FollowerIn | StageIn, config: Config) -> int:
    """A port's size in ``config``'s kernels: its memory is its own (:func:`memory_size`)."""
    memory = port is FollowerIn.DECISIONS or port is StageIn.DECISIONS  # IntEnums: not ==
    return memory_size(config) if memory else port.size


def _follower_kernel(config: Config, decides: bool) -> ca.Function:
    ports = {p: ca.SX.sym(p.label, _port_size(p, config)) for p in FollowerIn}
    inputs = Inputs(
        ports[FollowerIn.POSE],
        (ports[FollowerIn.LEADER], ports[FollowerIn.SECOND_LEADER]),
        (ports[FollowerIn.VELOCITY], ports[FollowerIn.SECOND_VELOCITY]),
        ports[FollowerIn.DESIRED],
        ports[FollowerIn.GAINS],
        ports[FollowerIn.OBSTACLE],
        ports[FollowerIn.SHARED],
        ports[FollowerIn.DECISIONS],
        ports[FollowerIn.H],
        ports[FollowerIn.TAU],
    )
    out = follower_control(config, decides, inputs)
    index = kernel_id(config, decides)
    return ca.Function(
        f"formation_kernel_follower_{index // 2}_{index % 2}",
        [ports[p] for p in FollowerIn],
        _follower_outputs(out),
        [p.label for p in FollowerIn],
        [p.label for p in FollowerOut],
        OPTIONS,
    )


def stage_id(config: Config, free: bool) -> int:
    """The index of ``config``'s stage kernel (``free``: for no limit set) in
    :attr:`KernelSet.stages`."""
    return 2 * configs().index(config) + int(free)


def free_of_limits(shared: NDArray[np.float64]) -> bool:
    """Whether the shared numbers set no speed, turn rate or acceleration limit."""
    unset = [Shared.V_MAX, Shared.W_MAX, Shared.A_MAX, Shared.ALPHA_MAX]
    return bool(np.all(shared[unset] == NO_LIMIT) and shared[Shared.V_MIN] == -NO_LIMIT)


def stage_ids(kernel: NDArray[np.int64], shared: NDArray[np.float64]) -> NDArray[np.int64]:
    """Each follower's stage kernel (:func:`stage_id`) from its configuration's index
    ``kernel`` (F,): the free one where ``shared`` sets no limit."""
    return np.asarray(2 * np.asarray(kernel) + int(free_of_limits(shared)), dtype=np.int64)


def takes_bearing(config: Config) -> bool:
    """Whether ``config``'s stage kernel reads the desired bearing's cosine and sine given."""
    return config.kind.bearing and not config.switch


def _stage_kernel(config: Config, free: bool, decides: bool = False) -> ca.Function:
    """A follower's control at the RK4 stages that decide nothing: the follower kernel that
    does not decide, every pose given with its heading's cosine and sine (:class:`StageIn`:
    the driver computes them once a robot and stage, and shares them with its followers and
    its own slope); ``free`` for shared numbers that set no limit (no saturation and no
    acceleration limit computed: where none is set, they change nothing). The desired
    bearing's cosine and sine at the stage (of ``ψ_d + τ ψ̇_d``) are used where the law holds
    a bearing and does not switch (:func:`takes_bearing`). Its output is :class:`StageOut`.
    With ``decides``, the follower's whole control at the stage that decides
    (:class:`FollowerOut`), as the follower kernel that decides gives it, from the same inputs
    (the driver calls it where nothing else decides: an exact follower that does not switch,
    the safety filter off), ``free`` as above."""
    x = {p: ca.SX.sym(p.label, _port_size(p, config)) for p in StageIn}

    def posed(pose: StageIn, trig: StageIn) -> ca.SX:
        return ca.vertcat(x[pose], x[trig])

    desired = x[StageIn.DESIRED]
    wanted = ca.vertcat(desired, x[StageIn.BEARING]) if takes_bearing(config) else desired
    inputs = Inputs(
        posed(StageIn.POSE, StageIn.POSE_TRIG),
        (
            posed(StageIn.LEADER, StageIn.LEADER_TRIG),
            posed(StageIn.SECOND_LEADER, StageIn.SECOND_LEADER_TRIG),
        ),
        (x[StageIn.VELOCITY], x[StageIn.SECOND_VELOCITY]),
        wanted,
        x[StageIn.GAINS],
        x[StageIn.OBSTACLE],
        x[StageIn.SHARED],
        x[StageIn.DECISIONS],
        x[StageIn.H],
        x[StageIn.TAU],
    )
    out = follower_control(config, decides, inputs, limits=not free)
    index = stage_id(config, free)
    names_in = [p.label for p in StageIn]
    if decides:
        return ca.Function(
            f"formation_kernel_decider_{index // 2}_{index % 2}",
            list(x.values()),
            _follower_outputs(out),
            names_in,
            [p.label for p in FollowerOut],
            OPTIONS,
        )
    return ca.Function(
        f"formation_kernel_stage_{index // 2}_{index % 2}",
        list(x.values()),
        [out.velocity],
        names_in,
        [p.label for p in StageOut],
        OPTIONS,
    )


def _bearing_kernel() -> ca.Function:
    desired, tau = ca.SX.sym("desired", StageIn.DESIRED.size), ca.SX.sym("tau")
    angle = desired[1] + tau * desired[3]
    bearing = ca.vertcat(ca.cos(angle), ca.sin(angle))
    return named("formation_kernel_bearing", [desired, tau], {"bearing": bearing})


def _measure_kernel() -> ca.Function:
    x = declared(MeasureIn)
    shared = x[MeasureIn.SHARED]
    m = measure(
        x[MeasureIn.POSE],
        x[MeasureIn.LEADER],
        x[MeasureIn.DESIRED],
        x[MeasureIn.D],
        x[MeasureIn.OBSTACLE],
        shared[Shared.RADIUS],
        shared[Shared.BODY],
    )
    return named("formation_kernel_measure", list(x.values()), {"measure": m})


def _decide_kernel() -> ca.Function:
    x = declared(DecideIn)
    decided = decide(*x.values())
    return named("formation_kernel_decide", list(x.values()), {"decided": decided})


def _sense_kernel() -> ca.Function:
    x = declared(SenseIn)
    seen = measured_leader(*x.values())
    return named("formation_kernel_sense", list(x.values()), {SenseOut.SEEN.label: seen})


def _estimate_kernel() -> ca.Function:
    x = declared(EstimateIn)
    velocity = estimated_velocity(*x.values())
    outputs = {EstimateOut.ESTIMATE.label: velocity}
    return named("formation_kernel_estimate", list(x.values()), outputs)


@dataclass(frozen=True)
class KernelSet:
    """The kernels, built on first use."""

    def held(self) -> tuple[Config, ...]:
        """The configurations whose follower kernels these are, by configuration index."""
        return configs()

    def memory(self) -> int:
        """The most memory slots a follower of :meth:`held` carries."""
        return memory_stride(self.held())

    @cached_property
    def followers(self) -> tuple[ca.Function, ...]:
        """Follower kernels by :func:`kernel_id`."""
        return tuple(
            _follower_kernel(config, decides) for config in configs() for decides in (False, True)
        )

    @cached_property
    def stages(self) -> tuple[ca.Function, ...]:
        """Stage kernels by :func:`stage_id`."""
        return tuple(_stage_kernel(config, free) for config in configs() for free in (False, True))

    @cached_property
    def deciders(self) -> tuple[ca.Function, ...]:
        """Deciding stage kernels by :func:`stage_id` (:func:`_stage_kernel`)."""
        return tuple(
            _stage_kernel(config, free, decides=True)
            for config in configs()
            for free in (False, True)
        )

    @cached_property
    def bearing(self) -> ca.Function:
        """The desired bearing's cos and sin at a stage, ``(desired, tau)``, as the driver
        computes them (for the VM: an expression of it would be simplified at ``tau = 0``)."""
        return _bearing_kernel()

    @cached_property
    def measure(self) -> ca.Function:
        return _measure_kernel()

    @cached_property
    def decide(self) -> ca.Function:
        return _decide_kernel()

    @cached_property
    def sense(self) -> ca.Function:
        return _sense_kernel()

    @cached_property
    def estimate(self) -> ca.Function:
        return _estimate_kernel()

    @cached_property
    def filter(self) -> ca.Function:
        return filter_kernel()

    @cached_property
    def screen(self) -> ca.Function:
        """The filter's fast path: its command where the nominal is safe as it is."""
        return screen_kernel()

    @cached_property
    def clear_screens(self) -> tuple[ca.Function, ...]:
        """The fast path where no obstacle row is used, by the neighbour rows it keeps (1 to
        NEIGHBOURS: where at most that many are used)."""
        return tuple(screen_kernel(obstacles=False, neighbours=k) for k in range(1, NEIGHBOURS + 1))

    @cached_property
    def clearance(self) -> ca.Function:
        return clearance_kernel()

    def others(self) -> tuple[ca.Function, ...]:
        """The kernels beside the followers', in the generated source's order."""
        return (
            self.measure,
            self.decide,
            self.sense,
            self.estimate,
            self.screen,
            *self.clear_screens,
            self.filter,
            self.clearance,
        )

    def all(self) -> tuple[ca.Function, ...]:
        """Every kernel the exported controller has, in the generated source's order."""
        return (*self.followers, *self.others())

    def engine(self) -> tuple[ca.Function, ...]:
        """Every kernel the engine's driver calls: these and the stage kernels."""
        return (*self.all(), *self.stages, *self.deciders)

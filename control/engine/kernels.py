"""The kernel set: every piece of a follower's control as a CasADi function of fixed size, built
once for every formation. The C driver (``driver.c``) and the VM (:mod:`.vm`) both call these
same functions; nothing about a formation's structure is in them.

- ``follower_<id>_<decide>``: one follower's whole control (:func:`follower_control`), one per
  :class:`Config` and per ``decide`` (the first RK4 stage of a step makes the decisions);
  ``(pose 3, leader 3, its velocity 2, second leader 3, its velocity 2, desired and rate 4,
  gains 3, obstacle 6, shared, decisions, h, tau) -> (velocity 2, sin_gap, decisions, mode,
  obstacle)`` (each leader's pose and velocity apart, so the driver passes pointers into its
  arrays);
- ``measure``: switching's measure for one obstacle, ``(pose, leader, desired, d, obstacle,
  shared)``;
- ``decide``: switching's decision from the measures, ``(decisions, current, nearest, pose,
  leader, desired, d, shared, h) -> decisions``;
- ``sense``: a leader's pose as a follower measures it, ``(own, other, noise [l, ψ], d)``;
- ``estimate``: a leader's velocity from two measured poses, ``(now, before, span)``;
- ``filter``: the safety filter (:func:`safety_filter`), ``(pose, nominal, last, span,
  neighbours, obstacles, before, used, obstacle span, shared, params) -> (command, status)``;
- ``clearance``: the filter's castor clearance from one obstacle, ``(pose, obstacle,
  params)``."""

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.laws.barrier import (
    FILTER_PARAMS,
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    Sensed,
    clearance,
    safety_filter,
)
from formation.control.laws.follower import Config, Inputs, configs, follower_control
from formation.control.laws.sensing import estimated_velocity, measured_leader
from formation.control.laws.slots import DECISIONS, DESIRED, NO_LIMIT, OBSTACLE, SHARED, Shared
from formation.control.laws.switching import decide, measure

OPTIONS = {"cse": True, "never_inline": True}


def kernel_id(config: Config, decides: bool) -> int:
    """The index of ``config``'s kernel (deciding or not) in :attr:`KernelSet.followers`."""
    return 2 * configs().index(config) + int(decides)


def _follower_kernel(config: Config, decides: bool) -> ca.Function:
    pose = ca.SX.sym("pose", 3)
    leaders = (ca.SX.sym("leader", 3), ca.SX.sym("second_leader", 3))
    velocities = (ca.SX.sym("velocity", 2), ca.SX.sym("second_velocity", 2))
    desired = ca.SX.sym("desired", DESIRED)
    gains = ca.SX.sym("gains", 3)
    obstacle = ca.SX.sym("obstacle", OBSTACLE)
    shared = ca.SX.sym("shared", SHARED)
    prior = ca.SX.sym("decisions", DECISIONS)
    h, tau = ca.SX.sym("h"), ca.SX.sym("tau")
    inputs = Inputs(
        pose,
        leaders,
        velocities,
        desired,
        gains,
        obstacle,
        shared,
        prior,
        h,
        tau,
    )
    out = follower_control(config, decides, inputs)
    index = kernel_id(config, decides)
    first = [pose, leaders[0], velocities[0], leaders[1], velocities[1], desired, gains]
    return ca.Function(
        f"formation_kernel_follower_{index // 2}_{index % 2}",
        [*first, obstacle, shared, prior, h, tau],
        [out.velocity, out.sin_gap, out.decided, out.mode, out.obstacle],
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
    does not decide, every pose given with its heading's cosine and sine (``[x, y, θ]`` and
    ``[cos θ, sin θ]``: the driver computes them once a robot and stage, and shares them with
    its followers and its own slope); ``free`` for shared numbers that set no limit (no
    saturation and no acceleration limit computed: where none is set, they change nothing).
    The desired bearing's cosine and sine at the stage (of ``ψ_d + τ ψ̇_d``) are given too,
    used where the law holds a bearing and does not switch (:func:`takes_bearing`).
    ``(pose, trig, leader, trig, velocity, second leader, trig, velocity, desired, bearing,
    gains, obstacle, shared, decisions, h, tau) -> velocity``. With ``decides``, the
    follower's whole control at the stage that decides (``free`` unused), as the follower kernel
    that decides gives it, from the same inputs (the driver calls it where nothing else
    decides: an exact follower that does not switch, the safety filter off)."""
    poses = [ca.SX.sym(name, 3) for name in ("pose", "leader", "second_leader")]
    trig = [ca.SX.sym(f"{name}_trig", 2) for name in ("pose", "leader", "second_leader")]
    velocities = (ca.SX.sym("velocity", 2), ca.SX.sym("second_velocity", 2))
    desired, bearing = ca.SX.sym("desired", DESIRED), ca.SX.sym("bearing", 2)
    gains = ca.SX.sym("gains", 3)
    obstacle = ca.SX.sym("obstacle", OBSTACLE)
    shared = ca.SX.sym("shared", SHARED)
    prior = ca.SX.sym("decisions", DECISIONS)
    h, tau = ca.SX.sym("h"), ca.SX.sym("tau")
    pose, leader, second = (ca.vertcat(p, t) for p, t in zip(poses, trig, strict=True))
    wanted = ca.vertcat(desired, bearing) if takes_bearing(config) else desired
    inputs = Inputs(
        pose, (leader, second), velocities, wanted, gains, obstacle, shared, prior, h, tau
    )
    out = follower_control(config, decides, inputs, limits=decides or not free)
    index = stage_id(config, free)
    first = [poses[0], trig[0], poses[1], trig[1], velocities[0], poses[2], trig[2]]
    rest = [velocities[1], desired, bearing, gains, obstacle, shared, prior, h, tau]
    if decides:
        name = f"formation_kernel_decider_{index // 2}"
        outputs = [out.velocity, out.sin_gap, out.decided, out.mode, out.obstacle]
        return ca.Function(name, [*first, *rest], outputs, OPTIONS)
    name = f"formation_kernel_stage_{index // 2}_{index % 2}"
    return ca.Function(name, [*first, *rest], [out.velocity], OPTIONS)


def _bearing_kernel() -> ca.Function:
    desired, tau = ca.SX.sym("desired", DESIRED), ca.SX.sym("tau")
    angle = desired[1] + tau * desired[3]
    bearing = ca.vertcat(ca.cos(angle), ca.sin(angle))
    return ca.Function("formation_kernel_bearing", [desired, tau], [bearing], OPTIONS)


def _measure_kernel() -> ca.Function:
    pose, leader = ca.SX.sym("pose", 3), ca.SX.sym("leader", 3)
    desired, d = ca.SX.sym("desired", DESIRED), ca.SX.sym("d")
    obstacle, shared = ca.SX.sym("obstacle", OBSTACLE), ca.SX.sym("shared", SHARED)
    m = measure(pose, leader, desired, d, obstacle, shared[Shared.RADIUS], shared[Shared.BODY])
    inputs = [pose, leader, desired, d, obstacle, shared]
    return ca.Function("formation_kernel_measure", inputs, [m], OPTIONS)


def _decide_kernel() -> ca.Function:
    prior = ca.SX.sym("decisions", DECISIONS)
    current, nearest = ca.SX.sym("current"), ca.SX.sym("nearest")
    pose, leader = ca.SX.sym("pose", 3), ca.SX.sym("leader", 3)
    desired, d = ca.SX.sym("desired", DESIRED), ca.SX.sym("d")
    shared, h = ca.SX.sym("shared", SHARED), ca.SX.sym("h")
    inputs = [prior, current, nearest, pose, leader, desired, d, shared, h]
    decided = decide(*inputs)
    return ca.Function("formation_kernel_decide", inputs, [decided], OPTIONS)


def _sense_kernel() -> ca.Function:
    own, other = ca.SX.sym("own", 3), ca.SX.sym("other", 3)
    noise, d = ca.SX.sym("noise", 2), ca.SX.sym("d")
    seen = measured_leader(own, other, noise, d)
    return ca.Function("formation_kernel_sense", [own, other, noise, d], [seen], OPTIONS)


def _estimate_kernel() -> ca.Function:
    now, before, span = ca.SX.sym("now", 3), ca.SX.sym("before", 3), ca.SX.sym("span")
    velocity = estimated_velocity(now, before, span)
    return ca.Function("formation_kernel_estimate", [now, before, span], [velocity], OPTIONS)


def _filter_kernel() -> ca.Function:
    pose, nominal, last = ca.SX.sym("pose", 3), ca.SX.sym("nominal", 2), ca.SX.sym("last", 2)
    span, neighbours = ca.SX.sym("span"), ca.SX.sym("neighbours", NEIGHBOUR * NEIGHBOURS)
    obstacles = ca.SX.sym("obstacles", OBSTACLE * OBSTACLES)
    before = ca.SX.sym("before", OBSTACLE * OBSTACLES)
    used, obstacle_span = ca.SX.sym("used", OBSTACLES), ca.SX.sym("obstacle_span")
    shared, params = ca.SX.sym("shared", SHARED), ca.SX.sym("params", FILTER_PARAMS)
    inputs = [pose, nominal, last, span, neighbours, obstacles, before, used, obstacle_span]
    sensed = Sensed(neighbours, obstacles, before, used, obstacle_span)
    command, status = safety_filter(pose, nominal, last, span, sensed, shared, params)
    return ca.Function(
        "formation_kernel_filter", [*inputs, shared, params], [command, status], OPTIONS
    )


def _clearance_kernel() -> ca.Function:
    pose, obstacle = ca.SX.sym("pose", 3), ca.SX.sym("obstacle", OBSTACLE)
    params = ca.SX.sym("params", FILTER_PARAMS)
    gap = clearance(pose, obstacle, params)
    return ca.Function("formation_kernel_clearance", [pose, obstacle, params], [gap], OPTIONS)


@dataclass(frozen=True)
class KernelSet:
    """The kernels, built on first use."""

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
        """Deciding stage kernels by configuration index (:func:`_stage_kernel`)."""
        return tuple(_stage_kernel(config, False, decides=True) for config in configs())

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
        return _filter_kernel()

    @cached_property
    def clearance(self) -> ca.Function:
        return _clearance_kernel()

    def others(self) -> tuple[ca.Function, ...]:
        """The kernels beside the followers', in the generated source's order."""
        return (self.measure, self.decide, self.sense, self.estimate, self.filter, self.clearance)

    def all(self) -> tuple[ca.Function, ...]:
        """Every kernel, in the generated source's order."""
        return (*self.followers, *self.others())

"""The kernel set: every piece of a follower's control as a CasADi function of fixed size, built
once for every formation. The C driver (``driver.c``) and the VM (:mod:`.vm`) both call these
same functions; nothing about a formation's structure is in them.

- ``follower_<id>_<decide>``: one follower's whole control (:func:`follower_control`), one per
  :class:`Config` and per ``decide`` (the first RK4 stage of a step makes the decisions);
  ``(pose 3, leader 3, its velocity 2, second leader 3, its velocity 2, desired 2, gains 3,
  obstacle 3, shared, decisions 6, h) -> (velocity 2, sin_gap, decisions 6, mode, obstacle)``
  (each leader's pose and velocity apart, so the driver passes pointers into its arrays);
- ``measure``: switching's measure for one obstacle, ``(pose, leader, desired, d, obstacle)``;
- ``decide``: switching's decision from the measures, ``(mode, held, current, nearest, pose,
  leader, d, exit) -> (mode, held)``;
- ``sense``: a leader's pose as a follower measures it, ``(own, other, noise [l, ψ], d)``;
- ``estimate``: a leader's velocity from two measured poses, ``(now, before, span)``."""

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
from formation.control.laws.follower import (
    DECISIONS,
    SHARED,
    Config,
    Inputs,
    configs,
    follower_control,
)
from formation.control.laws.sensing import estimated_velocity, measured_leader
from formation.control.laws.switching import decide, measure

OPTIONS = {"cse": True, "never_inline": True}


def kernel_id(config: Config, decides: bool) -> int:
    """The index of ``config``'s kernel (deciding or not) in :attr:`KernelSet.followers`."""
    return 2 * configs().index(config) + int(decides)


def _follower_kernel(config: Config, decides: bool) -> ca.Function:
    pose = ca.SX.sym("pose", 3)
    leaders = (ca.SX.sym("leader", 3), ca.SX.sym("second_leader", 3))
    velocities = (ca.SX.sym("velocity", 2), ca.SX.sym("second_velocity", 2))
    desired = ca.SX.sym("desired", 2)
    gains = ca.SX.sym("gains", 3)
    obstacle = ca.SX.sym("obstacle", 3)
    shared = ca.SX.sym("shared", SHARED)
    prior = ca.SX.sym("decisions", DECISIONS)
    h = ca.SX.sym("h")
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
    )
    out = follower_control(config, decides, inputs)
    index = kernel_id(config, decides)
    first = [pose, leaders[0], velocities[0], leaders[1], velocities[1], desired, gains]
    return ca.Function(
        f"formation_kernel_follower_{index // 2}_{index % 2}",
        [*first, obstacle, shared, prior, h],
        [out.velocity, out.sin_gap, out.decided, out.mode, out.obstacle],
        OPTIONS,
    )


def _measure_kernel() -> ca.Function:
    pose, leader = ca.SX.sym("pose", 3), ca.SX.sym("leader", 3)
    desired, d, obstacle = ca.SX.sym("desired", 2), ca.SX.sym("d"), ca.SX.sym("obstacle", 3)
    m = measure(pose, leader, desired, d, obstacle)
    return ca.Function(
        "formation_kernel_measure", [pose, leader, desired, d, obstacle], [m], OPTIONS
    )


def _decide_kernel() -> ca.Function:
    mode, held, current, nearest = (ca.SX.sym(n) for n in ("mode", "held", "current", "nearest"))
    pose, leader, d, leave = (
        ca.SX.sym("pose", 3),
        ca.SX.sym("leader", 3),
        ca.SX.sym("d"),
        ca.SX.sym("exit"),
    )
    new_mode, new_held = decide(mode, held, current, nearest, pose, leader, d, leave)
    return ca.Function(
        "formation_kernel_decide",
        [mode, held, current, nearest, pose, leader, d, leave],
        [new_mode, new_held],
        OPTIONS,
    )


def _sense_kernel() -> ca.Function:
    own, other = ca.SX.sym("own", 3), ca.SX.sym("other", 3)
    noise, d = ca.SX.sym("noise", 2), ca.SX.sym("d")
    seen = measured_leader(own, other, noise, d)
    return ca.Function("formation_kernel_sense", [own, other, noise, d], [seen], OPTIONS)


def _estimate_kernel() -> ca.Function:
    now, before, span = ca.SX.sym("now", 3), ca.SX.sym("before", 3), ca.SX.sym("span")
    velocity = estimated_velocity(now, before, span)
    return ca.Function("formation_kernel_estimate", [now, before, span], [velocity], OPTIONS)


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

    def all(self) -> tuple[ca.Function, ...]:
        """Every kernel, in the generated source's order."""
        return (*self.followers, self.measure, self.decide, self.sense, self.estimate)

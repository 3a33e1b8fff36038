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

from formation.control.interface.signals import DecideIn, FollowerIn, FollowerOut, MeasureIn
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
from formation.control.laws.slots import OBSTACLE, SHARED, Shared
from formation.control.laws.switching import decide, measure

OPTIONS = {"cse": True, "never_inline": True}


def kernel_id(config: Config, decides: bool) -> int:
    """The index of ``config``'s kernel (deciding or not) in :attr:`KernelSet.followers`."""
    return 2 * configs().index(config) + int(decides)


def _follower_kernel(config: Config, decides: bool) -> ca.Function:
    ports = {p: ca.SX.sym(p.label, p.size) for p in FollowerIn}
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
    results = {
        FollowerOut.COMMAND: out.velocity,
        FollowerOut.SIN_GAP: out.sin_gap,
        FollowerOut.DECIDED: out.decided,
        FollowerOut.MODE: out.mode,
        FollowerOut.OBSTACLE_INDEX: out.obstacle,
    }
    index = kernel_id(config, decides)
    return ca.Function(
        f"formation_kernel_follower_{index // 2}_{index % 2}",
        [ports[p] for p in FollowerIn],
        [results[p] for p in FollowerOut],
        [p.label for p in FollowerIn],
        [p.label for p in FollowerOut],
        OPTIONS,
    )


def _label(symbol: ca.SX) -> str:
    """A symbol's name (a vector's elements are ``<name>_<k>``)."""
    first = str(symbol[0].name())
    return first if symbol.is_scalar() else first.rsplit("_", 1)[0]


def _named(name: str, inputs: list[ca.SX], outputs: dict[str, ca.SX]) -> ca.Function:
    """A kernel whose inputs are named as their symbols and whose outputs as given."""
    names_in = [_label(s) for s in inputs]
    return ca.Function(name, inputs, list(outputs.values()), names_in, list(outputs), OPTIONS)


def _measure_kernel() -> ca.Function:
    x = {p: ca.SX.sym(p.label, p.size) for p in MeasureIn}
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
    return _named("formation_kernel_measure", list(x.values()), {"measure": m})


def _decide_kernel() -> ca.Function:
    x = {p: ca.SX.sym(p.label, p.size) for p in DecideIn}
    decided = decide(*x.values())
    return _named("formation_kernel_decide", list(x.values()), {"decided": decided})


def _sense_kernel() -> ca.Function:
    own, other = ca.SX.sym("own", 3), ca.SX.sym("other", 3)
    noise, d = ca.SX.sym("noise", 2), ca.SX.sym("d")
    seen = measured_leader(own, other, noise, d)
    return _named("formation_kernel_sense", [own, other, noise, d], {"seen": seen})


def _estimate_kernel() -> ca.Function:
    now, before, span = ca.SX.sym("now", 3), ca.SX.sym("before", 3), ca.SX.sym("span")
    velocity = estimated_velocity(now, before, span)
    return _named("formation_kernel_estimate", [now, before, span], {"estimate": velocity})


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
    outputs = {"command": command, "status": status}
    return _named("formation_kernel_filter", [*inputs, shared, params], outputs)


def _clearance_kernel() -> ca.Function:
    pose, obstacle = ca.SX.sym("pose", 3), ca.SX.sym("obstacle", OBSTACLE)
    params = ca.SX.sym("params", FILTER_PARAMS)
    gap = clearance(pose, obstacle, params)
    return _named("formation_kernel_clearance", [pose, obstacle, params], {"gap": gap})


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

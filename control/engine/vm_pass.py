"""One pass of the VM's formation step: every follower's decisions and command in the
driver's order (``driver.c``'s ``formation_pass``), each follower kernel called by the
interface's named inputs and outputs (:mod:`formation.control.interface.signals`)."""

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from formation.control.engine.kernels import KernelSet, stage_ids
from formation.control.engine.layout import FormationData
from formation.control.engine.vm_filter import Surroundings, filtered
from formation.control.interface.signals import (
    DecideIn,
    FollowerIn,
    FollowerOut,
    MeasureIn,
    StageIn,
    StageOut,
)
from formation.control.interface.sizes import memory_size
from formation.control.laws.barrier import FilterParam
from formation.control.laws.slots import (
    DESIRED,
    OBSTACLE,
    SWITCH_MEMORY,
    Block,
    Decision,
    Shared,
)

APPLIED = slice(Block.APPLIED.start, Block.APPLIED.start + Block.APPLIED.size)
Observe = Callable[[int, int, int, dict[int, ca.SX]], tuple[ca.SX, ca.SX]]


@dataclass(frozen=True)
class Pass:
    velocity: ca.SX
    sin_gap: ca.SX
    mode: ca.SX
    obstacle: ca.SX
    decisions: ca.SX
    nominal: ca.SX
    filtered: ca.SX
    leader: ca.SX

    def outputs(self) -> list[ca.SX]:
        return [self.velocity, self.sin_gap, self.mode, self.obstacle, self.nominal, self.filtered]


@dataclass(frozen=True)
class Sensed:
    """A pass's obstacles a step before, over ``span`` s, and the lead robot's state and the
    span since its last command."""

    before: ca.SX
    span: ca.SX
    leader: ca.SX
    lead_span: ca.SX
    exact: bool = False
    """Whether the followers measure exactly (not sampled)."""


class FollowerPasses:
    """The passes of ``data``'s followers among ``obstacles`` obstacles, by ``kernels``."""

    def __init__(self, data: FormationData, kernels: KernelSet, obstacles: int) -> None:
        self.data, self.kernels, self.obstacles = data, kernels, obstacles
        self.stages = stage_ids(data.kernel, data.shared)

    def _pass(
        self,
        own_of: Callable[[int], ca.SX],
        observe: Observe,
        lead: ca.SX,
        wanted: ca.SX,
        obstacles: ca.SX,
        prior: ca.SX,
        decide: bool,
        h: ca.SX,
        sensed: Sensed,
        tau: ca.SX | float = 0.0,
    ) -> Pass:
        data, k = self.data, self.kernels
        robots = data.robots
        gap, mode, used = [ca.SX(0.0)] * robots, [ca.SX(0.0)] * robots, [ca.SX(-1.0)] * robots
        stride = data.memory
        decisions = [prior[stride * j : stride * (j + 1)] for j in range(data.followers)]
        disc = [obstacles[OBSTACLE * o : OBSTACLE * (o + 1)] for o in range(self.obstacles)]
        shared = ca.DM(data.shared)
        params = ca.DM(data.filter)
        on = data.filter[FilterParam.ENABLED] > 0.5
        span: ca.SX = h if decide else ca.SX(tau)
        applied = [sensed.leader[0:2]] + [d[APPLIED] for d in decisions]
        around = Surroundings(
            [own_of(i) for i in range(robots)],
            applied,
            disc,
            [sensed.before[OBSTACLE * o : OBSTACLE * (o + 1)] for o in range(self.obstacles)],
            sensed.span,
        )
        status = [ca.SX(0.0)] * robots
        nominal = [lead] + [ca.SX.zeros(2)] * data.followers
        leader = sensed.leader
        command = lead
        if on:
            command, status[0] = filtered(
                k,
                shared,
                params,
                0,
                around,
                lead,
                sensed.leader[0:2],
                sensed.lead_span if decide else span,
            )
        if decide:
            applied[0] = command
            leader = ca.vertcat(command, ca.if_else(status[0] != 0, 1.0, 0.0))
        velocity: dict[int, ca.SX] = {0: command}
        for j in (int(n) for n in data.order):
            me = j + 1
            own = own_of(me)
            seen, heard = [ca.SX.zeros(3), ca.SX.zeros(3)], [ca.SX.zeros(2), ca.SX.zeros(2)]
            for slot in range(2):
                i = int(data.leaders[j, slot])
                if i >= 0:
                    seen[slot], heard[slot] = observe(j, slot, i, velocity)
            mine, size = decisions[j], memory_size(data.configs[j])
            d = ca.DM(data.gains[j, 0])
            desired = wanted[DESIRED * j : DESIRED * (j + 1)]
            obstacle: ca.SX = ca.SX(ca.DM(data.own_obstacle[j]))
            if data.switching[j]:
                if decide:
                    mine = self._switch(mine, size, own, seen[0], desired, d, disc, h)
                obstacle = ca.SX.zeros(OBSTACLE)
                for o in range(self.obstacles):
                    obstacle = ca.if_else(mine[Decision.MODE] == o + 1, disc[o], obstacle)
            given: dict[FollowerIn, ca.SX | ca.DM | float] = {
                FollowerIn.POSE: own,
                FollowerIn.LEADER: seen[0],
                FollowerIn.VELOCITY: heard[0],
                FollowerIn.SECOND_LEADER: seen[1],
                FollowerIn.SECOND_VELOCITY: heard[1],
                FollowerIn.DESIRED: desired,
                FollowerIn.GAINS: ca.DM(data.gains[j]),
                FollowerIn.OBSTACLE: obstacle,
                FollowerIn.SHARED: shared,
                FollowerIn.DECISIONS: mine[:size],
                FollowerIn.H: h,
                FollowerIn.TAU: tau,
            }
            # driver.c's formation_direct: an exact follower that does not switch, filter off
            direct = sensed.exact and not on and not data.switching[j]
            if decide and not direct:
                kernel = k.followers[2 * int(data.kernel[j]) + 1]
                out = kernel.call([ca.SX(given[port]) for port in FollowerIn])
            else:
                staged = _staged(k, given)
                if decide:
                    out = k.deciders[int(self.stages[j])].call(staged)
                else:  # formation_fast_pass: the stage kernel
                    command = k.stages[int(self.stages[j])].call(staged)[StageOut.COMMAND]
                    out = [command, ca.SX(0.0), mine[:size], ca.SX(0.0), ca.SX(-1.0)]
            nominal[me], gap[me] = out[FollowerOut.COMMAND], out[FollowerOut.SIN_GAP]
            mode[me], used[me] = out[FollowerOut.MODE], out[FollowerOut.OBSTACLE_INDEX]
            out_decisions = out[FollowerOut.DECIDED]
            velocity[me] = nominal[me]
            if on:
                last = mine[APPLIED]
                velocity[me], status[me] = filtered(
                    k, shared, params, me, around, nominal[me], last, span
                )
                if decide:
                    tail = out_decisions[Decision.APPLIED_W + 1 :]
                    head = out_decisions[: Decision.APPLIED_V]
                    out_decisions = ca.vertcat(head, velocity[me], tail)
                    applied[me] = velocity[me]
            decisions[j] = ca.vertcat(out_decisions, mine[size:])  # the stride's spare slots
        return Pass(
            ca.vertcat(*(velocity[i] for i in range(robots))),
            ca.vertcat(*gap),
            ca.vertcat(*mode),
            ca.vertcat(*used),
            ca.vertcat(*decisions) if decisions else ca.SX(0, 1),
            ca.vertcat(*nominal),
            ca.vertcat(*status),
            leader,
        )

    def _switch(
        self,
        mine: ca.SX,
        size: int,
        own: ca.SX,
        leader: ca.SX,
        desired: ca.SX,
        d: ca.DM,
        disc: list[ca.SX],
        h: ca.SX,
    ) -> ca.SX:
        shared = self.data.shared
        best: ca.SX = ca.SX(shared[Shared.ENTER])
        # Where the held obstacle is not measured, far (controller.c's FORMATION_FAR).
        nearest, current = ca.SX(0.0), ca.SX(1e30)
        everyone = ca.DM(shared)
        for o, obstacle in enumerate(disc):
            measured: dict[MeasureIn, ca.SX | ca.DM] = {
                MeasureIn.POSE: own,
                MeasureIn.LEADER: leader,
                MeasureIn.DESIRED: desired,
                MeasureIn.D: d,
                MeasureIn.OBSTACLE: obstacle,
                MeasureIn.SHARED: everyone,
            }
            m = self.kernels.measure.call([ca.SX(measured[port]) for port in MeasureIn])[0]
            current = ca.if_else(mine[Decision.MODE] == o + 1, m, current)
            closer = m < best
            best = ca.if_else(closer, m, best)
            nearest = ca.if_else(closer, o + 1, nearest)
        frame = ca.SX.zeros(Block.FRAME.size)  # controller.c's formation_no_frame
        if size > Block.FRAME.start:
            frame = mine[Block.FRAME.start : Block.FRAME.end]
        given: dict[DecideIn, ca.SX | ca.DM] = {
            DecideIn.DECISIONS: mine[:SWITCH_MEMORY],
            DecideIn.FRAME: frame,
            DecideIn.CURRENT: current,
            DecideIn.NEAREST: nearest,
            DecideIn.POSE: own,
            DecideIn.LEADER: leader,
            DecideIn.DESIRED: desired,
            DecideIn.D: d,
            DecideIn.SHARED: everyone,
            DecideIn.H: h,
        }
        decided: ca.SX = self.kernels.decide.call([ca.SX(given[port]) for port in DecideIn])[0]
        return ca.vertcat(decided, mine[SWITCH_MEMORY:])


def _staged(k: KernelSet, given: dict[FollowerIn, ca.SX | ca.DM | float]) -> list[ca.SX]:
    """A stage kernel's inputs from a follower kernel's: each pose's heading's cosine and sine
    beside it, and the desired bearing's at the stage (``formation_bearing``'s, through a
    kernel: an expression of it would be simplified at ``tau = 0``)."""

    def trig(port: FollowerIn) -> ca.SX:
        theta = ca.SX(given[port])[2]
        return ca.vertcat(ca.cos(theta), ca.sin(theta))

    desired, tau = ca.SX(given[FollowerIn.DESIRED]), ca.SX(given[FollowerIn.TAU])
    staged: dict[StageIn, ca.SX] = {
        StageIn.POSE_TRIG: trig(FollowerIn.POSE),
        StageIn.LEADER_TRIG: trig(FollowerIn.LEADER),
        StageIn.SECOND_LEADER_TRIG: trig(FollowerIn.SECOND_LEADER),
        StageIn.BEARING: k.bearing.call([desired, tau])[0],
    }
    for port in StageIn:
        if port not in staged:
            staged[port] = ca.SX(given[FollowerIn[port.name]])
    return [staged[port] for port in StageIn]

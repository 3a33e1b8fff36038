"""The engine on CasADi's virtual machine, for machines without a C compiler: the formation's
step composed from the same kernels the C driver calls (call nodes, so it is built in time
linear in the team), in the same order, so both backends compute the same numbers bit for bit.
It mirrors ``driver.c`` line by line: read them side by side."""

from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formation.control.engine.binding import CODE_DTYPE, MODE_DTYPE, Rollout, Sampling
from formation.control.engine.boundary import check_rollout
from formation.control.engine.kernels import KernelSet
from formation.control.engine.layout import FormationData
from formation.control.engine.vm_pass import FollowerPasses, Observe, Sensed
from formation.control.laws.sensing import NOISE_PER_LEADER, SLOTS
from formation.control.laws.slots import DESIRED, OBSTACLE

NOISE = SLOTS * NOISE_PER_LEADER
"""Noise samples per follower and step: ``[l, ψ, v, ω]`` for each leader slot."""


LEADER = 3
"""The lead robot's state after the decisions: its last applied command and whether it holds
it (the filter changed it at its last tick)."""


def _rhs(x: ca.SX, u: ca.SX, robots: int) -> ca.SX:
    parts = []
    for i in range(robots):
        theta, v = x[3 * i + 2], u[2 * i]
        parts += [v * ca.cos(theta), v * ca.sin(theta), u[2 * i + 1]]
    return ca.vertcat(*parts)


class VirtualMachine(FollowerPasses):
    """The rollout of ``data`` among ``obstacles`` obstacles on the VM; its functions are
    built on first use and kept."""

    def __init__(self, data: FormationData, kernels: KernelSet, obstacles: int) -> None:
        super().__init__(data, kernels, obstacles)
        self._steps: dict[int, ca.Function] = {}
        self._sampled: dict[tuple[bool, bool], ca.Function] = {}

    def _exact_observe(self, x: ca.SX) -> Observe:
        def observe(j: int, slot: int, i: int, velocity: dict[int, ca.SX]) -> tuple[ca.SX, ca.SX]:
            return x[3 * i : 3 * i + 3], velocity[i]

        return observe

    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        data = self.data
        state = ca.SX.sym("state", 3 * data.robots + data.memory * data.followers + LEADER)
        wanted = ca.SX.sym("desired", DESIRED * data.followers)
        obstacles = ca.SX.sym("obstacles", OBSTACLE * self.obstacles)
        return state, wanted, obstacles, ca.SX.sym("h")

    def _split(self, state: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Poses, decisions and the lead robot's state."""
        robots = self.data.robots
        return state[: 3 * robots], state[3 * robots : -LEADER], state[-LEADER:]

    def _before(self) -> tuple[ca.SX, ca.SX]:
        return ca.SX.sym("before", OBSTACLE * self.obstacles), ca.SX.sym("obstacle_span")

    @cached_property
    def exact_step(self) -> ca.Function:
        """``(state, lead (6), desired, obstacles, h) -> (next state, velocity, sin_gap,
        mode, obstacle)``; the state stacks the poses (3R) and the decisions (``data.memory``
        a follower)."""
        robots = self.data.robots
        state, wanted, obstacles, h = self._symbols()
        before, obstacle_span = self._before()
        lead = ca.SX.sym("lead", 6)
        x, prior, leader = self._split(state)
        own = lambda i: x[3 * i : 3 * i + 3]  # noqa: E731
        sensed = Sensed(before, obstacle_span, leader, h, exact=True)
        first = self._pass(
            own,
            self._exact_observe(x),
            lead[0:2],
            wanted,
            obstacles,
            prior,
            True,
            h,
            sensed,
        )
        sensed = Sensed(before, obstacle_span, first.leader, h, exact=True)
        slopes = [_rhs(x, first.velocity, robots)]
        for stage, (step, at) in enumerate(((0.5, 2), (0.5, 2), (1.0, 4)), start=1):
            xs = x + (step * h) * slopes[stage - 1]
            own_s = lambda i, xs=xs: xs[3 * i : 3 * i + 3]  # noqa: E731
            later = self._pass(
                own_s,
                self._exact_observe(xs),
                lead[at : at + 2],
                wanted,
                obstacles,
                first.decisions,
                False,
                h,
                sensed,
                step * h,
            )
            slopes.append(_rhs(xs, later.velocity, robots))
        k1, k2, k3, k4 = slopes
        nxt = x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function(
            "vm_step",
            [state, lead, wanted, obstacles, before, obstacle_span, h],
            [ca.vertcat(nxt, first.decisions, first.leader), *first.outputs()],
        )

    @cached_property
    def exact_controls(self) -> ca.Function:
        """The first stage's outputs at a state, decisions made with ``h = 0`` (the last
        sample)."""
        state, wanted, obstacles, _ = self._symbols()
        before, obstacle_span = self._before()
        lead = ca.SX.sym("lead", 2)
        x, prior, leader = self._split(state)
        own = lambda i: x[3 * i : 3 * i + 3]  # noqa: E731
        zero = ca.SX(0.0)
        sensed = Sensed(before, obstacle_span, leader, zero, exact=True)
        out = self._pass(
            own,
            self._exact_observe(x),
            lead,
            wanted,
            obstacles,
            prior,
            True,
            zero,
            sensed,
        )
        return ca.Function(
            "vm_controls",
            [state, lead, wanted, obstacles, before, obstacle_span],
            out.outputs(),
        )

    def sampled_step(self, sampling: Sampling) -> ca.Function:
        """``(state, measured (3R), earlier (3R), heard (2R), noise (8F), earlier noise (8F),
        span, lead (6), desired, obstacles, h, tick) -> (next state, velocity, sin_gap, mode,
        obstacle)``: a control tick of ``tick`` s, then a step of ``h`` s with the followers'
        commands held; one per way of hearing the leaders (estimated, or broadcast with a delay
        or without)."""
        key = (sampling.estimate, sampling.delay > 0)
        if key not in self._sampled:
            self._sampled[key] = self._sampled_step(*key)
        return self._sampled[key]

    def _sampled_step(self, estimate: bool, delayed: bool) -> ca.Function:
        data = self.data
        robots = data.robots
        state, wanted, obstacles, h = self._symbols()
        measured, earlier = ca.SX.sym("measured", 3 * robots), ca.SX.sym("earlier", 3 * robots)
        heard_in = ca.SX.sym("heard", 2 * robots)
        noise = ca.SX.sym("noise", NOISE * data.followers)
        earlier_noise = ca.SX.sym("earlier_noise", NOISE * data.followers)
        span, lead = ca.SX.sym("span"), ca.SX.sym("lead", 6)
        x, prior, leader = self._split(state)
        before, obstacle_span = self._before()
        k = self.kernels

        def pose(source: ca.SX, i: int) -> ca.SX:
            return source[3 * i : 3 * i + 3]

        def observe(j: int, slot: int, i: int, velocity: dict[int, ca.SX]) -> tuple[ca.SX, ca.SX]:
            d = ca.DM(data.gains[j, 0])
            at = NOISE * j + NOISE_PER_LEADER * slot
            seen = k.sense(pose(measured, j + 1), pose(measured, i), noise[at : at + 2], d)
            if estimate:
                before = k.sense(
                    pose(earlier, j + 1), pose(earlier, i), earlier_noise[at : at + 2], d
                )
                return seen, k.estimate(seen, before, span)
            source = heard_in[2 * i : 2 * i + 2] if delayed else velocity[i]
            return seen, source + noise[at + 2 : at + 4]

        own = lambda i: pose(measured, i)  # noqa: E731
        tick = ca.SX.sym("tick")
        sensed = Sensed(before, obstacle_span, leader, tick)
        held = self._pass(own, observe, lead[0:2], wanted, obstacles, prior, True, tick, sensed)
        hold = held.leader[2]
        nxt = self._integrate(x, held.velocity, lead, h, hold)
        after = ca.vertcat(ca.if_else(hold > 0.5, held.leader[0:2], lead[4:6]), hold)
        inputs = [state, measured, earlier, heard_in, noise, earlier_noise, span, lead]
        return ca.Function(
            "vm_sampled_step",
            [*inputs, wanted, obstacles, before, obstacle_span, h, tick],
            [ca.vertcat(nxt, held.decisions, after), *held.outputs()],
        )

    def _integrate(self, x: ca.SX, velocity: ca.SX, lead: ca.SX, h: ca.SX, hold: ca.SX) -> ca.SX:
        """One RK4 step of the poses ``x``, the followers holding ``velocity[2:]``, the lead
        robot ``velocity[0:2]`` first, then its stage velocities ``lead`` (6) unless it
        ``hold`` s its command (formation_sampled_lead)."""
        robots = self.data.robots
        slopes: list[ca.SX] = []
        for stage, (step, at) in enumerate(((0.0, 0), (0.5, 2), (0.5, 2), (1.0, 4))):
            first = velocity[0:2]
            if stage > 0:
                first = ca.if_else(hold > 0.5, velocity[0:2], lead[at : at + 2])
            u = ca.vertcat(first, velocity[2:])
            xs = x if stage == 0 else x + (step * h) * slopes[-1]
            slopes.append(_rhs(xs, u, robots))
        k1, k2, k3, k4 = slopes
        return x + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)

    @cached_property
    def held_step(self) -> ca.Function:
        """``(poses (3R), velocity (2R), lead (6), h, hold) -> next poses``: a step between
        control ticks, every follower holding its command (the lead robot too if ``hold``)."""
        robots = self.data.robots
        x, velocity = ca.SX.sym("x", 3 * robots), ca.SX.sym("velocity", 2 * robots)
        lead, h, hold = ca.SX.sym("lead", 6), ca.SX.sym("h"), ca.SX.sym("hold")
        nxt = self._integrate(x, velocity, lead, h, hold)
        return ca.Function("vm_held_step", [x, velocity, lead, h, hold], [nxt])

    def run(
        self,
        pose0: NDArray[np.float64],
        lead: NDArray[np.float64],
        desired: NDArray[np.float64],
        obstacles: NDArray[np.float64],
        h: float,
        sampling: Sampling | None = None,
    ) -> Rollout:
        """As :meth:`CompiledEngine.run`."""
        steps, data = lead.shape[0], self.data
        check_rollout(data, pose0, lead, desired, obstacles, h, sampling)
        if obstacles.shape[-2] != self.obstacles:
            raise ValueError(
                f"this machine takes {self.obstacles} obstacles, not {obstacles.shape[-2]}"
            )
        wanted = np.broadcast_to(desired, (steps, data.followers, DESIRED)).reshape(steps, -1)
        moving = np.broadcast_to(obstacles, (steps, self.obstacles, OBSTACLE)).reshape(steps, -1)
        leader = [*data.leader_command, 0.0]
        state0 = np.concatenate([np.ravel(pose0), data.decisions.ravel(), leader])
        if sampling is None:
            outputs = self._run_exact(state0, lead, wanted, moving, h)
        else:
            outputs = self._run_sampled(state0, lead, wanted, moving, h, sampling)
        state, velocity, gap, mode, used, nominal, status = outputs
        robots = data.robots
        return Rollout(
            pose=state[:, : 3 * robots].reshape(-1, robots, 3),
            control=velocity.reshape(-1, robots, 2),
            sin_gap=gap,
            mode=np.rint(mode).astype(MODE_DTYPE),
            obstacle=np.rint(used).astype(CODE_DTYPE),
            nominal=nominal.reshape(-1, robots, 2),
            filtered=status,
            decisions=state[-1, 3 * robots : -LEADER].reshape(data.followers, data.memory),
        )

    def _first_before(self, moving: NDArray[np.float64]) -> NDArray[np.float64]:
        """The obstacles' row a step before the first (1, O·6): the data's, or the first's."""
        if self.data.obstacle_before.size:
            return np.reshape(self.data.obstacle_before, (1, -1)).astype(float)
        return moving[:1]

    def _run_exact(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        wanted: NDArray[np.float64],
        moving: NDArray[np.float64],
        h: float,
    ) -> list[NDArray[np.float64]]:
        steps = lead.shape[0]
        if steps not in self._steps:
            self._steps[steps] = self.exact_step.mapaccum("vm_rollout", steps)
        before = np.concatenate([self._first_before(moving), moving[:-1]])
        spans = np.where(np.arange(steps) > 0, h, 0.0)
        if self.data.obstacle_before.size:
            spans[0] = h
        result = self._steps[steps](
            state0, lead.reshape(steps, 6).T, wanted.T, moving.T, before.T, spans[None], h
        )
        states, rest = np.asarray(result[0]), result[1:]
        final = self.exact_controls(
            states[:, -1], lead[-1].ravel()[4:6], wanted[-1], moving[-1], before[-1], spans[-1]
        )
        out = [np.concatenate([state0[None], states.T])]
        for series, last in zip(rest, final, strict=True):
            out.append(np.concatenate([np.asarray(series).T, np.asarray(last).T]))
        return out

    def _run_sampled(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        wanted: NDArray[np.float64],
        moving: NDArray[np.float64],
        h: float,
        sampling: Sampling,
    ) -> list[NDArray[np.float64]]:
        """Step by step, as ``formation_engine_sampled`` does it."""
        steps, robots = lead.shape[0], self.data.robots
        step = self.sampled_step(sampling)
        first = self._first_before(moving)
        stages = lead.reshape(steps, 6)
        last = np.tile(stages[-1, 4:6], 3)
        noise = sampling.noise.reshape(steps + 1, -1)
        prior = sampling.prior_velocity.ravel()
        state = np.empty((steps + 1, state0.size))
        sizes = (2 * robots, robots, robots, robots, 2 * robots, robots)
        outputs = [np.empty((steps + 1, size)) for size in sizes]
        state[0] = state0
        delay, window, ticks = sampling.delay, sampling.window, sampling.ticks
        for k in range(steps + 1):
            lead_k = stages[k] if k < steps else last
            row = min(k, steps - 1)
            if k % ticks:  # between ticks, as in formation_engine_sampled
                for out in outputs:
                    out[k] = out[k - 1]
                leader = state[k, -LEADER:]
                holds = leader[2] > 0.5
                outputs[0][k, 0:2] = leader[0:2] if holds else lead_k[0:2]
                outputs[4][k, 0:2] = lead_k[0:2]
                if k < steps:
                    poses = self.held_step(
                        state[k, : 3 * robots], outputs[0][k], lead_k, h, leader[2]
                    )
                    state[k + 1, : 3 * robots] = np.asarray(poses).ravel()
                    state[k + 1, 3 * robots :] = state[k, 3 * robots :]
                    if not holds:
                        state[k + 1, -LEADER:] = [lead_k[4], lead_k[5], 0.0]
                continue
            m = max(k - delay, 0)
            e = max(m - window, 0)
            heard = outputs[0][m] if delay > 0 and k - delay >= 0 else prior
            result = step(
                state[k],
                state[m, : 3 * robots],
                state[e, : 3 * robots],
                heard,
                noise[k],
                noise[max(k - window, 0)],
                (m - e) * h,
                lead_k,
                wanted[row],
                moving[row],
                moving[row - 1] if row > 0 else first[0],
                h if row > 0 or self.data.obstacle_before.size else 0.0,
                h,
                h * ticks,
            )
            if k < steps:
                state[k + 1] = np.asarray(result[0]).ravel()
            for out, value in zip(outputs, result[1:], strict=True):
                out[k] = np.asarray(value).ravel()
        return [state, *outputs]

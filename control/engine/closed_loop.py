"""The symbolic closed loop of a formation's structure: every robot a unicycle, the followers'
controls computed in topological order of the formation graph, each leader's velocity fed to
its followers, l–ψ followers switching to l–l near obstacles, and (with ``safety``) followers
holding behind a stopped leader and l–l followers falling back to l–ψ near their singularity.

Without ``sensing`` the controls are computed at every RK4 stage from the exact poses. With
``sensing`` every follower is a sampled-data controller: it computes its control once per step
from its (noisy, delayed) measurements and holds it over the step (``control.sensing``).

The structure (graph, laws, number of obstacles, which options are on) is symbolic; every
number (shapes, gains, d, limits, obstacle positions and sizes, thresholds, dt) is a runtime
input, so one built closed loop serves every formation with the same structure."""

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from formation.control.engine.settings import LoopSettings
from formation.control.laws.ll import ll_control, ll_obstacle_control
from formation.control.laws.lpsi import lpsi_control, lpsi_shape
from formation.control.laws.safety import (
    fallback_shape,
    hold_control,
    place_sine,
    singular_transition,
    stop_transition,
)
from formation.control.laws.sensing import (
    NOISE_PER_LEADER,
    SLOTS,
    estimated_velocity,
    measured_leader,
)
from formation.control.laws.switching import transition
from formation.control.model.formation import Formation, Law, LLaw, LObstacleLaw, LPsiLaw
from formation.control.model.unicycle import unicycle_rhs
from numpy.typing import ArrayLike, NDArray

NO_LIMIT = 1e300
"""Stands for an absent actuator limit (finite, so generated C needs no infinity)."""
OPTIONS = {"cse": True}
SHARED = 8
INLINE_ROBOTS = 32
"""Up to this many robots the followers' laws are inlined into one function (the fastest
code); beyond it each is a call of a function shared by its kind (generated C that compiles in
time linear in the team, about 1.8 times slower to run)."""
"""Shared parameters before the obstacles: limits, switching and safety thresholds."""

Pose = Callable[[int], ca.SX]
Seen = Callable[[int, int, int], ca.SX]
Heard = Callable[[int, int, int, ca.SX], ca.SX]


STAGE_OFFSETS = (0.0, 0.5, 0.5, 1.0)
"""RK4's stage times as fractions of the step."""


def _stage_leads(lead: ca.SX) -> list[ca.SX]:
    """The leader's ``[v, ω]`` at the four RK4 stages from its values at the step's start,
    middle and end (6)."""
    return [lead[0:2], lead[2:4], lead[2:4], lead[4:6]]


def _column(items: list[ca.SX]) -> ca.SX:
    return ca.vertcat(*items) if items else ca.SX(0, 1)


@dataclass
class _Decisions:
    """Per step, held over it: switching modes and held distances (S each), stop flags and
    slow-leader timers (F each with safety) and singular fallback flags and sides (one per l–l
    follower with safety)."""

    modes: list[ca.SX]
    holds: list[ca.SX]
    stops: list[ca.SX]
    timers: list[ca.SX]
    singular: list[ca.SX]
    sides: list[ca.SX]

    def state(self) -> list[ca.SX]:
        parts = (self.modes, self.holds, self.stops, self.timers, self.singular, self.sides)
        return [x for part in parts for x in part]

    def flags(self) -> ca.SX:
        return _column([*self.modes, *self.stops, *self.singular])


class ClosedLoop:
    """The closed loop of a formation among ``obstacles``, with ``switching``, ``safety`` and
    ``sensing`` or without; ``inline`` (default: up to ``INLINE_ROBOTS`` robots) inlines the
    followers' laws instead of calling one function per kind of follower.

    The rolled-out ``state`` stacks every robot's pose (3R), then for each switching follower
    its mode (0: l–ψ, j + 1: l–l on obstacle j) and the leader distance it holds in l–l (2S),
    then with ``safety`` each follower's stop flag and slow-leader timer (2F) and each l–l
    follower's fallback flag and side (2Q). :meth:`flag_layout` tells what the ``modes``
    outputs are.

    ``step`` and ``controls`` take, in this order: the state, the leader's velocity ``[v, ω]``
    (2, or 6 for the three RK4 stage times), the followers' ``desired`` shapes (2F), the
    ``params`` vector (see :meth:`params`), and for a step its length ``h`` (s). With
    ``sensing``, ``step`` also takes after the state the measured poses (3R, ``delay`` steps
    old), the poses ``window`` steps before those, every robot's measured velocity (2R, ``delay``
    steps old), the noise of this and of the earlier measurement (8F each) and the time
    ``span`` (s) between the two measurements (0: no earlier one). They return the
    next state (steps only), every robot's ``[v, ω]`` (2R), the l–l determinants sin(γ1 − γ2)
    (R, 0 for other laws) and the flags in effect."""

    def __init__(
        self,
        formation: Formation,
        settings: LoopSettings = LoopSettings(),
        *,
        inline: bool | None = None,
    ) -> None:
        self.formation = formation
        self.settings = settings
        self.obstacles = settings.obstacles
        switching, safety, sensing = settings.switching, settings.safety, settings.sensing
        self.switching = switching
        self.safety = safety
        self.sensing = sensing
        self.robots = len(formation.names)
        self.followers = len(formation.followers)
        on = switching is not None and bool(self.obstacles)
        self.switchable = tuple(
            j for j, f in enumerate(formation.followers) if on and isinstance(f.law, LPsiLaw)
        )
        guarded = safety is not None
        self.stoppable = tuple(range(self.followers)) if guarded else ()
        self.guarded = tuple(
            j
            for j, f in enumerate(formation.followers)
            if guarded and (isinstance(f.law, LLaw) or j in self.switchable)
        )
        s, p, q = len(self.switchable), len(self.stoppable), len(self.guarded)
        self.n_state = 3 * self.robots + 2 * (s + p + q)
        self.n_noise = SLOTS * NOISE_PER_LEADER * self.followers
        self._param_slices = self._layout()
        self._kernels: dict[tuple[object, ...], ca.Function] = {}
        self.inline = len(formation.names) <= INLINE_ROBOTS if inline is None else inline
        self.n_params = SHARED + 3 * len(self.obstacles)
        self.n_params += sum(stop - start for start, stop in self._param_slices)
        self.controls = self._controls_function()
        self.step = self._sampled_step_function() if sensing else self._step_function()

    def _layout(self) -> list[tuple[int, int]]:
        slices, start = [], SHARED + 3 * len(self.obstacles)
        for f in self.formation.followers:
            size = 6 if isinstance(f.law, LObstacleLaw) else 3
            slices.append((start, start + size))
            start += size
        return slices

    def params(self) -> NDArray[np.float64]:
        """``[v_max, w_max, distance, exit distance, stop speed, dwell, singular enter,
        singular exit, (x, y, radius) per obstacle]``, then per follower
        ``[d, α1, α2]`` (and ``[x, y, radius]`` of its obstacle for l-obstacle). Switching's
        held clearance is the second desired value of l-obstacle mode."""
        fm, sw = self.formation, self.switching
        values = [
            NO_LIMIT if fm.v_max is None else fm.v_max,
            NO_LIMIT if fm.w_max is None else fm.w_max,
            0.0 if sw is None else sw.distance,
            0.0 if sw is None else sw.exit_distance,
            *([0.0] * 4 if self.safety is None else self.safety.values()),
        ]
        for o in self.obstacles:
            values += [*o.center, o.radius]
        for f in fm.followers:
            values += [fm.d, *f.gains]
            if isinstance(f.law, LObstacleLaw):
                values += [*f.law.obstacle.center, f.law.obstacle.radius]
        return np.asarray(values, dtype=float)

    def desired(self) -> NDArray[np.float64]:
        """The followers' desired shapes ``(F, 2)`` as given by their laws."""
        shapes = [f.law.desired for f in self.formation.followers]
        return np.array(shapes, dtype=float).reshape(-1, 2)

    def initial_state(self, poses: ArrayLike) -> NDArray[np.float64]:
        """The state of ``poses`` (R, 3), every follower in its own law."""
        pose = np.asarray(poses, dtype=float).reshape(self.robots, 3)
        held = [self.formation.followers[j].law.desired[0] for j in self.switchable]
        rest = np.zeros(self.n_state - 3 * self.robots - 2 * len(self.switchable))
        modes = np.zeros(len(self.switchable))
        return np.concatenate([pose.ravel(), modes, np.asarray(held, dtype=float), rest])

    def split_state(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """Poses ``(..., R, 3)`` of states ``(..., n_state)``."""
        return state[..., : 3 * self.robots].reshape(*state.shape[:-1], self.robots, 3)

    def flag_layout(self) -> tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]:
        """Follower indices of the ``modes`` outputs, in order: switching modes, stop flags,
        singular fallback flags."""
        return self.switchable, self.stoppable, self.guarded

    def _prior(self, state: ca.SX) -> _Decisions:
        r = 3 * self.robots
        s, p, q = len(self.switchable), len(self.stoppable), len(self.guarded)
        cut = np.cumsum([r, s, s, p, p, q, q])

        def part(k: int) -> list[ca.SX]:
            return [state[i] for i in range(int(cut[k]), int(cut[k + 1]))]

        return _Decisions(part(0), part(1), part(2), part(3), part(4), part(5))

    def _pass(
        self,
        own: Pose,
        seen: Seen,
        heard: Heard,
        prior: _Decisions,
        decide: bool,
        lead: ca.SX,
        desired: ca.SX,
        params: ca.SX,
        h: ca.SX,
    ) -> tuple[ca.SX, ca.SX, _Decisions]:
        """Every robot's saturated ``[v, ω]`` (2R), the l–l determinants (R) and the decisions
        (made now when ``decide``, else ``prior``), followers in topological order. ``own(i)``
        is the pose robot i steers by, ``seen(j, i, slot)`` leader i's pose as follower j sees
        it and ``heard(j, i, slot, v)`` its velocity (``v`` the one it drives with); ``h`` the
        step's length, for the timers. Each follower's control is a function shared by the
        followers of its kind (:meth:`_kernel`), inlined or called (see ``inline``)."""
        fm = self.formation
        velocity: dict[int, ca.SX] = {0: lead}
        sin_gap = [ca.SX(0.0) for _ in range(self.robots)]
        made = _Decisions([], [], [], [], [], [])
        shared = params[: SHARED + 3 * len(self.obstacles)]
        for j in fm.order:
            f, me = fm.followers[j], j + 1
            start, stop = self._param_slices[j]
            leaders = [fm.index(n) for n in f.law.leaders]
            inputs = [
                own(me),
                ca.vertcat(*(seen(j, i, slot) for slot, i in enumerate(leaders))),
                ca.vertcat(*(heard(j, i, slot, velocity[i]) for slot, i in enumerate(leaders))),
                desired[2 * j : 2 * j + 2],
                params[start:stop],
                shared,
                _column(self._prior_of(prior, j)),
                h,
            ]
            u, sin_gap[me], decided = self._kernel(j, decide)(*inputs)
            velocity[me] = u
            self._record(made, j, [decided[k] for k in range(decided.numel())])
        controls = ca.vertcat(*(velocity[i] for i in range(self.robots)))
        return controls, ca.vertcat(*sin_gap), self._ordered(made)

    def _slots(self, j: int) -> tuple[bool, bool, bool]:
        """Which decisions follower ``j`` carries: switching, stop, singular fallback."""
        return (j in self.switchable, j in self.stoppable, j in self.guarded)

    def _prior_of(self, prior: _Decisions, j: int) -> list[ca.SX]:
        switch, stop, guard = self._slots(j)
        values: list[ca.SX] = []
        if switch:
            k = self.switchable.index(j)
            values += [prior.modes[k], prior.holds[k]]
        if stop:
            k = self.stoppable.index(j)
            values += [prior.stops[k], prior.timers[k]]
        if guard:
            k = self.guarded.index(j)
            values += [prior.singular[k], prior.sides[k]]
        return values

    def _record(self, made: _Decisions, j: int, values: list[ca.SX]) -> None:
        switch, stop, guard = self._slots(j)
        if switch:
            made.modes.append(values.pop(0))
            made.holds.append(values.pop(0))
        if stop:
            made.stops.append(values.pop(0))
            made.timers.append(values.pop(0))
        if guard:
            made.singular.append(values.pop(0))
            made.sides.append(values.pop(0))

    def _kernel(self, j: int, decide: bool) -> ca.Function:
        """The control of follower ``j`` as a function ``(pose, leader poses, their
        velocities, desired, its params, shared params, its prior decisions, h) -> (saturated
        [v, ω], sin(γ1 − γ2), its decisions)``, built once per kind of follower."""
        law = self.formation.followers[j].law
        key = (law.kind, self._slots(j), decide)
        if key in self._kernels:
            return self._kernels[key]
        leaders = len(law.leaders)
        start, stop = self._param_slices[j]
        pose = ca.SX.sym("pose", 3)
        seen = ca.SX.sym("leaders", 3 * leaders)
        heard = ca.SX.sym("velocities", 2 * leaders)
        wanted = ca.SX.sym("desired", 2)
        own_params = ca.SX.sym("params", stop - start)
        shared = ca.SX.sym("shared", SHARED + 3 * len(self.obstacles))
        prior = ca.SX.sym("prior", 2 * sum(self._slots(j)))
        h = ca.SX.sym("h")
        u, gap, decided = self._follower(
            law,
            self._slots(j),
            decide,
            pose,
            [seen[3 * k : 3 * k + 3] for k in range(leaders)],
            [heard[2 * k : 2 * k + 2] for k in range(leaders)],
            wanted,
            own_params,
            shared,
            [prior[k] for k in range(prior.numel())],
            h,
        )
        name = f"follower_{law.kind.replace('-', '_')}_{len(self._kernels)}"
        kernel = ca.Function(
            name,
            [pose, seen, heard, wanted, own_params, shared, prior, h],
            [u, gap, _column(decided)],
            {"never_inline": not self.inline, "cse": True},
        )
        self._kernels[key] = kernel
        return kernel

    def _follower(
        self,
        law: Law,
        slots: tuple[bool, bool, bool],
        decide: bool,
        pose: ca.SX,
        leaders: list[ca.SX],
        heard: list[ca.SX],
        wanted: ca.SX,
        own_params: ca.SX,
        shared: ca.SX,
        prior: list[ca.SX],
        h: ca.SX,
    ) -> tuple[ca.SX, ca.SX, list[ca.SX]]:
        """One follower's saturated control, its l–l determinant and its decisions."""
        switch, stop, guard = slots
        gains = own_params[:3]
        obstacles = [
            shared[SHARED + 3 * i : SHARED + 3 * i + 3] for i in range(len(self.obstacles))
        ]
        clearance = 0.0 if self.switching is None else self.switching.held_clearance
        decided: list[ca.SX] = []
        gap: ca.SX = ca.SX(0.0)
        leader, heard_v = leaders[0], heard[0]
        hold_distance: ca.SX = wanted[0]
        if isinstance(law, LPsiLaw):
            u = lpsi_control(pose, leader, heard_v, wanted, gains)
            if switch:
                mode, held = prior[0], prior[1]
                if decide:
                    mode, held = transition(
                        mode, held, pose, leader, wanted, gains[0], shared[2:4], obstacles
                    )
                decided += [mode, held]
                for i, obstacle in enumerate(obstacles):
                    u_obstacle, obstacle_gap = ll_obstacle_control(
                        pose, leader, heard_v, obstacle, ca.vertcat(held, clearance), gains
                    )
                    u = ca.if_else(mode == i + 1, u_obstacle, u)
                    gap = ca.if_else(mode == i + 1, obstacle_gap, gap)
                hold_distance = ca.if_else(mode > 0, held, wanted[0])
                if guard:
                    centre, radius = ca.SX.zeros(3), ca.SX(0.0)
                    for i, obstacle in enumerate(obstacles):
                        chosen = mode == i + 1
                        centre = ca.if_else(chosen, ca.vertcat(obstacle[:2], 0), centre)
                        radius = ca.if_else(chosen, obstacle[2], radius)
                    u, flags = self._fallback(
                        pose,
                        (leader, centre),
                        (heard_v, ca.SX.zeros(2)),
                        u,
                        gap,
                        prior[-2:],
                        decide,
                        ca.vertcat(held, clearance + radius),
                        shared,
                        gains,
                        active=mode > 0,
                    )
            speed = heard_v[0]
        elif isinstance(law, LLaw):
            u, gap = ll_control(pose, leader, heard_v, leaders[1], heard[1], wanted, gains)
            if guard:
                u, flags = self._fallback(
                    pose,
                    (leader, leaders[1]),
                    (heard_v, heard[1]),
                    u,
                    gap,
                    prior[-2:],
                    decide,
                    wanted,
                    shared,
                    gains,
                )
            speed = ca.fmin(heard_v[0], heard[1][0])
        else:
            u, gap = ll_obstacle_control(pose, leader, heard_v, own_params[3:6], wanted, gains)
            speed = heard_v[0]
        if stop:
            at = 2 if switch else 0
            held_stop, timer = prior[at], prior[at + 1]
            if decide:
                held_stop, timer = stop_transition(held_stop, timer, speed, shared[4:6], h)
            decided += [held_stop, timer]
            u = ca.if_else(held_stop > 0.5, hold_control(pose, leader, hold_distance, gains), u)
        if guard:
            decided += flags
        v_max, w_max = shared[0], shared[1]
        saturated = ca.vertcat(
            ca.fmax(-v_max, ca.fmin(v_max, u[0])), ca.fmax(-w_max, ca.fmin(w_max, u[1]))
        )
        return saturated, gap, decided

    def _fallback(
        self,
        pose: ca.SX,
        leaders: tuple[ca.SX, ca.SX],
        velocities: tuple[ca.SX, ca.SX],
        u: ca.SX,
        sin_gap: ca.SX,
        prior: list[ca.SX],
        decide: bool,
        wanted: ca.SX,
        shared: ca.SX,
        gains: ca.SX,
        active: ca.SX | None = None,
    ) -> tuple[ca.SX, list[ca.SX]]:
        """The l–l control ``u``, or l–ψ on the nearer leader near the singular configuration,
        and the fallback's ``[flag, side]``. ``active`` given, the second leader is an obstacle
        (a static pose of zero heading): the fallback is on the first leader and only while
        ``active`` (the obstacle law runs)."""
        flag, side = prior[0], prior[1]
        exit_threshold = shared[7]
        if decide:
            l1, _, _ = lpsi_shape(pose, leaders[0], gains[0])
            l2, _, _ = lpsi_shape(pose, leaders[1], gains[0])
            place_sin = place_sine(*leaders, wanted)
            if active is not None:
                l1, l2 = ca.SX(0.0), ca.SX(1.0)
            flag, side = singular_transition(flag, side, sin_gap, place_sin, (l1, l2), shared[6:8])
            if active is not None:
                flag = ca.if_else(active, flag, 0)
        shape = fallback_shape(*leaders, wanted, flag, side, exit_threshold)
        second = flag > 1.5
        near = ca.if_else(second, leaders[1], leaders[0])
        near_velocity = ca.if_else(second, velocities[1], velocities[0])
        u_fallback = lpsi_control(pose, near, near_velocity, shape, gains)
        return ca.if_else(flag > 0.5, u_fallback, u), [flag, side]

    def _ordered(self, made: _Decisions) -> _Decisions:
        """Decisions made in topological order, put back in index order."""
        fm = self.formation

        def by_index(items: list[ca.SX], members: tuple[int, ...]) -> list[ca.SX]:
            visited = [j for j in fm.order if j in members]
            return [items[visited.index(j)] for j in members]

        return _Decisions(
            by_index(made.modes, self.switchable),
            by_index(made.holds, self.switchable),
            by_index(made.stops, self.stoppable),
            by_index(made.timers, self.stoppable),
            by_index(made.singular, self.guarded),
            by_index(made.sides, self.guarded),
        )

    def _symbols(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        return (
            ca.SX.sym("state", self.n_state),
            ca.SX.sym("desired", 2 * self.followers),
            ca.SX.sym("params", self.n_params),
        )

    def _rhs(self, pose: ca.SX, controls: ca.SX) -> ca.SX:
        return ca.vertcat(
            *(
                unicycle_rhs(pose[3 * i : 3 * i + 3], controls[2 * i : 2 * i + 2])
                for i in range(self.robots)
            )
        )

    def _exact(self, pose: ca.SX) -> tuple[Pose, Seen, Heard]:
        def own(i: int) -> ca.SX:
            return pose[3 * i : 3 * i + 3]

        return own, lambda j, i, slot: own(i), lambda j, i, slot, v: v

    def _controls_function(self) -> ca.Function:
        state, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 2)
        own, seen, heard = self._exact(state[: 3 * self.robots])
        controls, sin_gap, made = self._pass(
            own, seen, heard, self._prior(state), True, lead, desired, params, ca.SX(0.0)
        )
        return ca.Function(
            "formation_controls",
            [state, lead, desired, params],
            [controls, sin_gap, made.flags()],
            ["state", "leader_velocity", "desired", "params"],
            ["velocity", "sin_gap", "modes"],
            OPTIONS,
        )

    def _step_function(self) -> ca.Function:
        state, desired, params = self._symbols()
        lead = ca.SX.sym("leader_velocity", 6)
        h = ca.SX.sym("h")
        pose = state[: 3 * self.robots]
        stage_lead = _stage_leads(lead)
        first, first_gap, made = self._pass(
            *self._exact(pose), self._prior(state), True, stage_lead[0], desired, params, h
        )
        slopes = [self._rhs(pose, first)]
        for k in range(1, 4):
            x = pose + STAGE_OFFSETS[k] * h * slopes[-1]
            controls, _, _ = self._pass(
                *self._exact(x), made, False, stage_lead[k], desired, params, h
            )
            slopes.append(self._rhs(x, controls))
        k1, k2, k3, k4 = slopes
        nxt = ca.vertcat(pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), *made.state())
        return ca.Function(
            "formation_step",
            [state, lead, desired, params, h],
            [nxt, first, first_gap, made.flags()],
            ["state", "leader_velocity", "desired", "params", "h"],
            ["next_state", "velocity", "sin_gap", "modes"],
            OPTIONS,
        )

    def _sampled_step_function(self) -> ca.Function:
        assert self.sensing is not None
        sensing, r = self.sensing, self.robots
        state, desired, params = self._symbols()
        measured = ca.SX.sym("measured", 3 * r)
        earlier = ca.SX.sym("earlier", 3 * r)
        measured_velocity = ca.SX.sym("measured_velocity", 2 * r)
        noise = ca.SX.sym("noise", self.n_noise)
        earlier_noise = ca.SX.sym("earlier_noise", self.n_noise)
        span = ca.SX.sym("span")
        lead = ca.SX.sym("leader_velocity", 6)
        h = ca.SX.sym("h")
        block = SLOTS * NOISE_PER_LEADER

        def sample(source: ca.SX, i: int) -> ca.SX:
            return source[3 * i : 3 * i + 3]

        def slot_noise(source: ca.SX, j: int, slot: int) -> ca.SX:
            start = block * j + NOISE_PER_LEADER * slot
            return source[start : start + NOISE_PER_LEADER]

        def own(i: int) -> ca.SX:
            return sample(measured, i)

        def seen(j: int, i: int, slot: int) -> ca.SX:
            d = params[self._param_slices[j][0]]
            return measured_leader(own(j + 1), own(i), slot_noise(noise, j, slot), d)

        def heard(j: int, i: int, slot: int, driven: ca.SX) -> ca.SX:
            if sensing.estimate_velocity:
                d = params[self._param_slices[j][0]]
                before = measured_leader(
                    sample(earlier, j + 1),
                    sample(earlier, i),
                    slot_noise(earlier_noise, j, slot),
                    d,
                )
                return estimated_velocity(seen(j, i, slot), before, span)
            broadcast = measured_velocity[2 * i : 2 * i + 2] if sensing.delay > 0 else driven
            return broadcast + slot_noise(noise, j, slot)[2:4]

        held, gaps, made = self._pass(
            own, seen, heard, self._prior(state), True, lead[0:2], desired, params, h
        )
        pose = state[: 3 * r]
        stage_lead = _stage_leads(lead)
        slopes: list[ca.SX] = []
        for k in range(4):
            x = pose + STAGE_OFFSETS[k] * h * slopes[-1] if slopes else pose
            controls = ca.vertcat(stage_lead[k], held[2:])
            slopes.append(self._rhs(x, controls))
        k1, k2, k3, k4 = slopes
        nxt = ca.vertcat(pose + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), *made.state())
        inputs = [state, measured, earlier, measured_velocity, noise, earlier_noise, span]
        names = ["state", "measured", "earlier", "measured_velocity", "noise", "earlier_noise"]
        names.append("span")
        return ca.Function(
            "formation_step",
            [*inputs, lead, desired, params, h],
            [nxt, held, gaps, made.flags()],
            [*names, "leader_velocity", "desired", "params", "h"],
            ["next_state", "velocity", "sin_gap", "modes"],
            OPTIONS,
        )

    def rollout_function(self, steps: int) -> ca.Function:
        """``(state0, leader_velocity (6, steps), desired (2F, steps), params, h) -> (states
        (n_state, steps) after each step, velocity, sin_gap and modes at the start of each
        step)``, one CasADi call (the virtual machine's rollout, without sensing)."""
        if self.sensing is not None:
            raise ValueError("a sampled closed loop is rolled out step by step")
        return self.step.mapaccum("formation_rollout", steps)

"""Two rollouts of a formation of l–ψ followers a skilled user would write, for measuring the
engine against: vectorised NumPy and a structure-of-arrays C loop (``reference_soa.c``).

Both run the engine's own computation: eq. (3) of the paper as ``formation.control.laws.lpsi``
has it (no inverse trigonometry but one atan2 for the bearing error), saturation to
``[v_min, v_max]`` and ``±w_max`` and the acceleration limits as ``formation.control.laws.
follower`` applies them (from the command applied at the step's start, over ``h`` when deciding
and ``tau`` at the later RK4 stages; the first command free; the last sample's over no time),
RK4, and every pose and command stored at every sample in the engine's layout. Each robot's
cos/sin is computed once per RK4 stage and shared with its followers and its own slope; the
desired bearings' cos/sin once per rollout; a limit that is not set is not computed."""

import ctypes
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formation.control.analysis.stability import depths
from formation.control.engine.compiler import FLAGS, build_shared
from formation.control.engine.layout import formation_data
from formation.control.engine.settings import LoopSettings
from formation.control.laws.barrier import SafetyFilter
from formation.control.laws.slots import NO_LIMIT, Shared
from formation.control.model.formation import Follower, Formation, LPsiLaw

LAWS_ONLY = LoopSettings(barrier=SafetyFilter(enabled=False))
"""The engine's settings for the comparison: the laws alone, as the references compute them
(the safety filter, on by default, has no counterpart in them)."""

HERE = Path(__file__).parent
REFERENCE_FLAGS = (*FLAGS, "-O3", "-ffp-contract=off")
"""The hand-written C references' build: as the engine's (-O3, no fused multiply-adds), their
symbols exported (the engine's are not)."""
Floats = NDArray[np.float64]


def star(robots: int, d: float = 0.3, **limits: float) -> Formation:
    """Every follower on the lead robot R0: R1, R3, ... on its left arm, R2, R4, ... on its
    right, 1 m apart along the arms (``formation.scenarios.jobs.compare``'s V), with the
    actuator ``limits`` (``Formation``'s keywords) given."""
    followers = []
    for i in range(1, robots):
        side = 1 if i % 2 else -1
        followers.append(Follower(f"R{i}", LPsiLaw("R0", (i + 1) // 2 * 1.0, side * 2.5)))
    return Formation("R0", tuple(followers), d, **limits)


@dataclass(frozen=True)
class Problem:
    """A formation of l–ψ followers as arrays indexed by robot (entry 0, the lead robot,
    unused): ``leader``, ``l_d``, ``psi_d``, ``alpha`` (R, 2); ``levels`` the followers by
    depth (each level's leaders in earlier ones); ``d``; ``limits`` as ``[v_max, w_max, v_min,
    a_max, alpha_max]`` (±``NO_LIMIT`` where unset); start poses ``pose0`` (R, 3), the lead
    robot's stage commands ``lead`` (steps, 6) and the step ``h``."""

    leader: NDArray[np.int64]
    l_d: Floats
    psi_d: Floats
    alpha: Floats
    levels: tuple[NDArray[np.int64], ...]
    d: float
    limits: Floats
    pose0: Floats
    lead: Floats
    h: float

    @classmethod
    def of(cls, formation: Formation, pose0: Floats, lead: Floats, h: float) -> "Problem":
        data = formation_data(formation)
        if any(not isinstance(f.law, LPsiLaw) for f in formation.followers):
            raise ValueError("l–ψ followers only")
        r = data.robots
        leader, shape, alpha = np.zeros(r, np.int64), np.zeros((r, 2)), np.zeros((r, 2))
        leader[1:] = data.leaders[:, 0]
        shape[1:] = [f.law.desired for f in formation.followers]
        alpha[1:] = data.gains[:, 1:]
        depth = depths(formation)
        levels = tuple(np.flatnonzero(depth == k) + 1 for k in range(1, int(depth.max()) + 1))
        picked = [Shared.V_MAX, Shared.W_MAX, Shared.V_MIN, Shared.A_MAX, Shared.ALPHA_MAX]
        return cls(
            leader=leader,
            l_d=shape[:, 0].copy(),
            psi_d=shape[:, 1].copy(),
            alpha=alpha,
            levels=levels,
            d=float(formation.d),
            limits=np.array(data.shared[picked], dtype=float),
            pose0=np.ascontiguousarray(pose0, dtype=float).reshape(r, 3),
            lead=np.ascontiguousarray(lead, dtype=float).reshape(-1, 6),
            h=h,
        )

    @property
    def robots(self) -> int:
        return len(self.leader)


def _set(limit: float) -> bool:
    return bool(abs(limit) < NO_LIMIT / 2)


class NumpyRollout:
    """The rollout vectorised over each level's followers, the state as (3, R) arrays."""

    def __init__(self, problem: Problem) -> None:
        self.p = problem
        # Per level, its followers (a slice where they are consecutive), its leaders (one
        # robot's as scalars, broadcast) and its laws' constants, gathered once.
        self.levels: list[tuple[Any, Any, Floats, Floats, Floats, Floats, Floats]] = []
        for level in problem.levels:
            ids = problem.leader[level]
            at = int(ids[0]) if (ids == ids[0]).all() else ids
            run = level[0] + np.arange(len(level))
            me = slice(int(level[0]), int(level[-1]) + 1) if (level == run).all() else level
            psi_d = problem.psi_d[level]
            alpha = problem.alpha[level]
            laws = (np.cos(psi_d), np.sin(psi_d), alpha[:, 0].copy(), alpha[:, 1].copy())
            self.levels.append((me, at, *laws, problem.l_d[level]))
        v_max, w_max, v_min, a_max, alpha_max = problem.limits
        self.saturate_v = _set(v_max) or _set(v_min)
        self.saturate_w = _set(w_max)
        self.rate = (a_max if _set(a_max) else None, alpha_max if _set(alpha_max) else None)

    def velocity(
        self, state: Floats, lead: Floats, span: float, last: Floats | None
    ) -> tuple[Floats, Floats]:
        """``[v, ω]`` (2, R) and ``[cos θ, sin θ]`` (2, R) at ``state``; ``last`` the commands
        applied at the step's start (None: the first, free)."""
        p = self.p
        x, y, theta = state
        trig = np.empty((2, p.robots))
        c, s = np.cos(theta, out=trig[0]), np.sin(theta, out=trig[1])
        u = np.empty((2, p.robots))
        u[:, 0] = lead
        v, w = u
        for me, at, cd, sd, alpha1, alpha2, l_d in self.levels:
            cf, sf, cl, sl = c[me], s[me], c[at], s[at]
            rx = x[me] + p.d * cf - x[at]
            ry = y[me] + p.d * sf - y[at]
            length = np.sqrt(rx * rx + ry * ry)
            along, across = rx * cl + ry * sl, ry * cl - rx * sl
            e_psi = np.arctan2(sd * along - cd * across, cd * along + sd * across)
            cos_g, sin_g = (rx * cf + ry * sf) / length, (ry * cf - rx * sf) / length
            a = alpha1 * (l_d - length) + v[at] * (along / length)
            b = alpha2 * length * e_psi - v[at] * (across / length) + length * w[at]
            v[me] = a * cos_g - b * sin_g
            w[me] = (a * sin_g + b * cos_g) / p.d
        v_max, w_max, v_min = p.limits[:3]
        if self.saturate_v:
            v[1:] = np.maximum(v_min, np.minimum(v_max, v[1:]))
        if self.saturate_w:
            w[1:] = np.maximum(-w_max, np.minimum(w_max, w[1:]))
        if last is not None:
            for k, limit in enumerate(self.rate):
                if limit is not None:
                    bound = limit * span
                    u[k, 1:] = np.maximum(last[k] - bound, np.minimum(last[k] + bound, u[k, 1:]))
        return u, trig

    def run(self) -> tuple[Floats, Floats]:
        """Poses (steps + 1, R, 3) and commands (steps + 1, R, 2), every sample."""
        p = self.p
        steps, h = len(p.lead), p.h
        half, sixth = 0.5 * h, h / 6
        pose = np.empty((steps + 1, p.robots, 3))
        control = np.empty((steps + 1, p.robots, 2))
        state = np.ascontiguousarray(p.pose0.T)
        last: Floats | None = None
        k1, k2, k3, k4 = (np.empty((3, p.robots)) for _ in range(4))
        for k in range(steps):
            pose[k] = state.T
            lead = p.lead[k]
            u, trig = self.velocity(state, lead[0:2], h, last)
            last = u[:, 1:].copy()
            control[k] = u.T
            _slope(u, trig, k1)
            _slope(*self.velocity(state + half * k1, lead[2:4], half, last), k2)
            _slope(*self.velocity(state + half * k2, lead[2:4], half, last), k3)
            _slope(*self.velocity(state + h * k3, lead[4:6], h, last), k4)
            state = state + sixth * (k1 + 2 * k2 + 2 * k3 + k4)
        pose[steps] = state.T
        control[steps] = self.velocity(state, p.lead[-1, 4:6], 0.0, last)[0].T
        return pose, control


def _slope(u: Floats, trig: Floats, out: Floats) -> None:
    """The unicycles' ``[ẋ, ẏ, θ̇]`` (3, R) into ``out``."""
    np.multiply(u[0], trig, out=out[0:2])
    out[2] = u[1]


def numpy_rollout(problem: Problem) -> tuple[Floats, Floats]:
    """Poses (steps + 1, R, 3) and commands (steps + 1, R, 2) by vectorised NumPy."""
    return NumpyRollout(problem).run()


class SoaRollout:
    """``reference_soa.c``, compiled (once per process and source) as the engine is
    (:data:`REFERENCE_FLAGS`)."""

    def __init__(self) -> None:
        source = (HERE / "reference_soa.c").read_text()
        build = build_shared(source, "reference_soa", REFERENCE_FLAGS)
        self.library = ctypes.CDLL(str(build.path))

    def run(self, problem: Problem) -> tuple[Floats, Floats]:
        """Poses (steps + 1, R, 3) and commands (steps + 1, R, 2)."""
        p, r = problem, problem.robots
        steps = len(p.lead)
        order = np.concatenate(p.levels).astype(np.int64)
        pose = np.empty((steps + 1, r, 3))
        control = np.empty((steps + 1, r, 2))
        work = np.empty(26 * r)
        alpha = np.ascontiguousarray(p.alpha)

        def ptr(a: NDArray[Any], kind: Any = ctypes.c_double) -> Any:
            return a.ctypes.data_as(ctypes.POINTER(kind))

        status = self.library.soa_rollout(
            ctypes.c_longlong(steps),
            ctypes.c_longlong(r),
            ptr(order, ctypes.c_longlong),
            ptr(p.leader, ctypes.c_longlong),
            ptr(p.l_d),
            ptr(p.psi_d),
            ptr(alpha),
            ctypes.c_double(p.d),
            ptr(p.limits),
            ptr(p.lead),
            ctypes.c_double(p.h),
            ptr(p.pose0),
            ptr(pose),
            ptr(control),
            ptr(work),
        )
        if status:
            raise RuntimeError(f"soa_rollout returned {status}")
        return pose, control

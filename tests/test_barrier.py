"""The safety filter's closed-form QP against a numerical one, and the invariance of its safe
set by simulation: robots driven at each other, at a wall and at a moving disc, within their
limits."""

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from formation.control.engine.kernels import KernelSet
from formation.control.laws.barrier import (
    FILTER_PARAMS,
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    Neighbour,
    Status,
)
from formation.control.laws.enumeration import least_cost
from formation.control.laws.slots import NO_COMMAND, OBSTACLE, SHARED, Shared

PLANES = 6
RADIUS = 0.15


def _solver() -> ca.Function:
    nominal = ca.SX.sym("nominal", 2)
    a, b = ca.SX.sym("a", 2, PLANES), ca.SX.sym("b", PLANES)
    rows = [(a[:, k], b[k], ca.SX(1.0)) for k in range(PLANES - 2)]
    box = [(a[:, k], b[k]) for k in range(PLANES - 2, PLANES)]
    u, nominal_ok, found = least_cost(nominal, rows, box)
    return ca.Function("solve", [nominal, a, b], [u, nominal_ok, found])


def _slsqp(nominal: np.ndarray, a: np.ndarray, b: np.ndarray):
    constraints = {"type": "ineq", "fun": lambda x: a.T @ x - b, "jac": lambda x: a.T}
    return minimize(
        lambda x: float(np.sum((x - nominal) ** 2)),
        nominal,
        jac=lambda x: 2 * (x - nominal),
        constraints=[constraints],
        method="SLSQP",
        options={"ftol": 1e-14, "maxiter": 500},
    )


def test_the_closed_form_is_the_qp_optimum():
    """On random instances the enumerated candidate is feasible and costs what SLSQP's optimum
    does (or less), and it says infeasible only where SLSQP finds no feasible point."""
    rng = np.random.default_rng(3)
    f = _solver()
    checked = infeasible = 0
    for _ in range(300):
        nominal = rng.uniform(-1, 1, 2)
        a = rng.normal(size=(2, PLANES))
        b = rng.uniform(-1.0, 0.6, PLANES)
        u, nominal_ok, found = (np.asarray(x).ravel() for x in f(nominal, a, b))
        numeric = _slsqp(nominal, a, b)
        numeric_ok = numeric.success and np.all(a.T @ numeric.x - b >= -1e-8)
        if nominal_ok[0] > 0.5 and np.all(a[:, :-2].T @ nominal - b[:-2] >= 0):
            continue  # the nominal is kept without the box: nothing to compare
        if found[0] < 0.5:
            infeasible += 1
            assert not numeric_ok, (nominal, a, b, numeric.x)
            continue
        checked += 1
        assert np.all(a.T @ u - b >= -1e-7)
        cost = np.sum((u - nominal) ** 2)
        if numeric_ok:
            assert cost <= np.sum((numeric.x - nominal) ** 2) + 1e-7
    assert checked > 100 and infeasible > 5


def _shared(v_min: float = -0.6) -> np.ndarray:
    shared = np.zeros(SHARED)
    shared[Shared.V_MAX], shared[Shared.W_MAX], shared[Shared.V_MIN] = 0.6, 1.5, v_min
    shared[Shared.A_MAX], shared[Shared.ALPHA_MAX] = 2.0, 8.0
    shared[Shared.RADIUS] = RADIUS
    return shared


def _params(margin: float = 0.05, gain: float = 2.0) -> np.ndarray:
    params = np.zeros(FILTER_PARAMS)
    params[FilterParam.ENABLED], params[FilterParam.MARGIN] = 1.0, margin
    params[FilterParam.GAIN], params[FilterParam.PROJECTION] = gain, 0.05
    params[FilterParam.RANGE], params[FilterParam.TURN] = 1e300, 0.3
    return params


def _step(pose: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
    """Exact unicycle motion over ``dt`` under a held command."""
    x, y, theta = pose
    v, w = command
    if abs(w) < 1e-12:
        return np.array([x + v * dt * np.cos(theta), y + v * dt * np.sin(theta), theta])
    turned = theta + w * dt
    r = v / w
    return np.array(
        [x + r * (np.sin(turned) - np.sin(theta)), y - r * (np.cos(turned) - np.cos(theta)), turned]
    )


def _filtered(
    kernels: KernelSet,
    me: int,
    poses: list[np.ndarray],
    commands: list[np.ndarray],
    nominal: np.ndarray,
    obstacles: np.ndarray,
    before: np.ndarray,
    dt: float,
    shared: np.ndarray,
    params: np.ndarray,
) -> tuple[np.ndarray, int]:
    rows = np.zeros((NEIGHBOURS, NEIGHBOUR))
    slot = 0
    for i, pose in enumerate(poses):
        if i != me:
            rows[slot, :3], rows[slot, 3:5], rows[slot, Neighbour.USED] = pose, commands[i], 1
            slot += 1
    now = np.zeros((OBSTACLES, OBSTACLE))
    then = np.zeros((OBSTACLES, OBSTACLE))
    used = np.zeros(OBSTACLES)
    now[: len(obstacles)], then[: len(obstacles)], used[: len(obstacles)] = obstacles, before, 1
    command, status = kernels.filter(
        poses[me],
        nominal,
        commands[me],
        dt,
        rows.ravel(),
        now.ravel(),
        then.ravel(),
        used,
        dt,
        shared,
        params,
    )
    return np.asarray(command).ravel(), int(np.asarray(status).item())


def _run(
    starts: list[np.ndarray],
    nominal: list[np.ndarray],
    obstacle_at=None,
    seconds: float = 6.0,
    dt: float = 0.02,
    v_min: float = -0.6,
):
    """Robots held at their ``nominal`` commands, each filtered every tick; the least centre
    gap between robots and from the obstacle's surface, the commands and the statuses."""
    kernels, shared, params = KernelSet(), _shared(v_min), _params()
    poses = [np.array(p, dtype=float) for p in starts]
    commands = [np.array([NO_COMMAND, NO_COMMAND]) for _ in poses]
    least, applied, statuses = np.inf, [], []
    for k in range(int(seconds / dt)):
        rows = np.zeros((0, OBSTACLE)) if obstacle_at is None else obstacle_at(k * dt)[None]
        before = rows if obstacle_at is None or k == 0 else obstacle_at((k - 1) * dt)[None]
        wanted = [_rate_limited(nominal[i], commands[i], dt) for i in range(len(poses))]
        outs = [
            _filtered(kernels, i, poses, commands, wanted[i], rows, before, dt, shared, params)
            for i in range(len(poses))
        ]
        commands = [c for c, _ in outs]
        statuses += [s for _, s in outs]
        applied.append(np.array(commands))
        poses = [_step(p, c, dt) for p, c in zip(poses, commands, strict=True)]
        for i, p in enumerate(poses):
            for q in poses[i + 1 :]:
                least = min(least, np.hypot(*(p[:2] - q[:2])) - 2 * RADIUS)
            if obstacle_at is not None:
                least = min(least, _surface(p, obstacle_at((k + 1) * dt)) - RADIUS)
    return least, np.array(applied), statuses


def _rate_limited(nominal: np.ndarray, last: np.ndarray, dt: float) -> np.ndarray:
    """The law's command moved from the last by at most the acceleration limits, as the
    follower kernels do before the filter."""
    if last[0] > NO_COMMAND / 2:
        return nominal
    return np.clip(nominal, last - np.array([2.0, 8.0]) * dt, last + np.array([2.0, 8.0]) * dt)


def _surface(pose: np.ndarray, row: np.ndarray) -> float:
    """Distance from a robot's centre to a disc's (radius, no length) or an axis-aligned
    wall's surface."""
    dx = max(abs(pose[0] - row[0]) - row[3], 0.0)
    dy = max(abs(pose[1] - row[1]) - row[4], 0.0)
    return float(np.hypot(dx, dy) - row[2])


def _within_limits(applied: np.ndarray, dt: float = 0.02) -> None:
    assert np.all(np.abs(applied[..., 0]) <= 0.6 + 1e-12)
    assert np.all(np.abs(applied[..., 1]) <= 1.5 + 1e-12)
    change = np.abs(np.diff(applied, axis=0))
    assert np.all(change[..., 0] <= 2.0 * dt + 1e-9)
    assert np.all(change[..., 1] <= 8.0 * dt + 1e-9)


@pytest.mark.parametrize("v_min", [-0.6, 0.0])
def test_two_robots_driven_at_each_other_never_touch(v_min):
    """Head on at full speed, without reversing too: both brake in time and stop apart."""
    least, applied, statuses = _run(
        [np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.02, np.pi])],
        [np.array([0.6, 0.0]), np.array([0.6, 0.0])],
        v_min=v_min,
    )
    assert least > 0.0
    assert Status.CHANGED in statuses
    _within_limits(applied[1:])


def test_a_robot_driven_at_a_wall_stops_before_it():
    wall = np.array([2.0, 0.0, 0.0, 0.1, 2.0, 0.0])
    least, applied, statuses = _run(
        [np.array([0.0, 0.3, 0.2])], [np.array([0.6, 0.0])], obstacle_at=lambda t: wall
    )
    assert least > 0.0
    assert Status.CHANGED in statuses
    _within_limits(applied[1:])


def test_a_robot_backs_away_from_a_disc_driving_at_it():
    """A disc of 0.3 m driving at 0.3 m/s into a robot that drives at it: the robot brakes,
    then backs off at the disc's speed."""

    def disc(t: float) -> np.ndarray:
        return np.array([3.0 - 0.3 * t, 0.1, 0.3, 0.0, 0.0, 0.0])

    least, applied, _ = _run(
        [np.array([0.0, 0.0, 0.0])], [np.array([0.5, 0.0])], obstacle_at=disc, seconds=8.0
    )
    assert least > 0.0
    assert np.min(applied[..., 0]) < -0.25
    _within_limits(applied[1:])


def test_far_from_everything_the_command_is_the_nominal_bit_for_bit():
    kernels, shared, params = KernelSet(), _shared(), _params()
    rng = np.random.default_rng(5)
    for _ in range(50):
        nominal = rng.uniform([-0.6, -1.5], [0.6, 1.5])
        poses = [np.array([0.0, 0.0, rng.uniform(-3, 3)]), np.array([5.0, 5.0, 0.0])]
        commands = [nominal, np.array([0.6, 0.0])]
        far = np.array([[-6.0, 0.0, 0.5, 0.0, 0.0, 0.0]])
        out, status = _filtered(
            kernels, 0, poses, commands, nominal, far, far, 0.02, shared, params
        )
        assert status == Status.NOMINAL
        assert out.tobytes() == nominal.tobytes()

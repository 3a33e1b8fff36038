"""The safety filter's closed-form QP against a numerical one, and the invariance of its safe
set by simulation: robots driven at each other, at a wall and at a moving disc, within their
limits."""

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import minimize

from formation.control.engine.filter_kernels import trig_of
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
from formation.control.laws.enumeration import least_cost, most_slack
from formation.control.laws.slots import NO_COMMAND, NO_LIMIT, OBSTACLE, SHARED, Shared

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
        *trig_of(poses[me], rows.ravel()),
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


def _walking_at(target: np.ndarray, bearing: float, speed: float = 0.4, far: float = 2.0):
    """A disc of 0.3 m starting ``far`` from ``target`` towards ``bearing`` and walking straight
    through it at ``speed``, reaching it at ``far / speed`` s."""
    heading = np.array([np.cos(bearing), np.sin(bearing)])

    def disc(t: float) -> np.ndarray:
        centre = target + heading * (far - speed * t)
        return np.array([centre[0], centre[1], 0.3, 0.0, 0.0, 0.0])

    return disc


BEARINGS = {"ahead": 0.0, "ahead left": 0.8, "left": np.pi / 2, "behind left": 2.4}
BEARINGS |= {"behind": np.pi, "behind right": -2.4, "right": -np.pi / 2}


@pytest.mark.parametrize("speed", [0.0, 0.3], ids=["at rest", "following"])
@pytest.mark.parametrize("bearing", BEARINGS.values(), ids=BEARINGS.keys())
def test_a_disc_walking_straight_at_a_robot_never_touches_it(bearing, speed):
    """A disc slower than the robot (0.4 against 0.6 m/s) walks at where the robot is, or
    where the law drives it, from any side: the robot gets out of its way in time, turning
    first where the disc comes from the side, within its limits and without chattering (its
    accelerations change sign a few times in 500 ticks). Braking to rest where no command met
    the constraint, at rest it stood still until a disc from the side walked into it, and a
    disc from behind into it following (by 0.45 m)."""
    target = np.array([speed * 2.0 / 0.4, 0.0])
    least, applied, _ = _run(
        [np.array([0.0, 0.0, 0.0])],
        [np.array([speed, 0.0])],
        obstacle_at=_walking_at(target, bearing),
        seconds=10.0,
    )
    assert least > 0.0
    _within_limits(applied[1:])
    rates = np.round(np.diff(applied[1:, 0], axis=0), 9)
    assert np.all(np.sum(np.abs(np.diff(np.sign(rates), axis=0)) > 1, axis=0) <= 8)


def test_the_fallback_is_the_box_command_of_greatest_least_slack():
    """On random instances without a feasible command, the enumerated fallback lies in the box
    and its least slack is linprog's optimum."""
    from scipy.optimize import linprog

    rows_n, rng = 4, np.random.default_rng(11)
    z, bounds = ca.SX.sym("z", 2), ca.SX.sym("bounds", 4)
    a, b, on = ca.SX.sym("a", 2, rows_n), ca.SX.sym("b", rows_n), ca.SX.sym("on", rows_n)
    rows = [(a[:, k], b[k], on[k] > 0.5) for k in range(rows_n)]
    best = most_slack(z, rows, (bounds[0], bounds[1], bounds[2], bounds[3]))
    f = ca.Function("fallback", [z, a, b, on, bounds], [best])
    for _ in range(200):
        lo, hi = rng.uniform(-1, 0, 2), rng.uniform(0, 1, 2) * rng.integers(0, 2, 2)
        ai, bi = rng.normal(size=(2, rows_n)), rng.uniform(-0.5, 1.5, rows_n)
        used = (rng.uniform(size=rows_n) < 0.8).astype(float)
        box = np.array([lo[0], hi[0], lo[1], hi[1]])
        u = np.asarray(f(rng.uniform(-1, 1, 2), ai, bi, used, box)).ravel()
        assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)
        k = used > 0.5
        if not k.any():
            continue
        # max t: a_k · u − b_k ≥ t, as min −t over (u, t).
        program = linprog(
            [0.0, 0.0, -1.0],
            A_ub=np.column_stack([-ai[:, k].T, np.ones(k.sum())]),
            b_ub=-bi[k],
            bounds=[(lo[0], hi[0]), (lo[1], hi[1]), (None, None)],
        )
        assert program.status == 0
        assert np.min(ai[:, k].T @ u - bi[k]) == pytest.approx(-program.fun, abs=1e-8)


def test_without_limits_a_filter_with_no_safe_command_brakes():
    """Without limits the box is unbounded and the greatest least slack may lie at infinity
    (the fallback took 1e300-scale commands, and a run diverged): there the filter brakes.
    A robot between two it overlaps, their points on opposite sides of its point, has no safe
    command, and every command across the line through them has the same least slack."""
    kernels, params = KernelSet(), _params()
    shared = np.zeros(SHARED)
    for limit in (Shared.V_MAX, Shared.W_MAX, Shared.A_MAX, Shared.ALPHA_MAX):
        shared[limit] = NO_LIMIT
    shared[Shared.V_MIN], shared[Shared.RADIUS] = -NO_LIMIT, RADIUS
    me = np.array([0.0, 0.0, 0.0])
    around = [np.array([0.2, 0.0]), np.array([-0.2, 0.0])]
    poses = [me, *(np.array([*q, 0.0]) for q in around)]
    commands = [np.array([0.4, 0.1]), *(np.zeros(2) for _ in around)]
    none = np.zeros((0, OBSTACLE))
    out, status = _filtered(
        kernels, 0, poses, commands, commands[0], none, none, 0.02, shared, params
    )
    assert status == Status.BRAKING
    assert out.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("apart", [0.0, 1e-13, 1e-10])
@pytest.mark.parametrize("limited", [True, False])
def test_robots_at_one_point_are_left_to_their_laws(apart, limited):
    """Castor points that coincide have no normal: their row is left out, and each robot keeps
    its law's command. A normal rounded down towards 0 made the QP divide by nearly 0 (8.7 m/s
    at 1e-13 m apart without limits); one along the robot's own heading drove two robots of one
    pose backwards together at full speed."""
    kernels, params = KernelSet(), _params()
    shared = _shared()
    if not limited:
        shared = np.zeros(SHARED)
        for limit in (Shared.V_MAX, Shared.W_MAX, Shared.A_MAX, Shared.ALPHA_MAX):
            shared[limit] = NO_LIMIT
        shared[Shared.V_MIN], shared[Shared.RADIUS] = -NO_LIMIT, RADIUS
    poses = [np.array([0.0, 0.0, 0.0]), np.array([apart, 0.0, 0.0])]
    commands = [np.array([0.3, 0.1]), np.array([0.3, 0.0])]
    none = np.zeros((0, OBSTACLE))
    for me in (0, 1):
        out, status = _filtered(
            kernels, me, poses, commands, commands[me], none, none, 0.02, shared, params
        )
        assert out.tolist() == commands[me].tolist()
        assert status == Status.NOMINAL

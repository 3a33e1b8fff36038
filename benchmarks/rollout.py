"""Rollout speed in robot-steps per second: a plain NumPy loop against the CasADi rollout.

A V formation (two l–ψ chains behind the leader), ``--robots`` robots, ``--duration`` s at
``--dt``. Prints a table, or JSON with ``--json``."""

import argparse
import json
import math
import time

import numpy as np

from control import ClosedLoop, Follower, Formation, LPsiLaw, SegmentMotion, simulate


def v_formation(robots: int, d: float = 0.1) -> Formation:
    followers = []
    for i in range(1, robots):
        side = 1 if i % 2 else -1
        leader = "R0" if i <= 2 else f"R{i - 2}"
        followers.append(Follower(f"R{i}", LPsiLaw(leader, 1.0, side * 2.5)))
    return Formation("R0", tuple(followers), d)


def numpy_rollout(formation: Formation, start: np.ndarray, v: float, dt: float, steps: int):
    """The same closed loop as a Python loop over steps (l–ψ only), RK4."""
    leaders = np.array([formation.index(f.law.leaders[0]) for f in formation.followers])
    l_d = np.array([f.law.desired[0] for f in formation.followers])
    psi_d = np.array([f.law.desired[1] for f in formation.followers])
    gains = np.array([f.gains for f in formation.followers])
    d = formation.d
    order = list(formation.order)

    def rhs(pose):
        u = np.zeros((len(pose), 2))
        u[0] = (v, 0.0)
        for j in order:
            me, lead = j + 1, leaders[j]
            th = pose[me, 2]
            c = pose[me, :2] + d * np.array([math.cos(th), math.sin(th)])
            r = c - pose[lead, :2]
            length = math.hypot(r[0], r[1])
            direction = math.atan2(r[1], r[0])
            psi = math.remainder(direction - pose[lead, 2], 2 * math.pi)
            gamma = direction - th
            e_psi = math.remainder(psi_d[j] - psi, 2 * math.pi)
            vl, wl = u[lead]
            a = gains[j, 0] * (l_d[j] - length) + vl * math.cos(psi)
            b = gains[j, 1] * length * e_psi - vl * math.sin(psi) + length * wl
            u[me] = (
                a * math.cos(gamma) - b * math.sin(gamma),
                (a * math.sin(gamma) + b * math.cos(gamma)) / d,
            )
        return np.stack([u[:, 0] * np.cos(pose[:, 2]), u[:, 0] * np.sin(pose[:, 2]), u[:, 1]], 1)

    pose = start.copy()
    for _ in range(steps):
        k1 = rhs(pose)
        k2 = rhs(pose + dt / 2 * k1)
        k3 = rhs(pose + dt / 2 * k2)
        k4 = rhs(pose + dt * k3)
        pose = pose + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return pose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=31)
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--dt", type=float, default=0.001)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    formation = v_formation(args.robots)
    steps = round(args.duration / args.dt)
    loop = ClosedLoop(formation)
    start = np.zeros((args.robots, 3))
    for j in formation.order:
        f = formation.followers[j]
        lead = start[formation.index(f.law.leaders[0])]
        c = lead[:2] + f.law.desired[0] * np.array(
            [math.cos(lead[2] + f.law.desired[1]), math.sin(lead[2] + f.law.desired[1])]
        )
        start[j + 1] = (c[0] - formation.d, c[1], 0.0)
    motion = SegmentMotion.constant(1.0, 0.0, args.duration)

    t0 = time.perf_counter()
    reference = numpy_rollout(formation, start, 1.0, args.dt, steps)
    numpy_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    trajectory = simulate(formation, motion, start, args.dt, steps, closed_loop=loop)
    casadi_s = time.perf_counter() - t0
    agree = float(np.abs(trajectory.pose[-1] - reference).max())

    robot_steps = args.robots * steps
    rows = [
        {"backend": "numpy-loop", "seconds": numpy_s, "robot_steps_per_s": robot_steps / numpy_s},
        {"backend": "casadi-vm", "seconds": casadi_s, "robot_steps_per_s": robot_steps / casadi_s},
    ]
    result = {
        "robots": args.robots,
        "steps": steps,
        "dt": args.dt,
        "max_pose_difference": agree,
        "casadi_over_numpy": numpy_s / casadi_s,
        "rows": rows,
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{args.robots} robots, {steps} steps (max pose difference {agree:.1e})")
    for row in rows:
        rate = row["robot_steps_per_s"]
        print(f"{row['backend']:>12}  {row['seconds']:8.3f} s  {rate:12.0f} robot-steps/s")


if __name__ == "__main__":
    main()

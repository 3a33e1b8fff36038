"""The safety filter's cost at scale: CPU time of filter-on rollouts of the star V (every
follower on the lead robot, ``formation compare``'s) at 31, 1001 and 10,001 robots, with the
sensing range unbounded (the default) and at ``--range`` m, against the same rollout with the
filter off, and against the same rollouts on another checkout (``--before``: a folder holding
an older tree's importable ``formation`` package, e.g. a ``git worktree`` of an earlier
commit, mapped as ``setup.py`` maps it).

Each measurement runs in a fresh process (``--worker``), the trees' and settings' processes
interleaved, medians of ``--repeats``; a worker reports its rollout's CPU time (the engine
already compiled) and a digest of the poses and commands, so the two trees' rollouts are
compared bit for bit. Far apart, the star's filters change no command; with ``--before``, a
crowd (``--crowd`` robots a few tenths of a metre apart, headed every way, each filter with
many neighbours in range) is compared bit for bit too, untimed."""

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

STEPS = {31: 1000, 1001: 50, 10001: 3}
"""Steps per rollout at each size (10 ms each): seconds of the linear search's time at most."""
RANGES = ("off", "unbounded", "range")


CROWD_STEPS = 200
CROWD_DENSITY = 2.0
"""Robots per m² of the crowd's start."""
CROWD_RANGE = 0.6
"""m: the crowd's bounded range, within which a robot has about as many neighbours as its
filter takes."""


def crowd(robots: int) -> tuple[Any, Any]:
    """A tree of short l–ψ links (robot i behind robot (i − 1) // 3) and its start: uniformly
    at random in a square of ``CROWD_DENSITY`` robots per m², headed every way."""
    import numpy as np

    from formation.control import Follower, Formation, LPsiLaw

    followers = []
    for i in range(1, robots):
        bearing = (1 if i % 2 else -1) * (2.0 + 0.45 * ((i - 1) % 3))
        followers.append(Follower(f"R{i}", LPsiLaw(f"R{(i - 1) // 3}", 0.35, bearing)))
    formation = Formation("R0", tuple(followers), 0.1, v_max=1.0, w_max=2.0)
    half = 0.5 * (robots / CROWD_DENSITY) ** 0.5
    rng = np.random.default_rng(3)
    start = np.zeros((robots, 3))
    start[:, :2] = rng.uniform(-half, half, (robots, 2))
    start[:, 2] = rng.uniform(-3.0, 3.0, robots)
    return formation, start


def worker(robots: int, steps: int, sensing: str, range_m: float) -> dict[str, Any]:
    """One rollout's CPU time (s) and digest, after a short one that compiles the engine; a
    crowd's (``sensing`` prefixed ``crowd-``) with the robots' radius 0.1 m."""
    from formation.control import SegmentMotion, Simulator
    from formation.control.engine.settings import LoopSettings
    from formation.control.laws.barrier import SafetyFilter
    from formation.scenarios.jobs.compare import at_shape, v_formation

    crowded = sensing.startswith("crowd-")
    barrier = {
        "off": SafetyFilter(enabled=False),
        "unbounded": SafetyFilter(),
        "range": SafetyFilter(range=range_m),
    }[sensing.removeprefix("crowd-")]
    if crowded:
        formation, start = crowd(robots)
        settings = LoopSettings(radius=0.1, barrier=barrier)
    else:
        formation, settings = v_formation(robots), LoopSettings(barrier=barrier)
        start = at_shape(formation)
    simulator = Simulator(formation, settings, backend="c")
    motion = SegmentMotion.constant(1.0, 0.0, steps * 0.01)
    simulator.run(motion, start, 0.01, 2)
    t0 = time.process_time()
    trajectory = simulator.run(motion, start, 0.01, steps)
    seconds = time.process_time() - t0
    digest = hashlib.sha256(trajectory.pose.tobytes() + trajectory.control.tobytes())
    return {"cpu_s": seconds, "digest": digest.hexdigest()}


def _tree_path(tree: Path) -> str:
    """A folder whose ``formation`` package is ``tree``'s (src/formation with its top-level
    packages beneath it)."""
    root = Path(tempfile.mkdtemp(prefix="formation-tree-"))
    package = root / "formation"
    package.mkdir()
    for entry in (tree / "src" / "formation").iterdir():
        (package / entry.name).symlink_to(entry)
    for name in ("planner", "control", "scenarios"):
        (package / name).symlink_to(tree / name)
    return str(root)


def _commit(tree: Path) -> str:
    run = subprocess.run(
        ["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=True,
    )
    return run.stdout.strip()


def _measure(path: str | None, robots: int, sensing: str, range_m: float) -> dict[str, Any]:
    env = dict(os.environ)
    if path is not None:
        env["PYTHONPATH"] = path
    command = [sys.executable, __file__, "--worker", str(robots), sensing, str(range_m)]
    run = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
    result: dict[str, Any] = json.loads(run.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="+", default=sorted(STEPS))
    parser.add_argument("--range", type=float, default=2.0, help="m: the bounded range")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--before", type=Path, help="an older checkout to compare against")
    parser.add_argument("--crowd", type=int, default=400, help="robots of the crowd")
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    parser.add_argument("--worker", nargs=3, metavar=("ROBOTS", "SENSING", "RANGE"))
    args = parser.parse_args()
    if args.worker:
        robots = int(args.worker[0])
        steps = CROWD_STEPS if args.worker[1].startswith("crowd-") else STEPS[robots]
        print(json.dumps(worker(robots, steps, args.worker[1], float(args.worker[2]))))
        return
    here = Path(__file__).resolve().parent.parent
    trees = {"after": None} | ({"before": _tree_path(args.before)} if args.before else {})
    commits = {"after": _commit(here)} | ({"before": _commit(args.before)} if args.before else {})
    rows = []
    for robots in args.sizes:
        runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
        for _ in range(args.repeats):  # interleaved: the machine is shared
            for sensing in RANGES:
                for tree, path in trees.items():
                    runs.setdefault((tree, sensing), []).append(
                        _measure(path, robots, sensing, args.range)
                    )
        row: dict[str, Any] = {"robots": robots, "steps": STEPS[robots]}
        for (tree, sensing), results in runs.items():
            row[f"{tree}_{sensing}_cpu_s"] = statistics.median(r["cpu_s"] for r in results)
            row[f"{tree}_{sensing}_digest"] = results[0]["digest"][:16]
            assert len({r["digest"] for r in results}) == 1, "a rollout changed between runs"
        for sensing in RANGES[1:]:
            row[f"after_{sensing}_over_off"] = (
                row[f"after_{sensing}_cpu_s"] / row["after_off_cpu_s"]
            )
            if args.before:
                row[f"{sensing}_after_over_before"] = (
                    row[f"after_{sensing}_cpu_s"] / row[f"before_{sensing}_cpu_s"]
                )
        if args.before:
            row["bit_for_bit"] = all(
                row[f"after_{s}_digest"] == row[f"before_{s}_digest"] for s in RANGES
            )
        rows.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
    result = {"commits": commits, "range_m": args.range, "repeats": args.repeats, "rows": rows}
    if args.before:
        crowded: dict[str, Any] = {"robots": args.crowd, "steps": CROWD_STEPS}
        crowded["range_m"] = CROWD_RANGE
        for sensing in RANGES[1:]:
            digests = {
                tree: _measure(path, args.crowd, f"crowd-{sensing}", CROWD_RANGE)["digest"]
                for tree, path in trees.items()
            }
            crowded[f"{sensing}_digest"] = digests["after"][:16]
            crowded[f"{sensing}_bit_for_bit"] = digests["after"] == digests["before"]
        result["crowd"] = crowded
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

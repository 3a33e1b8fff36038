"""Random leaders: ``--seeds`` (100) seeded random leader programs within the robots' limits
(segments of 1–3 s, v in 0–0.6 m/s, ω in ±1.5 rad/s: near-in-place turns, S-bends) ahead of
a 5-robot V of l–ψ followers (l = 0.5 m, radius 0.15 m, 50 Hz, a_max 2 m/s², alpha_max
8 rad/s²), each run as a scenario with every robot's safety filter off and on. Per setting:
the runs in which some robots touched, the least robot–robot gap, and what the filter costs
the shape (the followers' shape error, its time-mean and its value at the end, medians over
the runs); JSON."""

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from results_file import report

from formation.scenarios import run
from formation.scenarios.spec.load import loads_scenario

DURATION_S = 12.0
V_MAX, W_MAX = 0.6, 1.5
FOLLOWERS = (("R2", "R1", 2.5), ("R3", "R1", -2.5), ("R4", "R2", 2.5), ("R5", "R3", -2.5))
"""The V: each follower's name, leader and bearing ψ (rad), at l = 0.5 m."""


def program(seed: int) -> list[tuple[float, float, float]]:
    """Segments ``(duration, v, ω)`` covering :data:`DURATION_S`."""
    rng = np.random.default_rng(seed)
    segments: list[tuple[float, float, float]] = []
    while sum(s[0] for s in segments) < DURATION_S:
        segments.append(
            (
                round(float(rng.uniform(1.0, 3.0)), 3),
                round(float(rng.uniform(0.0, V_MAX)), 3),
                round(float(rng.uniform(-W_MAX, W_MAX)), 3),
            )
        )
    return segments


def scenario_text(seed: int, filtered: bool) -> str:
    segments = ", ".join(f"[{d!r}, {v!r}, {w!r}]" for d, v, w in program(seed))
    followers = "".join(
        f'\n[[followers]]\nname = "{name}"\nlaw = "l-psi"\nleader = "{leader}"\n'
        f"l = 0.5\npsi = {psi!r}\n"
        for name, leader, psi in FOLLOWERS
    )
    return f"""name = "random_leader_{seed}"
duration = {DURATION_S!r}
dt = 0.02

[robot]
d = 0.15
radius = 0.15
v_max = {V_MAX!r}
w_max = {W_MAX!r}
rate = 50.0
a_max = 2.0
alpha_max = 8.0

[leader]
name = "R1"
start = [0.0, 0.0, 0.0]
segments = [{segments}]

[safety_filter]
enabled = {str(filtered).lower()}
{followers}"""


def one(seed: int, filtered: bool) -> dict[str, Any]:
    result = run(loads_scenario(scenario_text(seed, filtered), f"random_leader_{seed}.toml"))
    summary, error = result.summary, result.shape_error
    laws = np.array([0.5 for _ in FOLLOWERS])
    metres = np.hypot(error[..., 0], laws[None] * error[..., 1])  # (T, F): l and l·ψ errors
    return {
        "contacts": summary.collisions,
        "gap_m": summary.min_clearance.robot_robot,
        "mean_shape_error_m": float(np.mean(metres)),
        "final_shape_error_m": float(np.max(metres[-1])),
        "intervened_samples": 0 if summary.safety_filter is None else summary.safety_filter.samples,
    }


def setting(runs: list[dict[str, Any]], filtered: bool) -> dict[str, Any]:
    gaps = np.array([r["gap_m"] for r in runs])
    return {
        "filter": filtered,
        "runs": len(runs),
        "runs_with_contacts": sum(r["contacts"] > 0 for r in runs),
        "least_gap_m": float(gaps.min()),
        "gap_p5_m": float(np.percentile(gaps, 5)),
        "mean_shape_error_median_m": float(np.median([r["mean_shape_error_m"] for r in runs])),
        "final_shape_error_median_m": float(np.median([r["final_shape_error_m"] for r in runs])),
        "final_shape_error_max_m": float(np.max([r["final_shape_error_m"] for r in runs])),
        "intervened_samples_median": float(np.median([r["intervened_samples"] for r in runs])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    start = time.process_time()
    rows = []
    for filtered in (False, True):
        rows.append(setting([one(seed, filtered) for seed in range(args.seeds)], filtered))
    result = {
        "seeds": args.seeds,
        "duration_s": DURATION_S,
        "cpu_time_s": time.process_time() - start,
        "rows": rows,
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

"""String stability, measured: the corridor_file built-in on the trail law beside the same file
on the l–ψ law; files of 8 through bends of 1 m, 1.4 m and 20 m at the robot's rate; the linear
range's overshoot against the control tick; and the analysis' peak link gains. Prints JSON;
``--out FILE`` also writes it (``benchmarks/results/string_stability.json``)."""

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np
from results_file import report

from formation.control import (
    Follower,
    Formation,
    LoopSettings,
    LPsiLaw,
    SegmentMotion,
    Simulator,
    TrailLaw,
)
from formation.control.analysis.string_stability import string_stability
from formation.control.model.leader import DrivenMotion
from formation.scenarios import loads_scenario, run
from formation.scenarios.spec.load import read_scenario_text

D, L = 0.2, 0.6
LIMITS = {"v_max": 1.5, "w_max": 3.0, "a_max": 2.0, "alpha_max": 8.0}


def _file(law: type[LPsiLaw], robots: int, **limits: float) -> Formation:
    followers = tuple(Follower(f"R{i}", law(f"R{i - 1}", L, math.pi)) for i in range(2, robots + 1))
    return Formation("R1", followers, D, **limits)


def _start(robots: int) -> list[list[float]]:
    return [[0.0, 0.0, 0.0]] + [[-(L + D) * k, 0.0, 0.0] for k in range(1, robots)]


def peak_ratios(peaks: np.ndarray) -> list[float]:
    """Each robot's peak |ω| over the largest of the robots ahead of it."""
    return [float(peaks[k] / peaks[:k].max()) for k in range(1, len(peaks))]


def corridor(law: str) -> dict[str, Any]:
    source, _ = read_scenario_text("corridor_file")
    result = run(loads_scenario(source.replace('law = "trail"', f'law = "{law}"'), "corridor"))
    names = result.scenario.formation.names
    motion = result.summary.motion
    peaks = np.array([motion[n].max_abs_w for n in names])
    return {
        "peak_w": peaks.tolist(),
        "max_peak_ratio": max(peak_ratios(peaks)),
        "contacts": result.summary.collisions,
        "robot_obstacle_m": result.summary.min_clearance.robot_obstacle,
        "final_shape_error": result.summary.final_shape_error,
        "saturated_s": max(m.saturated_s for m in motion.values()),
        "max_heading_offset": max(m.max_heading_offset for m in motion.values()),
        "obstacle_switches": sum(s.to == "l-obstacle" for s in result.summary.switches),
    }


def bend(radius: float) -> dict[str, float]:
    w = 0.5 / radius
    segments = SegmentMotion(((2.0, 0.5, 0.0), (math.pi / 2 / w, 0.5, w), (8.0, 0.5, 0.0)))
    motion = DrivenMotion(segments, rate=50.0, a_max=2.0, alpha_max=8.0)
    steps = round((4.0 + math.pi / 2 / w + 6.0) / 0.01)
    row = {}
    for law in (TrailLaw, LPsiLaw):
        out = Simulator(_file(law, 8, **LIMITS), LoopSettings(rate=50.0)).run(
            motion, _start(8), 0.01, steps
        )
        ratios = peak_ratios(np.abs(out.control[..., 1]).max(axis=0))
        row[f"{law.kind}_first_link"] = ratios[0]
        row[f"{law.kind}_max_ratio"] = max(ratios)
    return row


def linear_overshoot(dt: float) -> float:
    """A 0.01 rad/s quarter turn: the first follower's peak |ω| over its leader's, minus 1."""
    motion = SegmentMotion(((1.0, 0.5, 0.0), (157.08, 0.5, 0.01), (20.0, 0.5, 0.0)))
    out = Simulator(_file(TrailLaw, 2)).run(motion, _start(2), dt, round(8.0 / dt))
    peaks = np.abs(out.control[..., 1]).max(axis=0)
    return float(peaks[1] / peaks[0] - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    analysis = {
        law.kind: float(string_stability(_file(law, 4), 0.5).link_peak.max())
        for law in (TrailLaw, LPsiLaw)
    }
    result = {
        "corridor_file": {"trail": corridor("trail"), "l-psi": corridor("l-psi")},
        "bends": {f"r{r:g}m".replace(".", "_"): bend(r) for r in (1.0, 1.4, 20.0)},
        "linear_overshoot": {"100Hz": linear_overshoot(0.01), "400Hz": linear_overshoot(0.0025)},
        "analysis_link_peak": analysis,
    }
    report(result, args.out)


if __name__ == "__main__":
    main()

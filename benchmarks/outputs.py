"""What the outputs of two built-ins weigh: the default scenario's and the corridor's sample
counts, MCAP file sizes and the extent of the scene the figures draw. Prints JSON; ``--out
FILE`` also writes it (``benchmarks/results/outputs.json``, quoted by docs/foxglove.md and
docs/figures.md)."""

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from results_file import report

from formation.scenarios import load_scenario, run
from formation.scenarios.report.foxglove import write_mcap


def measure(name: str) -> dict[str, Any]:
    result = run(load_scenario(name))
    pose = result.trajectory.pose[..., :2]
    corners = [pose.reshape(-1, 2)]
    for wall in result.scenario.walls:
        corners.append(np.asarray(wall.center)[None] + [[-1, -1], [1, 1]] * np.asarray(wall.half))
    points = np.concatenate(corners)
    points = points[np.isfinite(points).all(axis=1)]
    width, height = points.max(axis=0) - points.min(axis=0)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.mcap"
        write_mcap(result, path)
        size = path.stat().st_size
    return {
        "samples": len(result.trajectory.t),
        "steps": result.scenario.steps,
        "mcap_mb": size / 1e6,
        "scene_width_m": float(width),
        "scene_height_m": float(height),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    result = {name: measure(name) for name in ("obstacle_optimal", "corridor")}
    report(result, args.out)


if __name__ == "__main__":
    main()

"""Rendering the default scenario's animation, as an MP4 (ffmpeg) and as a GIF (ffmpeg hidden),
interleaved in one run: CPU seconds (the renderer's and ffmpeg's), wall seconds and peak
memory, medians over ``--repeats``; with the MP4 ÷ GIF ratio of CPU time, against a target of
1.2×, and the GIF's CPU seconds and peak memory against the targets of 8 s and 250 MB (CPU
time, as wall time on a shared machine says little). Each case runs in a fresh process
(peak memory is per process); the run alone is measured too, so the animation's own cost
shows. ``--matplotlib`` also times matplotlib's own FFMpegWriter once (a full redraw and
``savefig`` per frame: what ``--animate`` did before). Prints JSON."""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

from results_file import report

CASE = """
import json, pathlib, resource, sys, tempfile, time
import matplotlib
from formation.scenarios import load_scenario, run
what = sys.argv[1]
if what == "gif":
    matplotlib.rcParams["animation.ffmpeg_path"] = "/nonexistent/ffmpeg"
result = run(load_scenario("obstacle_optimal"))
folder = pathlib.Path(tempfile.mkdtemp())
wall, cpu = time.perf_counter(), time.process_time()
children = resource.getrusage(resource.RUSAGE_CHILDREN)
if what in ("gif", "mp4"):
    from formation.scenarios.plots.animation import animate
    path = animate(result, folder)
    assert path.suffix == "." + what, path
elif what == "matplotlib":
    from matplotlib import animation
    from formation.scenarios.plots.animation import frame_samples
    from formation.scenarios.plots.scene import DPI, build
    frames = frame_samples(result.trajectory.t)
    scene = build(result, frames)
    movie = animation.FuncAnimation(scene.figure, scene.draw, frames=range(len(frames)))
    movie.save(str(folder / "a.mp4"), writer=animation.FFMpegWriter(fps=12), dpi=DPI)
after = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({
    "seconds": time.perf_counter() - wall,
    "cpu_seconds": time.process_time() - cpu + after.ru_utime + after.ru_stime
    - children.ru_utime - children.ru_stime,
    "bytes": sum(p.stat().st_size for p in folder.iterdir()),
    "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
}))
"""
TARGET_S, TARGET_MB, TARGET_RATIO = 8.0, 250.0, 1.2


def measure(what: str) -> dict[str, float]:
    """One case in a fresh process: its seconds, its output's size and its peak memory (the
    Python process's; ffmpeg's is its own)."""
    done = subprocess.run(
        [sys.executable, "-c", CASE, what], capture_output=True, text=True, check=True
    )
    numbers: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return numbers


def _medians(rows: list[dict[str, float]]) -> dict[str, float]:
    return {key: statistics.median(row[key] for row in rows) for key in rows[0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--matplotlib", action="store_true", help="also time FFMpegWriter")
    args = parser.parse_args()
    alone = measure("run")  # first: the peak memory it reports is the run's alone
    cases: dict[str, list[dict[str, float]]] = {"gif": [], "mp4": []}
    for _ in range(args.repeats):
        for what, rows in cases.items():
            rows.append(measure(what))
    gif, mp4 = _medians(cases["gif"]), _medians(cases["mp4"])
    result: dict[str, Any] = {
        "scenario": "obstacle_optimal",
        "repeats": args.repeats,
        "run_alone_peak_mb": alone["peak_mb"],
        "gif": gif,
        "mp4": mp4,
        "mp4_over_gif_cpu": mp4["cpu_seconds"] / gif["cpu_seconds"],
        "mp4_over_gif_wall": mp4["seconds"] / gif["seconds"],
        "gif_cpu_seconds": gif["cpu_seconds"],
        "peak_mb": max(row["peak_mb"] for rows in cases.values() for row in rows),
        "targets": {"seconds": TARGET_S, "peak_mb": TARGET_MB, "mp4_over_gif": TARGET_RATIO},
    }
    if args.matplotlib:
        result["matplotlib_ffmpeg_writer"] = measure("matplotlib")
    result["within_targets"] = (
        result["mp4_over_gif_cpu"] <= TARGET_RATIO
        and gif["cpu_seconds"] <= TARGET_S
        and result["peak_mb"] <= TARGET_MB
    )
    report(result, args.out)


if __name__ == "__main__":
    main()

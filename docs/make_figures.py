"""Regenerate the figures shown in docs/figures.md: every figure of the default scenario, the
corridor's paths and graphs (a long scene in panels), the bent corridor's paths, the file of
twelve through it on the trail law and on the l–ψ law, crossing_turn's paths (a moving
disc), a frame of the animation and one of crossing_turn's (the camera following), a crowd of
101 robots, a small sweep, and the optimal-vs-feedback figure from
benchmarks/results/compare.json (measured by `formation compare --out benchmarks/results`;
re-solving it is that command's job).

    python docs/make_figures.py
"""

import json
import math
from pathlib import Path

from formation.scenarios import load_scenario, loads_scenario, run
from formation.scenarios.jobs.compare import Row, compare_figure
from formation.scenarios.plots.animation import frame_samples
from formation.scenarios.plots.crowd import crowd_paths_figure, crowd_shape_figure
from formation.scenarios.plots.figures import graphs_figure, paths_figure, write_figures
from formation.scenarios.plots.framing import snapshot_samples
from formation.scenarios.plots.scene import build
from formation.scenarios.spec.load import parse_toml, read_scenario_text
from formation.scenarios.sweep import execute, parse_axis, plan_sweep, sweep_figure

HERE = Path(__file__).parent
OUT = HERE / "figures"
ROOT = HERE.parent


def _crowd(robots: int, *, limits: bool = True, duration: float = 20.0) -> str:
    """A leader turning gently and ``robots - 1`` l–ψ followers in ten rays behind it, started
    off their places, for ``duration`` s; with ``limits``, a robot's. (Without them the safety
    filter's box is its own, docs/safety.md: its commands in this crowd grew without bound and
    the rollout diverged at 1 s before it had one.)"""
    robot = "v_max = 1.5\nv_min = -0.5\nw_max = 3.0\na_max = 2.0\nalpha_max = 8.0\n"
    blocks = [
        f'name = "crowd"\nduration = {duration}\ndt = 0.01\n[robot]\nd = 0.1\nradius = 0.05\n'
        + (robot if limits else "")
        + '[leader]\nname = "R0"\nstart = [0.0, 0.0, 0.0]\nv = 0.5\nw = 0.05'
    ]
    for i in range(1, robots):
        l, turned = 0.5 + 0.2 * ((i - 1) // 10), 1.9 + 0.27 * ((i - 1) % 10)
        psi = math.remainder(turned, 2 * math.pi)  # the same bearing, within [-π, π]
        x, y = -l * math.cos(psi - math.pi) * 1.3, l * math.sin(psi) * 1.3
        blocks.append(
            f'[[followers]]\nname = "R{i}"\nlaw = "l-psi"\nleader = "R0"\nl = {l:.2f}\n'
            f"psi = {psi:.3f}\nstart = [{-abs(x) - 0.3:.3f}, {y:.3f}, 0.0]"
        )
    return "\n".join(blocks) + "\n"


def main() -> None:
    OUT.mkdir(exist_ok=True)
    default = run(load_scenario("obstacle_optimal"))
    write_figures(default, OUT)
    turn = run(load_scenario("crossing_turn"))
    paths_figure(turn, OUT / "crossing_turn_paths.png")
    for result, share, name in ((default, 2, "animation"), (turn, 3, "crossing_turn")):
        frames = frame_samples(result.trajectory.t)  # a frame as the MP4 and the GIF draw it
        scene = build(result, frames)
        scene.draw(len(frames) // share)
        scene.figure.savefig(OUT / f"{name}_frame.png")
    crowd = run(loads_scenario(_crowd(101)))
    crowd_paths_figure(crowd, OUT / "crowd_paths.png", snapshot_samples(crowd.trajectory.t))
    crowd_shape_figure(crowd, OUT / "crowd_shape.png")
    corridor = run(load_scenario("corridor"))
    paths_figure(corridor, OUT / "corridor_paths.png")
    graphs_figure(corridor, OUT / "corridor_graphs.png")
    paths_figure(run(load_scenario("corridor_bend")), OUT / "corridor_bend_paths.png")
    file_text, file_source = read_scenario_text("corridor_file")
    paths_figure(run(loads_scenario(file_text, file_source)), OUT / "corridor_file_paths.png")
    lpsi = file_text.replace('law = "trail"', 'law = "l-psi"').replace(
        'name = "corridor_file"', 'name = "corridor_file_on_l_psi"'
    )
    paths_figure(run(loads_scenario(lpsi, file_source)), OUT / "corridor_file_lpsi_paths.png")
    text, source = read_scenario_text("lines_and_arcs")
    axes = [parse_axis("sensing.noise_l=0,0.02,0.05")]
    sweep = plan_sweep(parse_toml(text, source), source, axes, seeds=4)
    sweep_figure(sweep, execute(sweep, workers=2), OUT / "sweep.png")
    rows = json.loads((ROOT / "benchmarks" / "results" / "compare.json").read_text())["rows"]
    compare_figure([Row(**r) for r in rows], OUT / "compare.png")
    for png in sorted(OUT.glob("*.png")):
        print(png.relative_to(ROOT))


if __name__ == "__main__":
    main()

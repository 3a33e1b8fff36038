"""An animation of a run: robots moving with their recent trails, coloured by their active law
outline. A GIF (an MP4 where ffmpeg exists), rendered headless with a progress bar."""

from collections.abc import Callable
from pathlib import Path

import numpy as np
from formation.control.modes import Mode
from formation.scenarios.figures import LAW_COLOURS, body_outline, draw_obstacles, robot_colours
from formation.scenarios.pipeline import RunResult
from matplotlib import animation
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

FPS = 12
MAX_FRAMES = 240
TRAIL_S = 3.0


def animate(
    result: RunResult, folder: Path, progress: Callable[[int, int], None] | None = None
) -> Path:
    """Write ``animation.mp4`` (with ffmpeg) or ``animation.gif`` into ``folder``."""
    scenario, trajectory = result.scenario, result.trajectory
    t, pose = trajectory.t, trajectory.pose
    frames = np.unique(
        np.linspace(0, len(t) - 1, min(MAX_FRAMES, int(t[-1] * FPS) + 1)).round().astype(int)
    )
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    xy = pose[..., :2].reshape(-1, 2)
    pad = 4 * scenario.robot.radius
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    draw_obstacles(ax, scenario)
    colours = robot_colours(len(trajectory.names))
    trails = [ax.plot([], [], color=c, lw=1.2)[0] for c in colours]
    bodies = [
        Polygon(body_outline(pose[0, r], scenario.robot.radius), fc=c, ec="k", lw=1.5)
        for r, c in enumerate(colours)
    ]
    for body in bodies:
        ax.add_patch(body)
    title = ax.set_title("")
    trail_samples = max(1, int(TRAIL_S / max(t[1] - t[0], 1e-9)))

    def draw(k: int) -> list[Artist]:
        start = max(0, k - trail_samples)
        for r, (trail, body) in enumerate(zip(trails, bodies, strict=True)):
            trail.set_data(pose[start : k + 1, r, 0], pose[start : k + 1, r, 1])
            body.set_xy(body_outline(pose[k, r], scenario.robot.radius))
            body.set_edgecolor(LAW_COLOURS[Mode(trajectory.mode[k, r]).label])
        title.set_text(f"{scenario.name}   t = {t[k]:5.1f} s   (outline: active law)")
        return [*trails, *bodies, title]

    movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    writer: animation.AbstractMovieWriter
    if animation.writers.is_available("ffmpeg"):
        path, writer = folder / "animation.mp4", animation.FFMpegWriter(fps=FPS)
    else:
        path, writer = folder / "animation.gif", animation.PillowWriter(fps=FPS)
    movie.save(str(path), writer=writer, dpi=90, progress_callback=progress)
    return path

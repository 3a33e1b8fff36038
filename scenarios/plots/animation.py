"""An animation of a run: the robots to scale (disc, heading, the law they run as the disc's
rim), the formation graph's edges, recent trails and a clock. A GIF (an MP4 where ffmpeg
exists), rendered headless by updating the artists of one figure, with a progress bar.

Frames are at most FPS per second of simulated time and play in real time; GIF frames are
drawn by blitting the moving artists over a static background and kept as 8-bit palette
images, a quarter of the memory of RGBA."""

import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Polygon
from PIL import Image

from formation.control.model.modes import Mode
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import (
    LAW_COLOURS,
    draw_obstacles,
    graph_edges,
    heading_mark,
    robot_colours,
)

FPS = 12
MAX_FRAMES = 600
TRAIL_S = 3.0
DPI = 80
PALETTE_COLOURS = 96
"""A GIF frame's colours, shared by every frame (the palette of the colours drawn)."""
MAX_NAMED = 20
"""Robots named by colour in a legend up to this many (beyond, a legend of colours says
nothing)."""


def _write_gif(
    fig: Figure,
    artists: list[Artist],
    draw: Callable[[int], object],
    frames: np.ndarray,
    frame_ms: int,
    path: Path,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Render the static figure once, then per frame only the moving ``artists`` over it
    (blitting), each frame kept as an 8-bit palette image on the first frame's palette."""
    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(DPI)
    for artist in artists:
        artist.set_animated(True)
    canvas.draw()
    fig.set_layout_engine("none")  # settled: not solved again for every frame
    background = canvas.copy_from_bbox(fig.bbox)

    def render(k: int) -> Image.Image:
        canvas.restore_region(background)
        draw(k)
        for artist in artists:
            fig.draw_artist(artist)
        return Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])

    # The palette from the colours drawn over the whole run (the first, middle and last frames
    # side by side): the first frame alone has no trails, and trails mapped onto its palette
    # lost their robots' colours.
    probes = [render(int(frames[i])) for i in (0, len(frames) // 2, len(frames) - 1)]
    strip = Image.new("RGB", (sum(p.width for p in probes), probes[0].height))
    for i, probe in enumerate(probes):
        strip.paste(probe, (i * probe.width, 0))
    palette = strip.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)
    images: list[Image.Image] = []
    for i, k in enumerate(frames):
        images.append(render(int(k)).quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(i, len(frames))
    first, *rest = images
    first.save(path, save_all=True, append_images=rest, duration=frame_ms, loop=0)


def frame_samples(t: np.ndarray) -> np.ndarray:
    """The samples shown: at most FPS a simulated second, and MAX_FRAMES in all."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    stride = max(1, math.ceil(1.0 / (FPS * dt) - 1e-9), -(-len(t) // MAX_FRAMES))
    samples: np.ndarray = np.arange(0, len(t), stride)
    return samples


def animate(
    result: RunResult, folder: Path, progress: Callable[[int, int], None] | None = None
) -> Path:
    """Write ``animation.mp4`` (with ffmpeg) or ``animation.gif`` into ``folder``."""
    scenario, trajectory = result.scenario, result.trajectory
    t, pose, radius = trajectory.t, trajectory.pose, scenario.robot.radius
    xy = pose[..., :2].reshape(-1, 2)
    pad = 4 * radius
    low, high = np.nanmin(xy, axis=0) - pad, np.nanmax(xy, axis=0) + pad
    height = float(np.clip(7.5 * (high[1] - low[1]) / (high[0] - low[0]), 2.0, 6.0))
    fig = Figure(figsize=(9, height + 0.9), layout="constrained")
    ax = fig.subplots()
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    draw_obstacles(ax, scenario, still_only=True)
    movers = [o for o in scenario.obstacles if o.moving]
    moving_discs = [Circle(o.center, o.radius, color="0.6", zorder=1) for o in movers]
    for disc_patch in moving_discs:
        ax.add_patch(disc_patch)
    colours = robot_colours(len(trajectory.names))
    trails = [ax.plot([], [], color=c, lw=1.2)[0] for c in colours]  # opaque: the robot's own
    edges = LineCollection([], colors="0.35", linewidths=0.8, linestyles="dashed", zorder=3)
    ax.add_collection(edges)
    discs = [Circle((0, 0), radius, fc=c, ec="k", lw=1.6, zorder=4) for c in colours]
    marks = [Polygon(np.zeros((3, 2)), closed=True, fc="white", lw=0, zorder=5) for _ in colours]
    for patch in (*discs, *marks):
        ax.add_patch(patch)
    clock = ax.text(0.01, 0.97, "", transform=ax.transAxes, va="top", fontsize=10, zorder=6)
    laws = {Mode(int(m)).label for m in np.unique(trajectory.mode)}
    handles = [
        Patch(fc="white", ec=LAW_COLOURS[k], lw=2.2, label=k) for k in LAW_COLOURS if k in laws
    ]
    fig.legend(handles=handles, loc="outside right upper", title="rim: law", fontsize=8)
    if len(trajectory.names) <= MAX_NAMED:  # by colour, drawn once: a text a frame is slow
        named = [
            Patch(fc=c, ec="k", lw=0.5, label=n)
            for n, c in zip(trajectory.names, colours, strict=True)
        ]
        fig.legend(handles=named, loc="outside right lower", title="robot", fontsize=8)
    ax.set_title(f"{scenario.name}")
    trail_samples = max(1, int(TRAIL_S / max(float(t[1] - t[0]) if len(t) > 1 else 1.0, 1e-9)))

    def draw(k: int) -> list[Artist]:
        start = max(0, k - trail_samples)
        for r, (trail, disc, mark) in enumerate(zip(trails, discs, marks, strict=True)):
            trail.set_data(pose[start : k + 1, r, 0], pose[start : k + 1, r, 1])
            disc.set_center((float(pose[k, r, 0]), float(pose[k, r, 1])))
            disc.set_edgecolor(LAW_COLOURS[Mode(int(trajectory.mode[k, r])).label])
            mark.set_xy(heading_mark(pose[k, r], radius))
        edges.set_segments([pose[k, [a, b], :2] for a, b in graph_edges(result, k)])
        clock.set_text(f"t = {t[k]:5.1f} s")
        for obstacle, patch in zip(movers, moving_discs, strict=True):
            x, y = obstacle.center_at(t[k])
            patch.set_center((float(x), float(y)))
        return [*trails, *discs, *marks, *moving_discs, edges, clock]

    frames = frame_samples(t)
    if animation.writers.is_available("ffmpeg"):
        path = folder / "animation.mp4"
        movie = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
        FigureCanvasAgg(fig)
        try:
            movie.save(
                str(path),
                writer=animation.FFMpegWriter(fps=FPS),
                dpi=DPI,
                progress_callback=progress,
            )
            return path
        except (OSError, subprocess.CalledProcessError):  # an ffmpeg that fails: a GIF then
            path.unlink(missing_ok=True)
    path = folder / "animation.gif"
    frame_ms = round(1000 * float(t[frames[1]] - t[frames[0]])) if len(frames) > 1 else 100
    moving: list[Artist] = [*trails, *discs, *marks, *moving_discs, edges, clock]
    _write_gif(fig, moving, draw, frames, frame_ms, path, progress)
    return path

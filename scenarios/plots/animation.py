"""An animation of a run: the robots to scale and named (disc, heading, the law they run as the
disc's rim), the formation graph's edges, recent trails, the moving discs with the track the
leader predicted for them, and a clock; for a scene too large to show whole with robots at
least 12 px wide, a camera that follows the formation, with an overview (:mod:`.scene`,
:mod:`.camera`). A GIF (an MP4 where ffmpeg exists), rendered headless by updating the artists
of one figure, with a progress bar.

Frames are at most FPS per second of simulated time and play in real time; GIF frames are
drawn by blitting the moving artists over a static background and kept as 8-bit palette
images, a quarter of the memory of RGBA."""

import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from numpy.typing import NDArray
from PIL import Image

from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.scene import DPI, Scene, build

FPS = 12
MAX_FRAMES = 600
PALETTE_COLOURS = 96
"""A GIF frame's colours, shared by every frame (the palette of the colours drawn)."""


def _write_gif(
    scene: Scene,
    count: int,
    frame_ms: int,
    path: Path,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Render the static figure once, then per frame only the moving artists over it
    (blitting), each frame kept as an 8-bit palette image on the first frame's palette."""
    fig = scene.figure
    canvas = FigureCanvasAgg(fig)
    for artist in scene.moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(i: int) -> Image.Image:
        canvas.restore_region(background)
        scene.draw(i)
        for artist in scene.moving:
            fig.draw_artist(artist)
        return Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])

    # The palette from the colours drawn over the whole run (the first, middle and last frames
    # side by side): the first frame alone has no trails, and trails mapped onto its palette
    # lost their robots' colours.
    probes = [render(i) for i in (0, count // 2, count - 1)]
    strip = Image.new("RGB", (sum(p.width for p in probes), probes[0].height))
    for i, probe in enumerate(probes):
        strip.paste(probe, (i * probe.width, 0))
    palette = strip.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)
    images: list[Image.Image] = []
    for i in range(count):
        images.append(render(i).quantize(palette=palette, dither=Image.Dither.NONE))
        if progress is not None:
            progress(i, count)
    first, *rest = images
    first.save(path, save_all=True, append_images=rest, duration=frame_ms, loop=0)


def frame_samples(t: NDArray[np.float64]) -> NDArray[np.int_]:
    """The samples shown: at most FPS a simulated second, and MAX_FRAMES in all."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    stride = max(1, math.ceil(1.0 / (FPS * dt) - 1e-9), -(-len(t) // MAX_FRAMES))
    samples: NDArray[np.int_] = np.arange(0, len(t), stride)
    return samples


def animate(
    result: RunResult, folder: Path, progress: Callable[[int, int], None] | None = None
) -> Path:
    """Write ``animation.mp4`` (with ffmpeg) or ``animation.gif`` into ``folder``."""
    t = result.trajectory.t
    frames = frame_samples(t)
    scene = build(result, frames)
    if animation.writers.is_available("ffmpeg"):
        path = folder / "animation.mp4"
        movie = animation.FuncAnimation(
            scene.figure, scene.draw, frames=range(len(frames)), blit=False
        )
        FigureCanvasAgg(scene.figure)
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
    _write_gif(scene, len(frames), frame_ms, path, progress)
    return path

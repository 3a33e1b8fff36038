"""An animation of a run: the robots to scale and named (disc, heading, the law they run as the
disc's rim), the formation graph's edges, recent trails, the moving discs with the track the
leader predicted for them, and a clock; for a scene too large to show whole with robots at
least 12 px wide, a camera that follows the formation, with an overview (:mod:`.scene`,
:mod:`.camera`). A GIF (an MP4 where ffmpeg exists), rendered headless by updating the artists
of one figure, with a progress bar.

Frames are at most FPS per second of simulated time and play in real time. They are drawn by
blitting the moving artists over a static background, and piped raw to ffmpeg
(:mod:`.video`) or, for the GIF, made 8-bit palette images as Pillow writes them, which keeps
only each frame's change from the one before."""

import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from numpy.typing import NDArray
from PIL import Image

from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.scene import Scene, build
from formation.scenarios.plots.video import ffmpeg_available, write_mp4

FPS = 12
MAX_FRAMES = 600
PALETTE_COLOURS = 96
"""A GIF frame's colours, shared by every frame (the palette of the colours drawn)."""


def _blitter(scene: Scene) -> tuple[Callable[[int], memoryview], tuple[int, int]]:
    """A function that renders frame ``i`` and returns the canvas's RGBA buffer (reused by the
    next frame), and the frame's (width, height) in pixels. The static figure is rendered
    once; each frame restores it and draws only the moving artists over it (blitting)."""
    fig = scene.figure
    canvas = FigureCanvasAgg(fig)
    for artist in scene.moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(i: int) -> memoryview:
        canvas.restore_region(background)
        scene.draw(i)
        for artist in scene.moving:
            fig.draw_artist(artist)
        buffer: memoryview = canvas.buffer_rgba()
        return buffer

    width, height = canvas.get_width_height()
    return render, (int(width), int(height))


def _write_gif(
    render: Callable[[int], memoryview],
    count: int,
    frame_ms: int,
    path: Path,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Each frame kept as an 8-bit palette image on one palette."""

    def image(i: int) -> Image.Image:
        return Image.fromarray(np.asarray(render(i))[..., :3])

    # The palette from the colours drawn over the whole run (the first, middle and last frames
    # side by side): the first frame alone has no trails, and trails mapped onto its palette
    # lost their robots' colours.
    probes = [image(i) for i in (0, count // 2, count - 1)]
    strip = Image.new("RGB", (sum(p.width for p in probes), probes[0].height))
    for i, probe in enumerate(probes):
        strip.paste(probe, (i * probe.width, 0))
    palette = strip.quantize(colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT)

    def frame(i: int) -> Image.Image:
        quantized = image(i).quantize(palette=palette, dither=Image.Dither.NONE)
        if progress is not None:
            progress(i, count)
        return quantized

    # The frames made as Pillow writes them (it keeps only each frame's change from the last):
    # all of them held at once took 0.42 MB a frame at 1072 × 396 px.
    rest = (frame(i) for i in range(1, count))
    frame(0).save(path, save_all=True, append_images=rest, duration=frame_ms, loop=0)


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
    frame_s = float(t[frames[1]] - t[frames[0]]) if len(frames) > 1 else 0.1
    render, size = _blitter(scene)
    if ffmpeg_available():
        path = folder / "animation.mp4"
        try:
            write_mp4(render, len(frames), size, frame_s, path, progress)
            return path
        except (OSError, subprocess.CalledProcessError):  # an ffmpeg that fails: a GIF then
            path.unlink(missing_ok=True)
    path = folder / "animation.gif"
    _write_gif(render, len(frames), round(1000 * frame_s), path, progress)
    return path

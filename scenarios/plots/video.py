"""An MP4 from rendered frames: each frame's RGBA buffer piped raw to ffmpeg, which encodes
it as H.264 (libx264 at its ``veryfast`` preset), padded to even dimensions as yuv420p needs.

Matplotlib's ``FFMpegWriter`` redraws the whole figure and saves it through ``savefig`` for
each frame: several times the CPU time of the frames blitted and piped (``benchmarks/animation.py
--matplotlib`` measures both)."""

import subprocess
from collections.abc import Callable
from pathlib import Path

from matplotlib import animation

PRESET = "veryfast"
QUALITY = 23
"""libx264's constant rate factor: its default, visually lossless for line drawings."""


def ffmpeg_available() -> bool:
    """Whether matplotlib finds ffmpeg (``animation.ffmpeg_path``, on PATH by default)."""
    return bool(animation.writers.is_available("ffmpeg"))


def write_mp4(
    render: Callable[[int], memoryview],
    count: int,
    size: tuple[int, int],
    frame_s: float,
    path: Path,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Encode frames ``render(0)`` … ``render(count - 1)`` (RGBA, ``size`` = (width, height)
    pixels), each shown ``frame_s`` seconds, into ``path``. Raises OSError or
    CalledProcessError where ffmpeg fails."""
    width, height = size
    command = [
        str(animation.FFMpegWriter.bin_path()),
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgba",
        "-s",
        f"{width}x{height}",
        "-framerate",
        f"{1.0 / frame_s:.9g}",
        "-i",
        "pipe:0",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2:color=white",
        "-c:v",
        "libx264",
        "-preset",
        PRESET,
        "-crf",
        str(QUALITY),
        "-pix_fmt",
        "yuv420p",
        "-movflags",
        "+faststart",
        str(path),
    ]
    with subprocess.Popen(
        command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    ) as ffmpeg:
        assert ffmpeg.stdin is not None and ffmpeg.stderr is not None
        try:
            for i in range(count):
                ffmpeg.stdin.write(render(i))
                if progress is not None:
                    progress(i, count)
        finally:
            ffmpeg.stdin.close()
            errors = ffmpeg.stderr.read()
            code = ffmpeg.wait()
    if code != 0:
        raise subprocess.CalledProcessError(code, command, stderr=errors)

"""What the figures and the animation show, checked on their data rather than their pixels:
the panels of a long scene, the intervals shaded, the frames of the animation."""

import itertools
import json
import logging
import os
import re
import subprocess
from fractions import Fraction

import numpy as np
import pytest
from PIL import Image

from formation.scenarios import load_scenario, loads_scenario, run
from formation.scenarios.plots.animation import FPS, animate, frame_samples
from formation.scenarios.plots.drawing import graph_edges
from formation.scenarios.plots.figures import write_figures
from formation.scenarios.plots.framing import panels, snapshot_samples
from formation.scenarios.plots.timelines import intervals
from formation.scenarios.spec.load import read_scenario_text


def test_intervals_are_the_runs_of_a_mask():
    t = np.arange(10.0)
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], dtype=bool)
    assert intervals(mask, t) == [(1.0, 3.0), (5.0, 6.0), (8.0, 9.0)]
    assert intervals(np.zeros(10, dtype=bool), t) == []


def test_a_long_scene_is_cut_into_panels_and_a_compact_one_is_not():
    corridor = run(load_scenario("corridor"), backend="casadi")
    cut = panels(corridor)
    assert 2 <= len(cut) <= 4
    xs = corridor.trajectory.pose[..., 0]
    assert cut[0][0] <= np.nanmin(xs) and cut[-1][1] >= np.nanmax(xs)
    assert all(a[1] > b[0] for a, b in itertools.pairwise(cut))  # they overlap
    # The graph drawn at each instant is the phase's: single file halfway, a triangle at the end.
    middle = graph_edges(corridor, len(corridor.trajectory.t) // 2)
    assert all(len([e for e in middle if e[1] == f]) == 1 for _, f in middle)
    compact = run(load_scenario("lines_and_arcs"), backend="casadi")
    assert len(panels(compact)) == 1
    samples = snapshot_samples(compact.trajectory.t)
    assert samples[0] == 0 and samples[-1] == len(compact.trajectory.t) - 1


def test_the_animation_has_a_frame_per_shown_sample(tmp_path):
    result = run(load_scenario("lines_and_arcs"), backend="casadi")
    path = animate(result, tmp_path)
    frames = frame_samples(result.trajectory.t)
    assert len(frames) <= FPS * result.trajectory.t[-1] + 1
    if path.suffix == ".gif":
        with Image.open(path) as gif:
            assert gif.n_frames == len(frames)
            step = result.trajectory.t[frames[1]] - result.trajectory.t[frames[0]]
            assert gif.info["duration"] == round(1000 * step)  # real time
            assert step >= 1 / FPS - 1e-9
    else:  # ffmpeg's: piped frames, each one in the file, at the GIF's rate
        probe = subprocess.run(
            [
                "ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                "-show_entries", "stream=nb_read_frames,r_frame_rate,width,height",
                "-of", "json", str(path),
            ],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        (stream,) = json.loads(probe.stdout)["streams"]
        assert int(stream["nb_read_frames"]) == len(frames)
        step = result.trajectory.t[frames[1]] - result.trajectory.t[frames[0]]
        assert float(Fraction(stream["r_frame_rate"])) == pytest.approx(1 / step)
        assert stream["width"] % 2 == 0 and stream["height"] % 2 == 0
    write_figures(result, tmp_path)
    names = {p.name for p in tmp_path.iterdir()}
    assert {"paths.png", "motion.png", "shape.png", "laws.png"} <= names


def test_animating_a_still_scene_logs_no_warning(tmp_path, caplog):
    """matplotlib's FFMpegWriter resized the figure to even pixels, and the still view's
    aspect then logged "Ignoring fixed y limits to fulfill fixed data aspect" into
    `formation run --animate`'s output."""
    result = run(load_scenario("obstacle_optimal"), backend="casadi")
    with caplog.at_level(logging.WARNING):
        animate(result, tmp_path)
    assert [r.getMessage() for r in caplog.records] == []


def test_a_failing_ffmpeg_leaves_a_gif(tmp_path, monkeypatch):
    """An ffmpeg on PATH that exits 1: the run was lost (exit 1) before."""
    tools = tmp_path / "bin"
    tools.mkdir()
    (tools / "ffmpeg").write_text("#!/bin/sh\nexit 1\n")
    (tools / "ffmpeg").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tools}:{os.environ['PATH']}")
    text, source = read_scenario_text("lines_and_arcs")
    short = re.sub(r"^duration = [^\n#]*", "duration = 3.0", text, flags=re.M)  # a few frames
    result = run(loads_scenario(short, source), backend="casadi")
    out = tmp_path / "out"
    out.mkdir()
    path = animate(result, out)
    assert path.name == "animation.gif" and [p.name for p in out.iterdir()] == ["animation.gif"]
    with Image.open(path) as gif:  # every frame, made as Pillow wrote them
        assert gif.n_frames == len(frame_samples(result.trajectory.t))

"""The animation's camera: a fixed scale at which a robot is at least 12 px wide, a view that
keeps every robot in it, moves smoothly and stays in the scene; and a whole scene shown still
when it fits. (The moving discs' predicted tracks: tests/test_replanning.py.)"""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from formation.scenarios import load_scenario, run
from formation.scenarios.plots.animation import frame_samples
from formation.scenarios.plots.camera import MIN_ROBOT_PX, ROBOT_PX, follow
from formation.scenarios.plots.scene import VIEW_PX, build


def _inside(camera, xy, radius):
    for i, frame in enumerate(xy):
        (x_lo, x_hi), (y_lo, y_hi) = camera.limits(i)
        finite = frame[np.all(np.isfinite(frame), axis=1)]
        assert (finite[:, 0] - radius >= x_lo - 1e-9).all()
        assert (finite[:, 0] + radius <= x_hi + 1e-9).all()
        assert (finite[:, 1] - radius >= y_lo - 1e-9).all()
        assert (finite[:, 1] + radius <= y_hi + 1e-9).all()


def test_a_formation_driving_100_m_is_followed_at_a_fixed_scale():
    t = np.linspace(0.0, 100.0, 1201)
    offsets = np.array([[0.0, 0.0], [-1.0, 0.8], [-1.0, -0.8]])
    lead = np.stack([t, 2.0 * np.sin(t / 10.0)], axis=1)
    xy = lead[:, None, :] + offsets[None]
    scene = np.array([xy.reshape(-1, 2).min(axis=0), xy.reshape(-1, 2).max(axis=0)])
    camera = follow(xy, t, 0.15, scene, view_px=VIEW_PX)
    assert not camera.still
    assert 2 * 0.15 * camera.px_per_m == pytest.approx(ROBOT_PX)
    assert camera.width * camera.px_per_m <= VIEW_PX[0] + 1e-9
    _inside(camera, xy, 0.15)
    step = np.abs(np.diff(camera.centre, axis=0)).max()
    assert step <= 1.5 * (t[1] - t[0]) * np.hypot(1.0, 0.2)  # no faster than the robots
    low, high = scene[0] - 0.6, scene[1] + 0.6
    half = np.array([camera.width, camera.height]) / 2
    assert (camera.centre - half >= low - 1e-9).all()
    assert (camera.centre + half <= high + 1e-9).all()


def test_a_formation_wider_than_the_view_is_drawn_smaller_and_whole():
    t = np.linspace(0.0, 100.0, 101)
    offsets = np.stack([np.zeros(40), np.linspace(-30.0, 30.0, 40)], axis=1)
    xy = np.stack([t, np.zeros_like(t)], axis=1)[:, None, :] + offsets[None]
    scene = np.array([xy.reshape(-1, 2).min(axis=0), xy.reshape(-1, 2).max(axis=0)])
    camera = follow(xy, t, 0.15, scene, view_px=VIEW_PX)
    assert 2 * 0.15 * camera.px_per_m < MIN_ROBOT_PX
    _inside(camera, xy, 0.15)


@pytest.mark.parametrize(("name", "still"), [("obstacle_optimal", True), ("corridor", False)])
def test_the_builtins_robots_are_at_least_12_px_and_always_in_view(name, still):
    result = run(load_scenario(name))
    frames = frame_samples(result.trajectory.t)
    scene = build(result, frames)
    assert scene.camera.still is still
    radius = result.scenario.robot.radius
    _inside(scene.camera, result.trajectory.pose[frames, :, :2], radius)
    # In pixels, as drawn: the disc's width on the canvas, in the middle frame.
    i = len(frames) // 2
    scene.draw(i)
    FigureCanvasAgg(scene.figure).draw()
    x, y = result.trajectory.pose[frames[i], 0, :2]
    ends = scene.view.transData.transform([[x - radius, y], [x + radius, y]])
    assert ends[1, 0] - ends[0, 0] >= MIN_ROBOT_PX - 1e-6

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


def _view_holds(camera, i, low, high, slack=1e-6):  # type: ignore[no-untyped-def]
    (x_lo, x_hi), (y_lo, y_hi) = camera.limits(i)
    return (
        low[0] >= x_lo - slack
        and high[0] <= x_hi + slack
        and low[1] >= y_lo - slack
        and high[1] <= y_hi + slack
    )


@pytest.mark.parametrize("name", ["corridor_file", "crossing_turn"])
def test_the_camera_keeps_in_view_what_the_robots_react_to(name):
    """corridor_file's outer and lower walls were never in view; crossing_turn's disc was in
    neither the view nor the overview at 2.2 s and 5.0 s (only its dashed prediction), and
    the overview clipped it at 21.6 s. Every wall within reach of a robot (where it is
    nearest), every disc within reach and its predicted disc now, in every frame: in the view,
    and (the moving discs) in the overview."""
    from formation.scenarios.plots.attention import DISC_REACH_M, WALL_REACH_M
    from formation.scenarios.plots.predicted import predictions

    result = run(load_scenario(name))
    frames = frame_samples(result.trajectory.t)
    scene = build(result, frames)
    camera, pose, t = scene.camera, result.trajectory.pose, result.trajectory.t
    assert not camera.still
    overview = [ax for ax in scene.figure.axes if ax.get_title(loc="left") == "overview"]
    (x_low, x_high), (y_low, y_high) = overview[0].get_xlim(), overview[0].get_ylim()
    seen, checked = predictions(result), 0
    for i, k in enumerate(frames):
        robots = pose[k, :, :2][np.all(np.isfinite(pose[k, :, :2]), axis=1)]
        for wall in result.scenario.walls:
            a, b = wall.half
            for robot in robots[wall.distance(robots) <= WALL_REACH_M]:
                x = np.clip(wall.local(robot)[0], -a, a)
                c, s = np.cos(wall.angle), np.sin(wall.angle)  # where nearest, both faces
                near = np.array([[x, -b], [x, b]]) @ np.array([[c, s], [-s, c]]) + wall.center
                assert _view_holds(camera, i, near.min(axis=0), near.max(axis=0)), (t[k], wall)
                checked += 1
        for index, disc in enumerate(result.scenario.obstacles):
            centre = np.asarray(disc.center_at(t[k]))
            if (np.hypot(*(robots - centre).T) - disc.radius).min() > DISC_REACH_M:
                continue
            low, high = centre - disc.radius, centre + disc.radius
            assert _view_holds(camera, i, low, high), (t[k], "disc")
            assert x_low <= low[0] and high[0] <= x_high, (t[k], "overview")
            assert y_low <= low[1] and high[1] <= y_high, (t[k], "overview")
            track = None if seen is None else seen.track(index, float(t[k]), disc)
            if track is not None:
                ghost = track[-1]
                assert _view_holds(camera, i, ghost - disc.radius, ghost + disc.radius)
            checked += 1
    assert checked >= len(frames) // 2


@pytest.mark.parametrize("name", ["corridor_file", "obstacle_optimal"])
def test_the_videos_text_is_legible_and_the_scale_bar_covers_nothing(name):
    """The video was 708 × 326 px with 7 pt names at 80 dpi (8 px); the 1 m scale bar in the
    view's corner covered robots' names (R1 at 30.6 s, R3 at 33 s, R12 at 71.4 s)."""
    from matplotlib.text import Text

    from formation.scenarios.plots.scene import LEGIBLE_PX

    result = run(load_scenario(name))
    frames = frame_samples(result.trajectory.t)
    scene = build(result, frames)
    scene.draw(len(frames) // 2)
    canvas = FigureCanvasAgg(scene.figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    texts = [
        text
        for text in scene.figure.findobj(Text)
        if text.get_visible() and text.get_text().strip()
    ]
    assert texts
    for text in texts:
        assert text.get_fontsize() * scene.figure.dpi / 72 >= LEGIBLE_PX - 1e-9, text.get_text()
    view = scene.view.get_window_extent(renderer)
    bars = [
        artist
        for artist in [*scene.view.lines, *scene.figure.lines, *scene.figure.texts]
        if (artist.get_text() if isinstance(artist, Text) else "").endswith(" m")
        or (not isinstance(artist, Text) and artist.axes is None)
    ]
    assert bool(bars) is not scene.camera.still
    for artist in bars:
        assert not artist.get_window_extent(renderer).overlaps(view), artist

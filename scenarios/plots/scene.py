"""The animation's figure: the view the camera frames, with the robots named, their trails,
the graph's edges and the discs' predicted tracks, and, when the camera follows the
formation, an overview of the whole scene with the view's place in it and a scale bar.

``build`` lays the figure out in pixels (the camera's scale is exact) and returns it with the
function that draws frame ``i`` and the artists that function moves."""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon, Rectangle
from numpy.typing import NDArray

from formation.control.model.modes import Mode
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.attention import attention
from formation.scenarios.plots.camera import Camera, extent, follow
from formation.scenarios.plots.drawing import LAW_COLOURS, graph_edges, heading_mark, robot_colours
from formation.scenarios.plots.predicted import predictions

DPI = 80
VIEW_PX = (800.0, 560.0)
"""The largest view, in pixels (width, height)."""
LEGIBLE_PX = 14.0
"""The least text height (its font size) in pixels: legible in a talk's video."""
FONT = LEGIBLE_PX * 72 / DPI
"""Points, at DPI."""
TRAIL_S = 3.0
MAX_NAMED = 20
"""Robots named beside their disc up to this many (beyond, only the leader is)."""
SIDE_IN = 2.3
"""The right-hand column (the scale bar, the law legend, and a squarish scene's overview), in
inches."""
BAR_IN = 0.55
"""The scale bar's room at the top of the right-hand column, in inches."""
WIDE = 2.5
"""A scene wider than this many times its height has its overview below the view."""


@dataclass(frozen=True)
class Scene:
    figure: Figure
    draw: Callable[[int], list[Artist]]
    moving: list[Artist]
    camera: Camera
    view: Axes


def _still_obstacles(result: RunResult) -> PatchCollection:
    scenario = result.scenario
    patches: list[Patch] = [Circle(o.center, o.radius) for o in scenario.obstacles if not o.moving]
    patches += [Polygon(w.corners(), closed=True) for w in scenario.walls]
    return PatchCollection(patches, facecolor="0.6", edgecolor="none", zorder=1)


def _axes(fig: Figure, box: tuple[float, float, float, float], size: tuple[float, float]) -> Axes:
    """Axes at ``box`` = (left, bottom, width, height) inches in a figure of ``size`` inches."""
    w, h = size
    return fig.add_axes((box[0] / w, box[1] / h, box[2] / w, box[3] / h))


@dataclass(frozen=True)
class _Layout:
    """The figure, its view axes, the overview's box (inches; None for a still camera) and
    where the legend's top left corner goes (figure fraction)."""

    figure: Figure
    view: Axes
    overview: tuple[float, float, float, float] | None
    legend_at: tuple[float, float]


def _scale_bar(fig: Figure, px_per_m: float, corner: tuple[float, float]) -> None:
    """A bar of a round length at the view's scale, outside the view (whose robots and names
    it covered) with its left end at ``corner`` (inches from the figure's lower left): the
    scale never changes."""
    room = (SIDE_IN - 0.4) * DPI / px_per_m  # m the column holds
    bar = (
        max(b for b in (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0) if b <= room)
        if (room >= 0.1)
        else room
    )
    w, h = (float(v) for v in fig.get_size_inches())
    x0, y0 = corner[0] / w, corner[1] / h
    x1 = x0 + bar * px_per_m / DPI / w
    fig.add_artist(Line2D([x0, x1], [y0, y0], color="k", lw=2.0, transform=fig.transFigure))
    fig.text((x0 + x1) / 2, y0 + 0.04 / h, f"{bar:g} m", ha="center", va="bottom", fontsize=FONT)


def _layout(result: RunResult, camera: Camera, scene: NDArray[np.float64]) -> _Layout:
    """The view at the camera's exact scale; ticks for a still view, a scale bar for a moving
    one, with the overview below a wide scene's view (of extent ``scene``) or beside a
    squarish one's."""
    view_w, view_h = camera.width * camera.px_per_m / DPI, camera.height * camera.px_per_m / DPI
    size = scene[1] - scene[0] + 8 * result.scenario.robot.radius
    below = not camera.still and size[0] / max(size[1], 1e-9) > WIDE
    left, bottom, top = (0.9, 0.7, 0.5) if camera.still else (0.15, 0.15, 0.5)
    inset_h = float(np.clip(view_w * size[1] / size[0], 0.35, 1.4)) if below else 0.0
    base = bottom + (inset_h + 0.3 if below else 0.0)
    height = max(base + view_h + top, 2.0)
    side = left + view_w + 0.2
    width = side + SIDE_IN
    fig = Figure(figsize=(width, height), dpi=DPI)
    ax = _axes(fig, (left, base, view_w, view_h), (width, height))
    ax.set_aspect("equal", adjustable="box")  # the box is laid out at the exact scale
    ax.set_xlim(*camera.limits(0)[0])
    ax.set_ylim(*camera.limits(0)[1])
    ax.set_title(result.scenario.name, fontsize=FONT * 1.15)
    overview: tuple[float, float, float, float] | None = None
    if camera.still:
        ax.set_xlabel("x [m]", fontsize=FONT)
        ax.set_ylabel("y [m]", fontsize=FONT)
        ax.tick_params(labelsize=FONT)
    else:
        ax.set_xticks([])
        ax.set_yticks([])
        _scale_bar(fig, camera.px_per_m, (side + 0.1, height - top - BAR_IN + 0.15))
        tall = min(SIDE_IN * size[1] / size[0], height - 3.4)
        box = (left, bottom, view_w, inset_h) if below else (side, 0.3, SIDE_IN - 0.1, tall)
        overview = (box[0] / width, box[1] / height, box[2] / width, box[3] / height)
    legend_top = height - top - (0.0 if camera.still else BAR_IN)
    return _Layout(fig, ax, overview, (side / width, legend_top / height))


def build(result: RunResult, frames: NDArray[np.int_]) -> Scene:
    """The figure for the samples ``frames`` of ``result``'s trajectory."""
    scenario, trajectory = result.scenario, result.trajectory
    t, pose, radius = trajectory.t, trajectory.pose, scenario.robot.radius
    keep = attention(result, frames)
    # Where the robots go over the whole run, and what they react to on the way.
    scene = extent(np.vstack([pose[..., :2].reshape(-1, 2), keep.reshape(-1, 2)]))
    camera = follow(pose[frames, :, :2], t[frames], radius, scene, view_px=VIEW_PX, keep=keep)
    layout = _layout(result, camera, scene)
    fig, ax = layout.figure, layout.view
    still = _still_obstacles(result)
    ax.add_collection(still)
    movers = [(i, o) for i, o in enumerate(scenario.obstacles) if o.moving]
    moving_discs = [Circle(o.center, o.radius, color="0.6", zorder=1) for _, o in movers]
    seen = predictions(result)
    predicted = [ax.plot([], [], "--", color="0.35", lw=0.9, zorder=1)[0] for _ in movers]
    ghosts = [
        Circle(o.center, o.radius, fc="none", ec="0.35", ls="--", lw=0.8, zorder=1)
        for _, o in movers
    ]
    for patch in (*moving_discs, *ghosts):
        ax.add_patch(patch)
    colours = robot_colours(len(trajectory.names))
    trails = [ax.plot([], [], color=c, lw=1.2)[0] for c in colours]
    edges = LineCollection([], colors="0.35", linewidths=0.8, linestyles="dashed", zorder=3)
    ax.add_collection(edges)
    discs = [Circle((0, 0), radius, fc=c, ec="k", lw=1.6, zorder=4) for c in colours]
    marks = [Polygon(np.zeros((3, 2)), closed=True, fc="white", lw=0, zorder=5) for _ in colours]
    for robot in (*discs, *marks):
        ax.add_patch(robot)
    named = range(len(colours)) if len(colours) <= MAX_NAMED else range(1)
    names = [
        ax.text(0, 0, trajectory.names[r], fontsize=FONT, ha="center", va="bottom", zorder=6)
        for r in named
    ]
    for text in names:
        text.set_clip_on(True)
    clock = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", fontsize=FONT, zorder=7)
    laws = {Mode(int(m)).label for m in np.unique(trajectory.mode)}
    handles: list[Artist] = [
        Patch(fc="white", ec=LAW_COLOURS[k], lw=2.2, label=k) for k in LAW_COLOURS if k in laws
    ]
    if movers and seen is not None:
        handles.append(Line2D([], [], ls="--", color="0.35", lw=0.9, label="predicted disc"))
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=layout.legend_at,
        title="rim: law",
        fontsize=FONT,
        title_fontsize=FONT,
        frameon=False,
    )
    overview: list[Artist] = []
    if layout.overview is not None:
        overview = _overview(fig.add_axes(layout.overview), result, camera, scene, colours)
    trail_samples = max(1, int(TRAIL_S / max(float(t[1] - t[0]) if len(t) > 1 else 1.0, 1e-9)))
    world: list[Artist] = [
        *([] if camera.still else [still]),
        *moving_discs,
        *predicted,
        *ghosts,
        *trails,
        edges,
        *discs,
        *marks,
        *names,
    ]
    moving: list[Artist] = [*world, clock, *overview[1:]]

    def draw(i: int) -> list[Artist]:
        k = int(frames[i])
        if not camera.still:
            (x_lo, x_hi), (y_lo, y_hi) = camera.limits(i)
            ax.set_xlim(x_lo, x_hi)
            ax.set_ylim(y_lo, y_hi)
        start = max(0, k - trail_samples)
        for r, (trail, disc, mark) in enumerate(zip(trails, discs, marks, strict=True)):
            trail.set_data(pose[start : k + 1, r, 0], pose[start : k + 1, r, 1])
            disc.set_center((float(pose[k, r, 0]), float(pose[k, r, 1])))
            disc.set_edgecolor(LAW_COLOURS[Mode(int(trajectory.mode[k, r])).label])
            mark.set_xy(heading_mark(pose[k, r], radius))
        for r, text in enumerate(names):
            x, y = float(pose[k, r, 0]), float(pose[k, r, 1])
            text.set_visible(bool(np.isfinite(x) and np.isfinite(y)))  # a removed robot's NaN
            text.set_position((x, y + 1.15 * radius) if text.get_visible() else (0.0, 0.0))
        edges.set_segments([pose[k, [a, b], :2] for a, b in graph_edges(result, k)])
        clock.set_text(f"t = {t[k]:5.1f} s")
        centres: list[tuple[float, float]] = []
        for (index, obstacle), patch, line, ghost in zip(
            movers, moving_discs, predicted, ghosts, strict=True
        ):
            x, y = obstacle.center_at(t[k])
            centres.append((float(x), float(y)))
            patch.set_center(centres[-1])
            track = None if seen is None else seen.track(index, float(t[k]), obstacle)
            line.set_visible(track is not None)
            ghost.set_visible(track is not None)
            if track is not None:
                line.set_data(track[:-1, 0], track[:-1, 1])
                ghost.set_center((float(track[-1, 0]), float(track[-1, 1])))
        if overview:
            _move_overview(overview, camera, i, pose[k], centres)
        return moving

    return Scene(fig, draw, moving, camera, ax)


def _overview(
    ax: Axes, result: RunResult, camera: Camera, scene: NDArray[np.float64], colours: list[str]
) -> list[Artist]:
    """The whole scene (of extent ``scene``) small: still obstacles, the leader's path, the
    robots as dots, the moving discs and the view as a rectangle. Returns ``[axes, view, dots,
    *discs]``, all but the axes moved per frame."""
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal", adjustable="box")
    ax.add_collection(_still_obstacles(result))
    path = result.trajectory.pose[:, 0, :2]
    ax.plot(path[:, 0], path[:, 1], color="0.7", lw=0.6)
    pad = 5 * result.scenario.robot.radius  # the view's edges inside, where it meets the scene's
    ax.set_xlim(scene[0][0] - pad, scene[1][0] + pad)
    ax.set_ylim(scene[0][1] - pad, scene[1][1] + pad)
    ax.set_title("overview", fontsize=FONT, loc="left", pad=2)
    view = Rectangle((0, 0), camera.width, camera.height, fc="none", ec="#d62728", lw=1.0)
    ax.add_patch(view)
    dots = ax.scatter(np.zeros(len(colours)), np.zeros(len(colours)), s=4, c=colours, zorder=3)
    movers = [o for o in result.scenario.obstacles if o.moving]
    discs = [Circle(o.center, o.radius, color="0.6", zorder=2) for o in movers]
    for disc in discs:
        ax.add_patch(disc)
    return [ax, view, dots, *discs]


def _move_overview(
    overview: list[Artist],
    camera: Camera,
    i: int,
    pose: NDArray[np.float64],
    centres: list[tuple[float, float]],
) -> None:
    _, view, dots, *discs = overview
    (x_lo, _), (y_lo, _) = camera.limits(i)
    assert isinstance(view, Rectangle)
    view.set_xy((x_lo, y_lo))
    dots.set_offsets(pose[:, :2])  # type: ignore[attr-defined]
    for disc, centre in zip(discs, centres, strict=True):
        assert isinstance(disc, Circle)
        disc.set_center(centre)

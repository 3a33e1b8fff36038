"""The figures of a run in space: the paths with the formation drawn to scale at common instants
(as the paper's Figs. 4 and 6–8), and the graph of each phase. Files are rendered on ``Figure``
objects, headless and without touching pyplot's backend; ``draw_paths`` also draws on a
notebook's own axes. The figures against time are in :mod:`formation.scenarios.plots.timelines`."""

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from formation.control.model.formation import Formation
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import (
    LAW_COLOURS,
    draw_obstacles,
    draw_robot,
    graph_edges,
    robot_colours,
)

SNAPSHOTS = 5
LONG_SCENE = 5.0
"""A scene wider than this many times its height is drawn as panels stacked along x."""
MAX_PANELS = 4
EDGE_STYLE: dict[str, Any] = {"color": "0.35", "lw": 0.8, "ls": (0, (3, 2))}


def snapshot_samples(t: NDArray[np.float64], count: int = SNAPSHOTS) -> NDArray[np.int64]:
    """Common instants for the snapshots: evenly spaced from the first sample to the last."""
    samples: NDArray[np.int64] = np.unique(np.linspace(0, len(t) - 1, count).round().astype(int))
    return samples


def _draw_snapshot(ax: Axes, result: RunResult, k: int, colours: list[str]) -> None:
    trajectory, radius = result.trajectory, result.scenario.robot.radius
    pose = trajectory.pose[k]
    for a, b in graph_edges(result, k):
        ax.plot(*pose[[a, b], :2].T, **EDGE_STYLE, zorder=3)
    for r in range(len(trajectory.names)):
        draw_robot(ax, pose[r], radius, colours[r])
    top = int(np.nanargmax(pose[:, 1]))
    ax.annotate(
        f"{trajectory.t[k]:g} s",
        pose[top, :2],
        textcoords="offset points",
        xytext=(0, 9),
        ha="center",
        fontsize=7,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "0.7", "lw": 0.5},
        zorder=6,
    )


def _draw_switches(ax: Axes, result: RunResult) -> None:
    """A circle where a robot switched law, a diamond where it took a new leader."""
    trajectory = result.trajectory
    for switch in result.summary.switches:
        r = trajectory.names.index(switch.robot)
        k = min(int(np.searchsorted(trajectory.t, switch.t - 1e-9)), len(trajectory.t) - 1)
        marker = "D" if switch.leaders is not None else "o"
        x, y = trajectory.pose[k, r, :2]
        ax.plot(x, y, marker, ms=5, mfc="white", mec="k", mew=0.9, zorder=6)


def draw_paths(ax: Axes, result: RunResult) -> None:
    """Paths, the robots to scale at common instants with the graph's edges between them,
    the law switches and graph changes, and the obstacles, on ``ax``."""
    trajectory = result.trajectory
    draw_obstacles(ax, result.scenario)
    colours = robot_colours(len(trajectory.names))
    for r, name in enumerate(trajectory.names):
        xy = trajectory.pose[:, r, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=colours[r], lw=1.8 if r == 0 else 1.1, label=name)
    for k in snapshot_samples(trajectory.t):
        _draw_snapshot(ax, result, int(k), colours)
    _draw_switches(ax, result)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)


def legend_handles(result: RunResult) -> list[Artist]:
    """The robots' colours, the graph's edges and the switch markers that occur."""
    names = result.trajectory.names
    colours = robot_colours(len(names))
    handles: list[Artist] = [
        Line2D([], [], color=c, lw=1.8 if r == 0 else 1.1, label=n)
        for r, (n, c) in enumerate(zip(names, colours, strict=True))
    ]
    handles.append(Line2D([], [], **EDGE_STYLE, label="leader → follower"))
    kinds = {s.leaders is not None for s in result.summary.switches}
    marker: dict[str, Any] = {"ls": "", "mfc": "white", "mec": "k"}
    if False in kinds:
        handles.append(Line2D([], [], marker="o", **marker, label="law switch"))
    if True in kinds:
        handles.append(Line2D([], [], marker="D", **marker, label="new leader"))
    return handles


def _bounds(result: RunResult) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    xy = result.trajectory.pose[..., :2].reshape(-1, 2)
    pad = 3 * result.scenario.robot.radius
    return np.nanmin(xy, axis=0) - pad, np.nanmax(xy, axis=0) + pad


def panels(result: RunResult) -> list[tuple[float, float]]:
    """The x ranges drawn: one, or for a long thin scene up to MAX_PANELS overlapping ones."""
    low, high = _bounds(result)
    width, height = high - low
    count = int(min(MAX_PANELS, max(1, np.ceil(width / (LONG_SCENE * height)))))
    step, overlap = width / count, 3 * result.scenario.robot.radius
    return [
        (float(low[0] + i * step - overlap * (i > 0)), float(low[0] + (i + 1) * step))
        for i in range(count)
    ]


def paths_figure(result: RunResult, path: Path) -> None:
    low, high = _bounds(result)
    ranges = panels(result)
    panel_width = ranges[0][1] - ranges[0][0]
    axes_height = float(np.clip(8.2 * (high[1] - low[1]) / panel_width, 1.4, 6.5))
    fig = Figure(figsize=(10, 0.8 + len(ranges) * (axes_height + 0.55)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(ranges), 1))
    for ax, (x0, x1) in zip(axes, ranges, strict=True):
        draw_paths(ax, result)
        ax.set_xlim(x0, x1)
        ax.set_ylim(low[1], high[1])
    fig.legend(handles=legend_handles(result), loc="outside right upper", fontsize=8)
    fig.suptitle(f"{result.scenario.name}: paths, and the formation to scale at common instants")
    fig.savefig(path, dpi=130)


MAX_GRAPHS = 12


def _graph_spans(result: RunResult) -> list[tuple[int, int, Formation]]:
    """``(first sample, last sample, formation)`` of each run of phases with one graph."""
    spans: list[tuple[int, int, Formation]] = []
    for phase in result.phases:
        edges = sorted(phase.formation.graph.edges)
        if spans and sorted(spans[-1][2].graph.edges) == edges:
            spans[-1] = (spans[-1][0], phase.stop, spans[-1][2])
        else:
            spans.append((phase.start, phase.stop, phase.formation))
    return spans


def graphs_figure(result: RunResult, path: Path) -> None:
    """The formation graph of each phase: robots where they stand, in the leader's frame,
    halfway through the phase; an arrow from each leader to its follower, labelled by law."""
    spans = _graph_spans(result)[:MAX_GRAPHS]
    trajectory = result.trajectory
    columns = min(len(spans), 4)
    rows = -(-len(spans) // columns)
    fig = Figure(figsize=(3.2 * columns, 3.0 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, columns)).ravel()
    colours = robot_colours(len(trajectory.names))
    placed = []
    for first, last, formation in spans:
        k = (first + last) // 2
        lead = trajectory.pose[k, 0]
        c, s = np.cos(lead[2]), np.sin(lead[2])
        local = (trajectory.pose[k, :, :2] - lead[:2]) @ np.array([[c, -s], [s, c]])
        placed.append({n: local[trajectory.names.index(n)] for n in formation.names})
    every = np.array([q for where in placed for q in where.values()])
    low, high = every.min(axis=0) - 0.6, every.max(axis=0) + 0.6  # one scale for every panel
    for ax, (first, last, formation), where in zip(axes, spans, placed, strict=False):
        for u, v, data in formation.graph.edges(data=True):
            ax.annotate(
                "",
                xy=where[v],
                xytext=where[u],
                arrowprops={"arrowstyle": "->", "color": LAW_COLOURS[data["law"]], "lw": 1.4},
            )
        for n, q in where.items():
            r = trajectory.names.index(n)
            ax.plot(*q, "o", color=colours[r], ms=9, zorder=3)
            ax.annotate(n, q, textcoords="offset points", xytext=(0, 7), ha="center", fontsize=7)
        ax.set_title(f"{trajectory.t[first]:g}–{trajectory.t[last]:g} s", fontsize=9)
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("forward [m]", fontsize=8)
        ax.set_ylabel("left [m]", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[len(spans) :]:
        ax.set_visible(False)
    handles = [
        Line2D([], [], color=LAW_COLOURS[k], lw=1.4, marker=">", label=f"leader → follower, {k}")
        for k in ("l-psi", "l-l")
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8)
    fig.suptitle(f"{result.scenario.name}: the formation graph of each phase (leader's frame)")
    fig.savefig(path, dpi=130)


def write_figures(result: RunResult, folder: Path) -> None:
    """Every figure of a run, as PNG files in ``folder`` (``graphs.png`` for a run whose
    graph changes)."""
    from formation.scenarios.plots.timelines import laws_figure, motion_figure, shape_figure

    paths_figure(result, folder / "paths.png")
    motion_figure(result, folder / "motion.png")
    shape_figure(result, folder / "shape.png")
    laws_figure(result, folder / "laws.png")
    if len(_graph_spans(result)) > 1:
        graphs_figure(result, folder / "graphs.png")

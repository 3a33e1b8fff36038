"""The figures of a run in space: the paths with the formation drawn to scale at common instants
(as the paper's Figs. 4 and 6–8), and the graph of each phase. Files are rendered on ``Figure``
objects, headless and without touching pyplot's backend; ``draw_paths`` also draws on a
notebook's own axes. The figures against time are in :mod:`formation.scenarios.plots.timelines`."""

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator, MultipleLocator
from numpy.typing import NDArray

from formation.control.model.formation import Formation
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import (
    LAW_COLOURS,
    LITERAL_TEXT,
    draw_obstacles,
    draw_robot,
    graph_edges,
    robot_colours,
    side_legend,
    title,
)
from formation.scenarios.plots.framing import (
    bounds,
    clear_snapshots,
    disc_marks,
    panel_snapshots,
    panels,
    snapshot_samples,
    switch_places,
)
from formation.scenarios.report.summary import Switch

EDGE_STYLE: dict[str, Any] = {"color": "0.35", "lw": 0.8, "ls": (0, (3, 2))}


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
        fontsize=8,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "0.7", "lw": 0.5},
        zorder=7,  # above the switch marks, which may fall under it
    )


def _law_switches(result: RunResult) -> list[Switch]:
    return [s for s in result.summary.switches if s.leaders is None]


MAX_LISTED = 12
"""Law switches listed in the legend, by number, at most."""


LABEL_SIDES = ((3.5, 3.5), (3.5, -9.0), (-8.0, 3.5), (-8.0, -9.0))
"""Where a switch's number goes from its marker (points): the side away from its neighbours."""
LABEL_M = 0.15
"""About how far (m) a number's centre lies from its marker, at paths.png's scales."""


def _label_place(result: RunResult, k: int) -> NDArray[np.float64]:
    """About where snapshot ``k``'s time label stands (m): above its topmost robot."""
    pose = result.trajectory.pose[k]
    top = int(np.nanargmax(pose[:, 1]))
    return np.asarray(pose[top, :2] + np.array([0.0, 2 * LABEL_M]), dtype=float)


def _draw_switches(ax: Axes, result: RunResult, labels: Sequence[NDArray[np.float64]]) -> None:
    """A circle where a robot switched law, numbered as the legend lists it (who, to what,
    when), the number on the side away from the other markers, numbers and the snapshots'
    time ``labels`` (where they stand, m); a diamond where it took a new leader."""
    numbers = {id(s): i + 1 for i, s in enumerate(_law_switches(result)[:MAX_LISTED])}
    places = switch_places(result)
    taken: list[NDArray[np.float64]] = list(labels)
    for switch, place in zip(result.summary.switches, places, strict=True):
        marker = "D" if switch.leaders is not None else "o"
        x, y = (float(v) for v in place)
        ax.plot(x, y, marker, ms=5, mfc="white", mec="k", mew=0.9, zorder=6)
        if id(switch) not in numbers:
            continue
        others = np.array([q for q in places if np.hypot(*(q - place)) > 1e-9] + taken)
        centres = place + LABEL_M * np.sign(np.asarray(LABEL_SIDES))  # (4, 2)
        if len(others):
            gaps = np.hypot(*(centres[:, None, :] - others[None]).transpose(2, 0, 1))
            side = LABEL_SIDES[int(np.argmax(gaps.min(axis=1)))]
        else:
            side = LABEL_SIDES[0]
        taken.append(place + LABEL_M * np.sign(np.asarray(side)))
        ax.annotate(
            str(numbers[id(switch)]),
            (x, y),
            textcoords="offset points",
            xytext=side,
            fontsize=8,
            fontweight="bold",
            zorder=7,
        )


def draw_paths(
    ax: Axes,
    result: RunResult,
    snapshots: Sequence[int] | None = None,
    *,
    x_range: tuple[float, float] | None = None,
) -> None:
    """Paths, the robots to scale at common instants (``snapshots``, samples; by default
    :func:`clear_snapshots`) with the graph's edges between them, the law switches and graph
    changes, and the obstacles near the paths (with ``x_range``, the discs wholly in it), on
    ``ax``."""
    trajectory = result.trajectory
    draw_obstacles(ax, result.scenario, marks=disc_marks(result), x_range=x_range)
    colours = robot_colours(len(trajectory.names))
    for r, name in enumerate(trajectory.names):
        xy = trajectory.pose[:, r, :2]
        ax.plot(xy[:, 0], xy[:, 1], color=colours[r], lw=1.8 if r == 0 else 1.1, label=name)
    shown = [int(k) for k in (clear_snapshots(result) if snapshots is None else snapshots)]
    for k in shown:
        _draw_snapshot(ax, result, k, colours)
    _draw_switches(ax, result, [_label_place(result, k) for k in shown])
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
        handles.append(Line2D([], [], marker="o", **marker, label="law switch, numbered:"))
        listed = _law_switches(result)
        for i, switch in enumerate(listed[:MAX_LISTED]):
            what = f"{i + 1}: {switch.robot} → {switch.to} at {switch.t:.2f} s"
            handles.append(Line2D([], [], ls="", label=what))
        if len(listed) > MAX_LISTED:
            more = f"and {len(listed) - MAX_LISTED} more (summary.json)"
            handles.append(Line2D([], [], ls="", label=more))
    if True in kinds:
        handles.append(Line2D([], [], marker="D", **marker, label="new leader"))
    return handles


def paths_figure(result: RunResult, path: Path) -> None:
    """``paths.png``: the title over the axes and the legend beside them (not at the figure's
    edges, where the axes' fixed aspect left them far away), cropped to what is drawn."""
    low, high = bounds(result)
    ranges = panels(result)
    panel_width = max(x1 - x0 for x0, x1 in ranges)
    axes_height = float(np.clip(8.2 * (high[1] - low[1]) / panel_width, 1.4, 6.5))
    # Room over the top for the snapshots' time labels (22 pt), at about the axes' scale.
    m_per_in = max(float(high[1] - low[1]) / axes_height, panel_width / 8.2)
    high = high + np.array([0.0, 22 / 72 * m_per_in])
    fig = Figure(figsize=(10, 0.8 + len(ranges) * (axes_height + 0.55)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(ranges), 1))
    x_ticks = MaxNLocator(8).tick_values(ranges[0][0], ranges[0][1])
    y_ticks = MaxNLocator(5).tick_values(low[1], high[1])
    x_step, y_step = float(x_ticks[1] - x_ticks[0]), float(y_ticks[1] - y_ticks[0])
    for ax, (x0, x1), chosen in zip(axes, ranges, panel_snapshots(result, ranges), strict=True):
        draw_paths(ax, result, chosen, x_range=(x0, x1) if len(ranges) > 1 else None)
        ax.set_xlim(x0, x1)
        ax.set_ylim(low[1], high[1])
        ax.xaxis.set_major_locator(MultipleLocator(x_step))  # one spacing for all panels
        ax.yaxis.set_major_locator(MultipleLocator(y_step))
    side_legend(axes[0], legend_handles(result))
    axes[0].set_title(
        f"{result.scenario.name}: paths, and the formation to scale at common instants",
        loc="left",
        fontsize=11,
        pad=14,  # above the snapshots' time labels
    )
    fig.savefig(path, dpi=130, bbox_inches="tight", pad_inches=0.1)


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


def _robot_above(q: NDArray[np.float64], others: Sequence[NDArray[np.float64]]) -> bool:
    """Whether another robot stands just above ``q`` (m, leader's frame), where its name would
    go: it then goes below."""
    return any(abs(p[0] - q[0]) < 0.35 and 0.0 < p[1] - q[1] < 0.7 for p in others)


def graphs_figure(result: RunResult, path: Path) -> None:
    """The formation graph of each phase: robots where they stand, in the leader's frame,
    halfway through the phase; an arrow from each leader to its follower, labelled by law."""
    spans = _graph_spans(result)[:MAX_GRAPHS]
    trajectory = result.trajectory
    columns = min(len(spans), 4)
    rows = -(-len(spans) // columns)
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
    # Rows as tall as the panels' fixed aspect needs: taller rows left bands of white.
    aspect = float((high[1] - low[1]) / (high[0] - low[0]))
    row_in = float(np.clip(2.5 * aspect + 0.9, 1.6, 3.4))
    fig = Figure(figsize=(3.2 * columns, 0.9 + row_in * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, columns)).ravel()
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
            above = not _robot_above(q, [p for m, p in where.items() if m != n])
            ax.annotate(
                n,
                q,
                textcoords="offset points",
                xytext=(0, 6 if above else -6),
                ha="center",
                va="bottom" if above else "top",
                fontsize=8,
            )
        ax.set_title(f"{trajectory.t[first]:g}–{trajectory.t[last]:g} s", fontsize=9)
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=8)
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
    title(fig, f"{result.scenario.name}: the formation graph of each phase (leader's frame)")
    fig.savefig(path, dpi=130)


@matplotlib.rc_context(LITERAL_TEXT)
def write_figures(result: RunResult, folder: Path) -> None:
    """Every figure of a run, as PNG files in ``folder`` (``graphs.png`` for a run whose
    graph changes)."""
    from formation.scenarios.plots import crowd
    from formation.scenarios.plots.timelines import laws_figure, motion_figure, shape_figure

    if len(result.trajectory.names) > crowd.CROWD:  # distributions, not a line per robot
        crowd.crowd_paths_figure(
            result, folder / "paths.png", snapshot_samples(result.trajectory.t)
        )
        crowd.crowd_motion_figure(result, folder / "motion.png")
        crowd.crowd_shape_figure(result, folder / "shape.png")
        crowd.crowd_laws_figure(result, folder / "laws.png")
    else:
        paths_figure(result, folder / "paths.png")
        motion_figure(result, folder / "motion.png")
        shape_figure(result, folder / "shape.png")
        laws_figure(result, folder / "laws.png")
    if len(_graph_spans(result)) > 1:
        graphs_figure(result, folder / "graphs.png")

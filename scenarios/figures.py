"""Figures of a run: the paths with robot snapshots (as the paper's Figs. 4 and 6–8) and the
shape errors and headings against time. Files are rendered on ``Figure`` objects, headless and
without touching pyplot's backend; ``draw_paths`` also draws on a notebook's own axes."""

from pathlib import Path

import matplotlib
import numpy as np
from formation.control.formation import Formation
from formation.control.modes import Mode
from formation.scenarios.pipeline import RunResult
from formation.scenarios.scenario import Scenario
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from numpy.typing import NDArray

SNAPSHOTS = 6
LEADER_COLOUR = "#111111"


def body_outline(pose: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """An arrow-shaped outline of a robot at ``pose``, pointing along its heading."""
    outline = radius * np.array([[1.4, 0.0], [-0.9, 0.85], [-0.5, 0.0], [-0.9, -0.85]])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    body: NDArray[np.float64] = outline @ np.array([[c, s], [-s, c]]) + pose[:2]
    return body


def robot_colours(robots: int) -> list[str]:
    cycle = matplotlib.colormaps["tab10"]
    return [LEADER_COLOUR] + [matplotlib.colors.to_hex(cycle(i % 10)) for i in range(robots - 1)]


def draw_obstacles(ax: Axes, scenario: Scenario) -> None:
    """The scenario's discs and walls, filled, on ``ax``."""
    for obstacle in scenario.obstacles:
        ax.add_patch(Circle(obstacle.center, obstacle.radius, color="0.55", zorder=1))
    for wall in scenario.walls:
        ax.add_patch(Polygon(wall.corners(), closed=True, color="0.45", zorder=1))


def draw_paths(ax: Axes, result: RunResult) -> None:
    """Paths, snapshots at regular times and obstacles on ``ax``."""
    scenario, trajectory = result.scenario, result.trajectory
    radius = scenario.robot.radius
    draw_obstacles(ax, scenario)
    colours = robot_colours(len(trajectory.names))
    samples = np.linspace(0, len(trajectory.t) - 1, SNAPSHOTS).round().astype(int)
    for r, name in enumerate(trajectory.names):
        xy = trajectory.pose[:, r, :2]
        width = 2.0 if r == 0 else 1.2
        ax.plot(xy[:, 0], xy[:, 1], color=colours[r], lw=width, label=name, zorder=2)
        for k in samples:
            pose = trajectory.pose[k, r]
            ax.add_patch(
                Polygon(
                    body_outline(pose, radius), closed=True, fc=colours[r], ec="k", lw=0.6, zorder=3
                )
            )
            ax.add_patch(Circle(pose[:2], radius, fill=False, ec=colours[r], lw=0.4, zorder=3))
    for k in samples:
        ax.annotate(
            f"{trajectory.t[k]:.1f} s",
            (trajectory.pose[k, 0, 0], trajectory.pose[k, 0, 1]),
            textcoords="offset points",
            xytext=(0, 10),
            ha="center",
            fontsize=7,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)


def paths_figure(result: RunResult, path: Path) -> None:
    xy = result.trajectory.pose[..., :2].reshape(-1, 2)
    span = np.nanmax(xy, axis=0) - np.nanmin(xy, axis=0) + 1.0
    height = float(np.clip(9.0 * span[1] / span[0] + 1.5, 3.5, 8.0))
    fig = Figure(figsize=(9, height), layout="constrained")
    ax = fig.subplots()
    draw_paths(ax, result)
    ax.set_title(f"{result.scenario.name}: paths and snapshots (leader in black)")
    fig.savefig(path, dpi=130)


def shape_figure(result: RunResult, path: Path) -> None:
    """Shape errors of every follower and every robot's heading against time."""
    trajectory, error = result.trajectory, result.shape_error
    fig = Figure(figsize=(8, 8), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    colours = robot_colours(len(trajectory.names))
    for j, follower in enumerate(result.scenario.formation.followers):
        kind = follower.law.kind
        labels = ("l", "ψ") if kind == "l-psi" else ("l1", "l2")
        for axis, column, label in zip(axes[:2], (0, 1), labels, strict=True):
            axis.plot(
                trajectory.t,
                error[:, j, column],
                color=colours[j + 1],
                label=f"{follower.name} ({kind}) {label}",
            )
    headings = np.unwrap(trajectory.pose[:, :, 2], axis=0)
    for r, name in enumerate(trajectory.names):
        axes[2].plot(trajectory.t, headings[:, r], color=colours[r], label=name)
    axes[0].set_ylabel("first shape error [m]")
    axes[1].set_ylabel("second shape error [m or rad]")
    axes[2].set_ylabel("heading θ [rad]")
    axes[2].set_xlabel("t [s]")
    for axis in axes:
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=7, ncol=2)
    fig.suptitle(f"{result.scenario.name}: shape errors and headings")
    fig.savefig(path, dpi=130)


LAW_COLOURS = {
    "leader": "#111111",
    "l-psi": "#4c72b0",
    "l-l": "#55a868",
    "l-obstacle": "#dd8452",
    "hold": "#c44e52",
    "removed": "#bbbbbb",
}


def draw_laws(ax: Axes, result: RunResult) -> None:
    """A timeline of each robot's active law on ``ax``, with a tick where it changes law or
    leader (a transition or a re-attachment)."""
    trajectory = result.trajectory
    t = trajectory.t
    for r in range(len(trajectory.names)):
        mode = trajectory.mode[:, r]
        starts = np.flatnonzero(np.r_[True, mode[1:] != mode[:-1]])
        ends = np.r_[starts[1:], len(t) - 1]
        for a, b in zip(starts, ends, strict=True):
            law = Mode(mode[a]).label
            ax.broken_barh([(t[a], t[b] - t[a])], (r - 0.35, 0.7), color=LAW_COLOURS[law])
    for switch in result.summary.switches:
        if switch.leaders is not None:
            r = trajectory.names.index(switch.robot)
            ax.plot([switch.t, switch.t], [r - 0.45, r + 0.45], color="k", lw=2.0)
    ax.set_yticks(range(len(trajectory.names)), trajectory.names)
    ax.invert_yaxis()
    ax.set_xlabel("t [s]")
    ax.set_xlim(t[0], t[-1])
    handles: list[Artist] = [Patch(color=c, label=law) for law, c in LAW_COLOURS.items()]
    handles.append(Line2D([], [], color="k", lw=2.0, label="law changed"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=7)


def laws_figure(result: RunResult, path: Path) -> None:
    fig = Figure(figsize=(8, 1.2 + 0.45 * len(result.trajectory.names)), layout="constrained")
    ax = fig.subplots()
    draw_laws(ax, result)
    ax.set_title(f"{result.scenario.name}: active law of each robot")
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
    for ax, (first, last, formation) in zip(axes, spans, strict=False):
        k = (first + last) // 2
        lead = trajectory.pose[k, 0]
        c, s = np.cos(lead[2]), np.sin(lead[2])
        local = (trajectory.pose[k, :, :2] - lead[:2]) @ np.array([[c, -s], [s, c]])
        where = {n: local[trajectory.names.index(n)] for n in formation.names}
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
        ax.set_title(f"{trajectory.t[first]:.1f}–{trajectory.t[last]:.1f} s", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.margins(0.25)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[len(spans) :]:
        ax.set_visible(False)
    handles = [Patch(color=LAW_COLOURS[k], label=k) for k in ("l-psi", "l-l")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8)
    fig.suptitle(f"{result.scenario.name}: the formation graph of each phase (leader's frame)")
    fig.savefig(path, dpi=130)


def write_figures(result: RunResult, folder: Path) -> None:
    """Every figure of a run, as PNG files in ``folder`` (``graphs.png`` for a run whose
    graph changes)."""
    paths_figure(result, folder / "paths.png")
    shape_figure(result, folder / "shape.png")
    laws_figure(result, folder / "laws.png")
    if len(_graph_spans(result)) > 1:
        graphs_figure(result, folder / "graphs.png")

"""What every figure and the animation draw alike: robot colours, law colours, a robot as its
collision disc with a heading mark, the formation's graph edges, and the obstacles."""

from collections.abc import Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from formation.control.model.formation import Formation
from formation.control.model.modes import Mode
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.spec.scenario import Scenario

LITERAL_TEXT: dict[Any, Any] = {"text.parse_math": False}
"""Names are text, not mathtext: a robot named ``a$b$c`` is drawn as it is written."""
LEADER_COLOUR = "#111111"
LAW_COLOURS = {
    Mode.LEADER.label: "#111111",
    Mode.L_PSI.label: "#17becf",
    Mode.L_L.label: "#d4b000",
    Mode.L_OBSTACLE.label: "#8c564b",
    Mode.HOLD.label: "#e377c2",
    Mode.REMOVED.label: "#bbbbbb",
    Mode.TRAIL.label: "#5254a3",
}
"""Colours of the laws: black, then hues the first five followers' colours (tab10's blue,
orange, green, red and purple) do not use."""


def robot_colours(robots: int) -> list[str]:
    """The lead robot black, the followers tab10's colours; beyond ten followers tab20's, its
    strong hues first, so that no two of up to twenty followers share a colour."""
    if robots - 1 <= 10:
        cycle = matplotlib.colormaps["tab10"]
        return [LEADER_COLOUR] + [matplotlib.colors.to_hex(cycle(i)) for i in range(robots - 1)]
    pairs = matplotlib.colormaps["tab20"]
    order = [2 * i for i in range(10)] + [2 * i + 1 for i in range(10)]
    return [LEADER_COLOUR] + [
        matplotlib.colors.to_hex(pairs(order[i % 20])) for i in range(robots - 1)
    ]


def heading_mark(pose: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """A narrow arrowhead inside the robot's disc, pointing along its heading ``(4, 2)``
    (a wide triangle seemed to point backwards at diagonal headings)."""
    local = radius * np.array([[0.9, 0.0], [-0.55, 0.32], [-0.3, 0.0], [-0.55, -0.32]])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    mark: NDArray[np.float64] = local @ np.array([[c, s], [-s, c]]) + pose[:2]
    return mark


def draw_robot(
    ax: Axes, pose: NDArray[np.float64], radius: float, colour: str, *, alpha: float = 1.0
) -> None:
    """The robot's collision disc and its heading, to scale."""
    centre = (float(pose[0]), float(pose[1]))
    ax.add_patch(Circle(centre, radius, fc=colour, ec="k", lw=0.5, alpha=alpha, zorder=4))
    ax.add_patch(Polygon(heading_mark(pose, radius), closed=True, fc="white", lw=0, zorder=5))


def formation_at(result: RunResult, k: int) -> Formation:
    """The formation graph in force at sample ``k`` (a phase's, in a phased run)."""
    for phase in result.phases:
        if phase.start <= k <= phase.stop:
            return phase.formation
    return result.scenario.formation


def graph_edges(result: RunResult, k: int) -> list[tuple[int, int]]:
    """``(leader, follower)`` robot indices of the graph at sample ``k``."""
    names = result.trajectory.names
    formation = formation_at(result, k)
    return [
        (names.index(leader), names.index(f.name))
        for f in formation.followers
        for leader in f.law.leaders
        if leader in names
    ]


MOVING_MARKS_S = 5.0
"""A moving disc is drawn where it is every this many seconds."""


def draw_obstacles(
    ax: Axes,
    scenario: Scenario,
    *,
    marks: Sequence[NDArray[np.float64]] | None = None,
    x_range: tuple[float, float] | None = None,
) -> None:
    """The scenario's discs and walls, filled, on ``ax``. A moving disc: its track dotted, and
    its outline at the ``marks`` (s; by default every MOVING_MARKS_S seconds) labelled with the
    time, filled where it ends. ``marks[i]`` for obstacle ``i``: a still disc is drawn where it
    is non-empty. With ``x_range``, only the discs wholly inside it are drawn (a disc cut by the
    axes: in the panel that holds it)."""
    every = np.union1d(
        np.arange(0.0, scenario.duration + 1e-9, MOVING_MARKS_S), [scenario.duration]
    )
    for i, obstacle in enumerate(scenario.obstacles):
        times = (every if obstacle.moving else np.zeros(1)) if marks is None else marks[i]

        def inside(centre: NDArray[np.float64], radius: float = obstacle.radius) -> bool:
            if x_range is None:
                return True
            return bool(x_range[0] <= centre[0] - radius and centre[0] + radius <= x_range[1])

        if not obstacle.moving:
            if len(times) and inside(np.asarray(obstacle.center)):
                ax.add_patch(Circle(obstacle.center, obstacle.radius, color="0.6", zorder=1))
            continue
        corners = [w[0] for w in obstacle.path if 0.0 < w[0] < scenario.duration]
        along = np.union1d(np.linspace(0.0, scenario.duration, 200), corners)
        track = obstacle.center_at(along)  # a path's corners drawn where they are
        ax.plot(track[:, 0], track[:, 1], ":", color="0.5", lw=1.0, zorder=1)
        if len(times):
            first = float(times[0])
            tail, head = obstacle.center_at(first + np.array([0.3, 0.7]) * MOVING_MARKS_S)
            ax.annotate(  # which way it goes, after its first mark
                "",
                xy=(float(head[0]), float(head[1])),
                xytext=(float(tail[0]), float(tail[1])),
                arrowprops={"arrowstyle": "->", "color": "0.4", "lw": 1.0},
                zorder=1,
            )
        for when, centre in zip(times, obstacle.center_at(np.asarray(times)), strict=True):
            if not inside(centre):
                continue
            where = (float(centre[0]), float(centre[1]))
            end = when >= scenario.duration - 1e-9
            fill = "0.6" if end else "none"
            ax.add_patch(Circle(where, obstacle.radius, fc=fill, ec="0.5", lw=0.8, zorder=1))
            ax.annotate(f"{when:g} s", where, fontsize=8, color="0.4", ha="center", va="center")
    for wall in scenario.walls:
        ax.add_patch(Polygon(wall.corners(), closed=True, color="0.45", zorder=1))


def side_legend(ax: Axes, handles: Sequence[Artist]) -> None:
    """The legend just right of ``ax``'s top (at the figure's edge, it stood far from axes of
    fixed aspect)."""
    ax.legend(
        handles=list(handles),
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0.0,
        fontsize=8,
    )


def title(fig: Figure, text: str) -> None:
    """The figure's title, from its left edge: centred, a long one ran under the legend at the
    top right."""
    fig.suptitle(text, x=0.01, ha="left", fontsize=11)

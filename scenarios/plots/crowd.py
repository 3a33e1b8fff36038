"""The figures of a formation of more than CROWD robots, where a line and a legend entry per
robot say nothing: distributions over the followers against time (the median, the 10–90 %
band and the extremes), the formation's envelope at common instants, and the WORST followers
(largest distance error) highlighted and named."""

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
from numpy.typing import NDArray

from formation.control.model.modes import Mode
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import (
    LAW_COLOURS,
    LEADER_COLOUR,
    draw_obstacles,
    side_legend,
    title,
)
from formation.scenarios.plots.interventions import STAR, changed, largest_label

CROWD = 20
"""More robots than this are drawn as a crowd."""
WORST = 5
WORST_COLOURS = ("#d62728", "#ff7f0e", "#9467bd", "#2ca02c", "#1f77b4")
BAND = "#4c72b0"
TINY = 1e-6
"""Errors below this are drawn on a linear scale, above it on a logarithmic one."""


def worst_followers(result: RunResult, count: int = WORST) -> list[int]:
    """The ``count`` followers (indices into the followers) of largest distance error over the
    run, the worst first."""
    error = np.abs(result.shape_error[..., 0])
    peak = np.where(np.isfinite(error), error, -np.inf).max(axis=0)
    order = np.argsort(-peak, kind="stable")
    return [int(j) for j in order[:count]]


def _bands(ax: Axes, t: NDArray[np.float64], values: NDArray[np.float64]) -> list[Patch | Line2D]:
    """The distribution of ``values`` ``(T, n)`` over its columns against ``t``."""
    with np.errstate(all="ignore"):
        if np.isfinite(values).any(axis=1).all():
            low, p10, median, p90, high = np.nanpercentile(values, [0, 10, 50, 90, 100], axis=1)
        else:
            low = p10 = median = p90 = high = np.full(len(t), np.nan)
    ax.fill_between(t, low, high, color=BAND, alpha=0.15, lw=0)
    ax.fill_between(t, p10, p90, color=BAND, alpha=0.35, lw=0)
    ax.plot(t, median, color=BAND, lw=1.2)
    return [
        Patch(color=BAND, alpha=0.15, label="all followers (min–max)"),
        Patch(color=BAND, alpha=0.45, label="10–90 % of followers"),
        Line2D([], [], color=BAND, lw=1.2, label="median follower"),
    ]


def _named(result: RunResult, worst: list[int]) -> list[Line2D]:
    names = result.trajectory.names
    return [
        Line2D([], [], color=c, lw=1.0, label=f"{names[j + 1]} (worst {i + 1})")
        for i, (j, c) in enumerate(zip(worst, WORST_COLOURS, strict=False))
    ]


def crowd_shape_figure(result: RunResult, path: Path) -> None:
    """|distance error| and |bearing error| over the followers against time, the worst
    followers' own curves."""
    t, error = result.trajectory.t, np.abs(result.shape_error)
    fig = Figure(figsize=(10, 6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    worst = worst_followers(result)
    handles: list[Patch | Line2D] = []
    for ax, column, label in zip(
        axes, (0, 1), ("|distance error| [m]", "|ψ or l₂ error| [rad or m]"), strict=True
    ):
        handles = _bands(ax, t, error[..., column])
        for j, colour in zip(worst, WORST_COLOURS, strict=False):
            ax.plot(t, error[:, j, column], color=colour, lw=1.0)
        ax.set_yscale("symlog", linthresh=TINY)  # convergence shows, round-off does not
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    side_legend(axes[0], [*handles, *_named(result, worst)])
    title(
        fig,
        f"{result.scenario.name}: shape errors of {error.shape[1]} followers "
        "(ψ in rad for l–ψ, l₂ in m for l–l)",
    )
    fig.savefig(path, dpi=130)


def crowd_motion_figure(result: RunResult, path: Path) -> None:
    """The followers' v and ω as distributions, the leader's and the worst followers' own."""
    trajectory = result.trajectory
    t, control = trajectory.t, trajectory.control
    fig = Figure(figsize=(10, 6), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    worst = worst_followers(result)
    formation = result.scenario.formation
    limits = False
    handles: list[Patch | Line2D] = []
    for ax, k, label in zip(axes, (0, 1), ("v [m/s]", "ω [rad/s]"), strict=True):
        handles = _bands(ax, t, control[:, 1:, k])
        ax.plot(t, control[:, 0, k], color=LEADER_COLOUR, lw=1.6)
        for j, colour in zip(worst, WORST_COLOURS, strict=False):
            ax.plot(t, control[:, j + 1, k], color=colour, lw=1.0)
        limit = formation.v_max if k == 0 else formation.w_max
        if limit is not None:
            low = formation.v_min if k == 0 and formation.v_min is not None else -limit
            for line in (low, limit):
                ax.axhline(line, color="k", lw=0.9, ls="--")
            limits = True
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    leader = Line2D([], [], color=LEADER_COLOUR, lw=1.6, label=f"{trajectory.names[0]} (leader)")
    if limits:
        handles.append(Line2D([], [], color="k", lw=0.9, ls="--", label="limits"))
    side_legend(axes[0], [leader, *handles, *_named(result, worst)])
    title(fig, f"{result.scenario.name}: commanded velocities of {control.shape[1]} robots")
    fig.savefig(path, dpi=130)


def crowd_laws_figure(result: RunResult, path: Path) -> None:
    """How many followers run each law, against time, and how many filters changed their
    commands (the largest change starred)."""
    trajectory = result.trajectory
    t, modes = trajectory.t, trajectory.mode[:, 1:]
    fig = Figure(figsize=(10, 3.5), layout="constrained")
    ax = fig.subplots()
    labels = [m for m in Mode if (modes == m).any()]
    counts = [np.count_nonzero(modes == m, axis=1) for m in labels]
    ax.stackplot(
        t, counts, colors=[LAW_COLOURS[m.label] for m in labels], labels=[m.label for m in labels]
    )
    found = changed(result)
    if found is not None:  # how many followers' filters changed their commands
        acting = found.mask[:, 1:].sum(axis=1)
        ax.plot(t, acting, color="k", lw=1.2, label="safety filter changed the command")
        ax.plot([t[found.sample]], [acting[found.sample]], ls="", **STAR)
        ax.plot([], [], ls="", **STAR, label=largest_label(found.largest))
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(0, modes.shape[1])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("followers [count]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_title(f"{result.scenario.name}: the laws {modes.shape[1]} followers run")
    fig.savefig(path, dpi=130)


def _turn(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> float:
    """The z of (b − a) × (c − a): positive for a left turn."""
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _hull(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """The convex hull of ``points`` ``(n, 2)``, counter-clockwise (Andrew's monotone chain)."""
    unique = np.unique(points[np.all(np.isfinite(points), axis=1)], axis=0)
    if len(unique) < 3:
        return unique

    def half(rows: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        chain: list[NDArray[np.float64]] = []
        for p in rows:
            while len(chain) >= 2 and _turn(chain[-2], chain[-1], p) <= 0:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(unique), half(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def crowd_paths_figure(result: RunResult, path: Path, snapshots: NDArray[np.int64]) -> None:
    """The followers' paths faint, the leader's and the worst followers' drawn and named, and
    at the ``snapshots`` the robots to scale inside the formation's envelope."""
    trajectory, radius = result.trajectory, result.scenario.robot.radius
    xy = trajectory.pose[..., :2]
    flat = xy.reshape(-1, 2)
    span = np.nanmax(flat, axis=0) - np.nanmin(flat, axis=0) + 6 * radius
    fig = Figure(
        figsize=(10, 1.0 + float(np.clip(7.0 * span[1] / span[0], 2.0, 7.0))),
        layout="constrained",
    )
    ax = fig.subplots()
    draw_obstacles(ax, result.scenario)
    ax.add_collection(
        LineCollection(list(np.swapaxes(xy[:, 1:], 0, 1)), colors="0.55", linewidths=0.4, alpha=0.4)
    )
    ax.plot(xy[:, 0, 0], xy[:, 0, 1], color=LEADER_COLOUR, lw=1.8)
    worst = worst_followers(result)
    for j, colour in zip(worst, WORST_COLOURS, strict=False):
        ax.plot(xy[:, j + 1, 0], xy[:, j + 1, 1], color=colour, lw=1.1)
    for k in snapshots:
        hull = _hull(xy[k])
        if len(hull) >= 3:
            ax.add_patch(Polygon(hull, closed=True, fc=BAND, alpha=0.12, ec=BAND, lw=0.8))
        robots = xy[k][np.all(np.isfinite(xy[k]), axis=1)]
        ax.add_collection(
            EllipseCollection(
                2 * radius,
                2 * radius,
                0.0,
                units="xy",
                offsets=robots,
                offset_transform=ax.transData,
                facecolors="0.3",
                edgecolors="none",
            )
        )
        ax.annotate(
            f"{trajectory.t[k]:g} s",
            (float(robots[:, 0].mean()), float(robots[:, 1].max())),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
            fontsize=8,
        )
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    leader = Line2D([], [], color=LEADER_COLOUR, lw=1.8, label=f"{trajectory.names[0]} (leader)")
    handles = [
        leader,
        Line2D([], [], color="0.55", lw=0.6, label=f"{xy.shape[1] - 1} followers"),
        Patch(fc=BAND, alpha=0.25, ec=BAND, label="formation's envelope"),
        *_named(result, worst),
    ]
    side_legend(ax, handles)
    ax.set_title(  # over the axes, the file cropped: no room left by the axes' fixed aspect
        f"{result.scenario.name}: paths, and the formation at common instants",
        loc="left",
        fontsize=11,
        pad=10,
    )
    fig.savefig(path, dpi=130, bbox_inches="tight", pad_inches=0.1)

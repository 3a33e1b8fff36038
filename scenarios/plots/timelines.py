"""The figures of a run against time: the robots' commands (``motion.png``), the followers'
shape errors and headings (``shape.png``) and each robot's law (``laws.png``)."""

from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray

from formation.control.model.formation import LLaw
from formation.control.model.modes import Mode
from formation.control.model.unicycle import wrap_angle_np
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import (
    LAW_COLOURS,
    formation_at,
    robot_colours,
    side_legend,
    title,
)
from formation.scenarios.plots.interventions import (
    BRAKING,
    BRAKING_COLOUR,
    FILTER_COLOUR,
    LAW_BAR,
    Changed,
    changed,
    draw_on_laws,
    draw_on_motion,
    spans,
)
from formation.scenarios.report.findings import REVERSING

SWITCHED_COLOUR = LAW_COLOURS[Mode.L_OBSTACLE.label]
SATURATED_COLOUR = "#c44e52"
REVERSING_COLOUR = "#4c72b0"
SEGMENT_STYLES = {Mode.L_OBSTACLE.label: ":", Mode.HOLD.label: "-."}
"""How an error curve is drawn while its follower runs another law than its shape's."""


def intervals(mask: NDArray[np.bool_], t: NDArray[np.float64]) -> list[tuple[float, float]]:
    """The time intervals where ``mask`` (T,) holds."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    last = len(t) - 1
    return [
        (float(t[a]), float(t[min(b, last)])) for a, b in zip(edges[::2], edges[1::2], strict=True)
    ]


def _shade(axes: list[Axes], spans: list[tuple[float, float]], colour: str) -> None:
    for ax in axes:
        for a, b in spans:
            ax.axvspan(a, b, color=colour, alpha=0.15, lw=0, zorder=0)


def motion_figure(result: RunResult, path: Path) -> None:
    """Every robot's ``v`` and ``ω`` against time, the limits as dashed lines; above them, a
    row each for the intervals where a follower sat at a limit and where one reversed (shaded
    over the curves, the two overlapped and read as one band) and one for the samples where
    any robot's safety filter changed its command (saying so where it was off or never
    acted) and where one braked, the law's command dash-dotted beside the one applied, the
    largest change starred on its robot's curve, drawn above the others."""
    trajectory, formation = result.trajectory, result.scenario.formation
    t, control = trajectory.t, trajectory.control
    found = changed(result)
    filter_rows = _filter_rows(result, found)
    fig = Figure(figsize=(10, 6.4), layout="constrained")
    events_ax, v_ax, w_ax = fig.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.14 + 0.08 * len(filter_rows), 1, 1]}
    )
    colours = robot_colours(len(trajectory.names))
    for r, name in enumerate(trajectory.names):
        width = 1.6 if r == 0 else 1.0
        above = 2.5 if found is not None and r == found.robot else 2.0
        v_ax.plot(t, control[:, r, 0], color=colours[r], lw=width, label=name, zorder=above)
        w_ax.plot(t, control[:, r, 1], color=colours[r], lw=width, zorder=above)
    handles: list[Artist] = []
    at_limit = np.zeros(len(t), dtype=bool)
    for ax, limit, k, unit, style in (
        (v_ax, formation.v_max, 0, "m/s", "--"),
        (w_ax, formation.w_max, 1, "rad/s", ":"),
    ):
        if limit is not None:
            low = -limit if k == 1 or formation.v_min is None else formation.v_min
            for line in (limit, low):
                ax.axhline(line, color="k", lw=0.9, ls=style)
            command = control[:, 1:, k]
            at_limit |= (command >= limit * (1 - 1e-9)).any(axis=1)
            at_limit |= (command <= low * (1 - 1e-9)).any(axis=1)
            name = "v" if k == 0 else "ω"
            label = (
                f"{name} limit ±{limit:g} {unit}"
                if low == -limit
                else f"{name} limits {low:g}, {limit:g} {unit}"
            )
            handles.append(Line2D([], [], color="k", lw=0.9, ls=style, label=label))
    reversing = np.asarray((control[:, 1:, 0] < REVERSING).any(axis=1))
    rows = [("at a limit", at_limit, SATURATED_COLOUR), ("reversing", reversing, REVERSING_COLOUR)]
    rows += filter_rows
    if found is not None:
        handles += draw_on_motion((v_ax, w_ax), result, found, colours)
    for row, (_, mask, colour) in enumerate(rows):
        events_ax.broken_barh(spans(mask, t), (row + 0.15, 0.7), color=colour, lw=0)
        if colour == BRAKING_COLOUR:  # a sample or two: too narrow a bar to see
            events_ax.plot(t[mask], np.full(int(mask.sum()), row + 0.5), ls="", **BRAKING)
    events_ax.set_ylim(-0.05, len(rows) + 0.05)
    events_ax.set_yticks(
        [row + 0.5 for row in range(len(rows))], [label for label, _, _ in rows], fontsize=8
    )
    events_ax.invert_yaxis()
    events_ax.tick_params(axis="x", length=0)
    who = "at a limit, reversing: any follower"
    if filter_rows:
        who += "; filter rows: any robot, the leader included"
    events_ax.set_title(who, fontsize=8, loc="left", pad=2)
    v_ax.set_ylabel("v [m/s]")
    w_ax.set_ylabel("ω [rad/s]")
    w_ax.set_xlabel("t [s]")
    for ax in (v_ax, w_ax):
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color="0.6", lw=0.6)
    events_ax.grid(axis="x", alpha=0.3)
    robots = v_ax.get_legend_handles_labels()[0]
    side_legend(v_ax, [*robots, *handles])
    title(fig, f"{result.scenario.name}: commanded velocities{_drivers(result)}")
    fig.savefig(path, dpi=130)


def _filter_rows(
    result: RunResult, found: Changed | None
) -> list[tuple[str, NDArray[np.bool_], str]]:
    """motion.png's rows for the safety filter: where it acted and braked, or a row saying
    it was off or never acted (none where the run did not record it)."""
    record, status = result.summary.safety_filter, result.trajectory.filtered
    nothing = np.zeros(len(result.trajectory.t), dtype=bool)
    if record is None:
        return []
    if not record.enabled:
        return [("filter off", nothing, FILTER_COLOUR)]
    if found is None:
        return [] if status is None else [("filter on, never acted", nothing, FILTER_COLOUR)]
    rows = [("filter acted", np.asarray(found.mask.any(axis=1)), FILTER_COLOUR)]
    if found.braking.any():
        rows.append(("filter braked", np.asarray(found.braking.any(axis=1)), BRAKING_COLOUR))
    return rows


def _drivers(result: RunResult) -> str:
    """The robot's control rate and acceleration limits, as the title's tail."""
    robot = result.scenario.robot
    parts = [] if robot.rate is None else [f"{robot.rate:g} Hz"]
    if robot.a_max is not None:
        parts.append(f"|dv/dt| ≤ {robot.a_max:g} m/s²")
    if robot.alpha_max is not None:
        parts.append(f"|dω/dt| ≤ {robot.alpha_max:g} rad/s²")
    return "" if not parts else " (" + ", ".join(parts) + ")"


def _law_runs(result: RunResult, j: int) -> list[tuple[int, int, bool]]:
    """``(first, last sample, l–l?)`` of the runs in which follower ``j``'s errors were
    measured under one law (a phase's law in a phased run)."""
    name = result.scenario.formation.followers[j].name
    runs: list[tuple[int, int, bool]] = []
    spans = [(p.start, p.stop) for p in result.phases] or [(0, len(result.trajectory.t) - 1)]
    for start, stop in spans:
        formation = formation_at(result, (start + stop) // 2)
        law = next((f.law for f in formation.followers if f.name == name), None)
        if law is None:
            continue
        two = isinstance(law, LLaw)
        if runs and runs[-1][2] == two and runs[-1][1] >= start - 1:
            runs[-1] = (runs[-1][0], stop, two)
        else:
            runs.append((start, stop, two))
    return runs


TINY = 1e-6
"""Errors all below this are round-off, not shape: drawn on a fixed ±TINY scale, said so."""


def _floor_tiny(ax: Axes, errors: NDArray[np.float64]) -> None:
    """Keep round-off (crossing's 1e-11) from filling ``ax`` as a sawtooth."""
    finite = np.abs(errors[np.isfinite(errors)])
    if finite.size and finite.max() < TINY:
        ax.set_ylim(-TINY, TINY)
        ax.text(
            0.99,
            0.92,
            f"every error below {TINY:g}: round-off",
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="0.3",
        )


def _shape_legend(
    names: tuple[str, ...], colours: list[str], drawn: set[str], switched: bool
) -> list[Artist]:
    """shape.png's legend: each follower by its colour, each kind of curve ``drawn`` by its
    line style."""
    handles: list[Artist] = [
        Line2D([], [], color=colours[r], label=name) for r, name in enumerate(names[1:], start=1)
    ]
    solid = [text for law, text in (("l-psi", "l–ψ: l, ψ"), ("l-l", "l–l: l1")) if law in drawn]
    if solid:
        handles.append(Line2D([], [], color="0.3", label="; ".join(solid)))
    for law, style, text in (
        ("l-l: l2", "--", "l–l: l2"),
        (Mode.L_OBSTACLE.label, ":", f"{Mode.L_OBSTACLE.label}: near an obstacle"),
        (Mode.HOLD.label, "-.", "holding (leader stopped)"),
    ):
        if law in drawn:
            handles.append(Line2D([], [], color="0.3", ls=style, label=text))
    if switched:
        handles.append(Patch(color=SWITCHED_COLOUR, alpha=0.3, label="steering by an obstacle"))
    return handles


def shape_figure(result: RunResult, path: Path) -> None:
    """Distance errors [m], bearing errors [rad] and headings relative to the lead robot
    [rad, wrapped], each curve labelled by the law its error is measured under; the
    intervals where a follower steered by an obstacle shaded."""
    trajectory, error = result.trajectory, result.shape_error
    t = trajectory.t
    fig = Figure(figsize=(10, 8), layout="constrained")
    distance_ax, bearing_ax, heading_ax = fig.subplots(3, 1, sharex=True)
    colours = robot_colours(len(trajectory.names))
    drawn: set[str] = set()
    for j in range(len(result.scenario.formation.followers)):
        colour = colours[j + 1]
        for first, last, two in _law_runs(result, j):
            rows = np.zeros(len(t), dtype=bool)
            rows[first : last + 1] = True
            second_ax = distance_ax if two else bearing_ax
            running = trajectory.mode[:, j + 1]
            for mode in np.unique(running[rows]):
                law = Mode(int(mode)).label
                if law == Mode.REMOVED.label:
                    continue
                where = rows & (running == mode)
                style = SEGMENT_STYLES.get(law, "-")
                for ax, column in ((distance_ax, 0), (second_ax, 1)):
                    values = np.where(where, error[:, j, column], np.nan)
                    dashed = two and column == 1 and style == "-"
                    # What the curve is: an l–l shape's l1 or l2 when drawn solid or dashed,
                    # else the law in force (its own line style).
                    drawn.add("l-l: l2" if dashed else "l-l" if two and style == "-" else law)
                    ax.plot(t, values, color=colour, ls="--" if dashed else style)
    relative = wrap_angle_np(trajectory.pose[:, 1:, 2] - trajectory.pose[:, :1, 2])
    for r in range(1, len(trajectory.names)):
        heading_ax.plot(t, relative[:, r - 1], color=colours[r])
    switched = np.asarray((trajectory.mode == Mode.L_OBSTACLE).any(axis=1))
    _shade([distance_ax, bearing_ax, heading_ax], intervals(switched, t), SWITCHED_COLOUR)
    distance_ax.set_ylabel("distance error [m]")
    bearing_ax.set_ylabel("bearing error ψ [rad]")
    heading_ax.set_ylabel("θ − θ_lead [rad]")
    heading_ax.set_xlabel("t [s]")
    for ax in (distance_ax, bearing_ax, heading_ax):
        ax.grid(alpha=0.3)
    for ax, column in ((distance_ax, 0), (bearing_ax, 1)):
        _floor_tiny(ax, error[..., column])
    handles = _shape_legend(trajectory.names, colours, drawn, bool(switched.any()))
    side_legend(distance_ax, handles)
    title(fig, f"{result.scenario.name}: shape errors, and headings relative to the lead robot")
    fig.savefig(path, dpi=130)


def draw_laws(ax: Axes, result: RunResult) -> None:
    """A timeline of each robot's active law on ``ax``, with a diamond where a follower takes
    a new leader (a transition step or a re-attachment after a removal), and under each law a
    band where the robot's safety filter changed its command."""
    trajectory = result.trajectory
    t = trajectory.t
    seen: set[str] = set()
    for r in range(len(trajectory.names)):
        mode = trajectory.mode[:, r]
        starts = np.flatnonzero(np.r_[True, mode[1:] != mode[:-1]])
        ends = np.r_[starts[1:], len(t) - 1]
        for a, b in zip(starts, ends, strict=True):
            law = Mode(int(mode[a])).label
            seen.add(law)
            ax.broken_barh(
                [(t[a], t[b] - t[a])], (r + LAW_BAR[0], LAW_BAR[1]), color=LAW_COLOURS[law]
            )
    graph_changes = [s for s in result.summary.switches if s.leaders is not None]
    for switch in graph_changes:
        r = trajectory.names.index(switch.robot)
        ax.plot(
            switch.t,
            r + LAW_BAR[0] + LAW_BAR[1] / 2,
            "D",
            ms=6,
            mfc="white",
            mec="k",
            mew=1.0,
            zorder=3,
        )
    ax.set_yticks([r + LAW_BAR[0] + LAW_BAR[1] / 2 for r in range(len(trajectory.names))])
    ax.set_yticklabels(trajectory.names)
    ax.invert_yaxis()
    ax.set_xlabel("t [s]")
    ax.set_xlim(t[0], t[-1])
    handles: list[Artist] = [
        Patch(color=c, label=law) for law, c in LAW_COLOURS.items() if law in seen
    ]
    if graph_changes:
        handles.append(Line2D([], [], ls="", marker="D", mfc="white", mec="k", label="new leader"))
    found = changed(result)
    if found is not None:
        handles += draw_on_laws(ax, result, found)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)


def laws_figure(result: RunResult, path: Path) -> None:
    fig = Figure(figsize=(10, 1.5 + 0.45 * len(result.trajectory.names)), layout="constrained")
    ax = fig.subplots()
    draw_laws(ax, result)
    ax.set_title(f"{result.scenario.name}: the law each robot runs")
    fig.savefig(path, dpi=130)

"""Where the safety filter changed a command, drawn on the figures against time: in
``laws.png`` a band under each robot's law where its filter changed its command, in
``motion.png`` a row for the samples where any robot's did and the law's own command beside the
one applied; in both, a star at the largest change (``summary.json``'s ``safety_filter``)."""

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray

from formation.control.laws.barrier import Status
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.report.summary import Intervention

FILTER_COLOUR = "#e6550d"
BRAKING_COLOUR = "#7f2704"
"""Where a filter found no safe command and braked."""
BRAKING: dict[str, Any] = {
    "marker": "X",
    "ms": 7,
    "mfc": BRAKING_COLOUR,
    "mec": "white",
    "mew": 0.6,
}
LAW_COMMAND = "-."
"""How motion.png draws the law's command where a filter changed it (the limits are dashed and
dotted)."""
STAR: dict[str, Any] = {"marker": "*", "ms": 11, "mfc": "white", "mec": "k", "mew": 1.0}


@dataclass(frozen=True)
class Changed:
    """Where the filters changed a command: ``mask`` (T, R), where they braked ``braking``
    (T, R), the ``nominal`` commands (T, R, 2) they changed and the summary's ``largest``
    change (its robot, time, Δv, Δω), that robot's index ``robot`` and the change's
    ``sample``."""

    mask: NDArray[np.bool_]
    braking: NDArray[np.bool_]
    nominal: NDArray[np.float64]
    largest: Intervention
    robot: int
    sample: int


def changed(result: RunResult) -> Changed | None:
    """What the run's filters changed, None where they changed nothing (or it was not
    recorded)."""
    trajectory, record = result.trajectory, result.summary.safety_filter
    if trajectory.filtered is None or trajectory.nominal is None or record is None:
        return None
    mask = np.asarray(trajectory.filtered != Status.NOMINAL)
    if record.robot is None or record.t is None or not mask.any():
        return None
    sample = int(np.argmin(np.abs(trajectory.t - record.t)))
    braking = np.asarray(trajectory.filtered == Status.BRAKING)
    robot = trajectory.names.index(record.robot)
    return Changed(mask, braking, trajectory.nominal, record, robot, sample)


def largest_label(record: Intervention) -> str:
    """The legend's words for the largest change."""
    return (
        f"largest filter change: {record.robot} at {record.t:.2f} s"
        f" (Δv {record.dv:+.2f} m/s, Δω {record.dw:+.2f} rad/s)"
    )


def spans(mask: NDArray[np.bool_], t: NDArray[np.float64]) -> list[tuple[float, float]]:
    """``(start, width)`` of each run of samples where ``mask`` (T,) holds, at least a
    sample's width (a single changed sample stays visible)."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    step = float(t[1] - t[0]) if len(t) > 1 else 1.0
    last = len(t) - 1
    return [
        (float(t[a]), max(float(t[min(b, last)] - t[a]), step))
        for a, b in zip(edges[::2], edges[1::2], strict=True)
    ]


LAW_BAR = (-0.38, 0.58)
"""A robot's law bar in laws.png, from its row's centre: (offset, height)."""
FILTER_BAR = (0.25, 0.13)
"""The band under it where the robot's filter changed its command: (offset, height)."""


def draw_on_laws(ax: Axes, result: RunResult, found: Changed) -> list[Artist]:
    """laws.png's bands and star; its legend entries."""
    t, names = result.trajectory.t, result.trajectory.names
    for r in range(len(names)):
        if found.mask[:, r].any():
            band = (r + FILTER_BAR[0], FILTER_BAR[1])
            ax.broken_barh(spans(found.mask[:, r], t), band, color=FILTER_COLOUR, lw=0)
    middle = FILTER_BAR[0] + FILTER_BAR[1] / 2
    for robot in np.flatnonzero(found.braking.any(axis=0)):
        braked = t[found.braking[:, robot]]
        ax.plot(braked, np.full(len(braked), robot + middle), ls="", **BRAKING, zorder=4)
    record, row = found.largest, found.robot
    ax.plot([t[found.sample]], [row + middle], ls="", **STAR, zorder=5)
    return [
        Patch(color=FILTER_COLOUR, label="safety filter changed its command"),
        Line2D([], [], ls="", **STAR, label=largest_label(record)),
        *_braking_entry(found),
    ]


def _braking_entry(found: Changed) -> list[Artist]:
    """The legend's entry for the samples a filter braked at, if it did."""
    if not found.braking.any():
        return []
    return [Line2D([], [], ls="", **BRAKING, label="filter braked: no safe command")]


def draw_on_motion(
    axes: tuple[Axes, Axes], result: RunResult, found: Changed, colours: list[str]
) -> list[Artist]:
    """motion.png's law commands (dash-dotted, where a filter changed them), star and marks
    where a filter braked on the ``v`` and ``ω`` axes; its legend entries."""
    t, control = result.trajectory.t, result.trajectory.control
    for robot in np.flatnonzero(found.mask.any(axis=0)):
        for ax, column in zip(axes, (0, 1), strict=True):
            wanted = np.where(found.mask[:, robot], found.nominal[:, robot, column], np.nan)
            ax.plot(t, wanted, color=colours[robot], lw=1.0, ls=LAW_COMMAND)
    record, k, r = found.largest, found.sample, found.robot
    for ax, column in zip(axes, (0, 1), strict=True):
        for robot in np.flatnonzero(found.braking.any(axis=0)):
            braked = found.braking[:, robot]
            ax.plot(t[braked], control[braked, robot, column], ls="", **BRAKING, zorder=4)
        ax.plot([t[k]], [control[k, r, column]], ls="", **STAR, zorder=5)
    return [
        Line2D(
            [], [], color="0.3", lw=1.0, ls=LAW_COMMAND, label="the law's command, where changed"
        ),
        Line2D([], [], ls="", **STAR, label=largest_label(record)),
        *_braking_entry(found),
    ]

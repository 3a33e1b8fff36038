"""Where ``paths.png`` looks: the box it draws (the robots' paths and the obstacles near them,
a disc never cut by the axes), the instants its snapshots show (none where a switch marker
would fall on a robot), and for a long thin scene the panels along x (none cutting a snapshot
or a disc)."""

import numpy as np
from numpy.typing import NDArray

from formation.control.model.obstacles import Disc
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.drawing import MOVING_MARKS_S

SNAPSHOTS = 5
LONG_SCENE = 5.0
"""A scene wider than this many times its height is drawn as panels stacked along x."""
MAX_PANELS = 4
NEAR_OBSTACLE = 1.0
"""m: an obstacle this close to the robots' paths is drawn, a disc whole, a wall across."""
MARKER_M = 0.1
"""m: room round a switch marker kept off the robots drawn at a snapshot."""
ROUND_S = 0.5
"""s: a snapshot moved off a switch marker goes to a multiple of this where it can."""


def snapshot_samples(t: NDArray[np.float64], count: int = SNAPSHOTS) -> NDArray[np.int64]:
    """Common instants for the snapshots: evenly spaced from the first sample to the last."""
    samples: NDArray[np.int64] = np.unique(np.linspace(0, len(t) - 1, count).round().astype(int))
    return samples


def switch_places(result: RunResult) -> NDArray[np.float64]:
    """Where each switch of the summary happened: its robot's position ``(n, 2)``."""
    trajectory = result.trajectory
    places = []
    for switch in result.summary.switches:
        r = trajectory.names.index(switch.robot)
        k = min(int(np.searchsorted(trajectory.t, switch.t - 1e-9)), len(trajectory.t) - 1)
        places.append(trajectory.pose[k, r, :2])
    return np.array(places).reshape(-1, 2)


def clear_snapshots(result: RunResult) -> NDArray[np.int64]:
    """:func:`snapshot_samples`, each inner one moved (by up to a quarter of their spacing) to
    the nearest sample at which no robot's disc covers a switch marker."""
    t, pose = result.trajectory.t, result.trajectory.pose
    samples = snapshot_samples(t)
    places = switch_places(result)
    if len(places) == 0 or len(samples) < 3:
        return samples
    clear = result.scenario.robot.radius + MARKER_M

    def free(k: int) -> bool:
        robots = pose[k, :, :2]
        gaps = np.hypot(*(robots[:, None, :] - places[None]).transpose(2, 0, 1))
        return not bool((gaps[np.isfinite(gaps)] < clear).any())

    reach = int((samples[1] - samples[0]) // 4)
    dt = float(t[1] - t[0])
    moved = [int(samples[0])]
    for k in samples[1:-1]:
        near = sorted(range(int(k) - reach, int(k) + reach + 1), key=lambda j: abs(j - int(k)))
        # Round instants first (a label of "14.5 s", not "14.54 s"), then any.
        tries = [j for j in near if abs(t[j] / ROUND_S - round(t[j] / ROUND_S)) * ROUND_S < dt / 2]
        moved.append(next((j for j in [*tries, *near] if free(j)), int(k)))
    out: NDArray[np.int64] = np.array([*moved, int(samples[-1])], dtype=np.int64)
    return out


def _disc_box(disc: Disc, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    centre = np.asarray(disc.center_at(t), dtype=float)
    return centre - disc.radius, centre + disc.radius


def _touches(
    box: tuple[NDArray[np.float64], NDArray[np.float64]],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
) -> bool:
    return bool((box[0] < high).all() and (box[1] > low).all())


def disc_marks(result: RunResult) -> list[NDArray[np.float64]]:
    """For each obstacle (in order; a wall's empty), the times at which it is drawn: a still
    disc at 0 if near the paths, a moving one every MOVING_MARKS_S s and at its end while near
    them, with one mark before (its approach) and one after. Any other mark the drawn box
    would cut is drawn too, whole."""
    scenario = result.scenario
    xy = result.trajectory.pose[..., :2].reshape(-1, 2)
    pad = 3 * scenario.robot.radius
    low = np.nanmin(xy, axis=0) - pad - NEAR_OBSTACLE
    high = np.nanmax(xy, axis=0) + pad + NEAR_OBSTACLE
    every = [
        np.union1d(np.arange(0.0, scenario.duration + 1e-9, MOVING_MARKS_S), [scenario.duration])
        if o.moving
        else np.zeros(1)
        for o in scenario.obstacles
    ]
    chosen: list[set[int]] = []
    for disc, times in zip(scenario.obstacles, every, strict=True):
        near = [i for i, when in enumerate(times) if _touches(_disc_box(disc, when), low, high)]
        if near and disc.moving:
            near += [max(near[0] - 1, 0), min(near[-1] + 1, len(times) - 1)]
        chosen.append(set(near))
    for _ in range(len(every) * 64):  # the box grown by what it holds, until it cuts nothing
        boxes = [
            _disc_box(disc, times[i])
            for disc, times, ids in zip(scenario.obstacles, every, chosen, strict=True)
            for i in ids
        ]
        box_low = np.min([low, *(b[0] for b in boxes)], axis=0)
        box_high = np.max([high, *(b[1] for b in boxes)], axis=0)
        grown = [
            ids | {i for i, w in enumerate(times) if _touches(_disc_box(d, w), box_low, box_high)}
            for d, times, ids in zip(scenario.obstacles, every, chosen, strict=True)
        ]
        if grown == chosen:
            break
        chosen = grown
    return [
        _apart(disc, times[sorted(ids)])
        for disc, times, ids in zip(scenario.obstacles, every, chosen, strict=True)
    ]


def _apart(disc: Disc, times: NDArray[np.float64]) -> NDArray[np.float64]:
    """``times`` less each mark within a radius of the one before (a disc standing still),
    the last one kept: its labels drawn over each other."""
    if len(times) < 2:
        return times
    centres = disc.center_at(times)
    kept = [len(times) - 1]
    for i in range(len(times) - 2, -1, -1):
        if np.hypot(*(centres[i] - centres[kept[-1]])) >= disc.radius:
            kept.append(i)
    return times[sorted(kept)]


def bounds(result: RunResult) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The robots' paths, padded, the discs drawn (whole) and the walls near the paths (a
    corridor's far wall too; cut NEAR_OBSTACLE beyond the paths)."""
    scenario = result.scenario
    xy = result.trajectory.pose[..., :2].reshape(-1, 2)
    pad = 3 * scenario.robot.radius
    low, high = np.nanmin(xy, axis=0) - pad, np.nanmax(xy, axis=0) + pad
    reach_low, reach_high = low - NEAR_OBSTACLE, high + NEAR_OBSTACLE
    for wall in scenario.walls:
        box_low, box_high = wall.corners().min(axis=0), wall.corners().max(axis=0)
        if (box_low <= reach_high).all() and (box_high >= reach_low).all():
            low = np.minimum(low, np.maximum(box_low, reach_low))
            high = np.maximum(high, np.minimum(box_high, reach_high))
    for disc, times in zip(scenario.obstacles, disc_marks(result), strict=True):
        for when in times:
            box_low, box_high = _disc_box(disc, float(when))  # with room off the axes' edge
            low = np.minimum(low, box_low - scenario.robot.radius)
            high = np.maximum(high, box_high + scenario.robot.radius)
    return low, high


def _extent(result: RunResult, k: int) -> tuple[float, float]:
    """The x range snapshot ``k`` covers, its robots' discs included."""
    x, radius = result.trajectory.pose[k, :, 0], result.scenario.robot.radius
    return float(np.nanmin(x)) - radius, float(np.nanmax(x)) + radius


def _disc_extents(result: RunResult) -> list[tuple[float, float]]:
    return [
        (float(b[0][0]), float(b[1][0]))
        for disc, times in zip(result.scenario.obstacles, disc_marks(result), strict=True)
        for b in (_disc_box(disc, float(when)) for when in times)
    ]


def panels(result: RunResult) -> list[tuple[float, float]]:
    """The x ranges drawn: one, or for a long thin scene up to MAX_PANELS overlapping ones,
    each boundary moved off any snapshot or disc it would cut (so each lies wholly in one
    panel)."""
    low, high = bounds(result)
    width, height = high - low
    count = int(min(MAX_PANELS, max(1, np.ceil(width / (LONG_SCENE * height)))))
    step, overlap = width / count, 3 * result.scenario.robot.radius
    extents = [_extent(result, int(k)) for k in clear_snapshots(result)]
    extents = sorted(extents + _disc_extents(result), reverse=True)
    edges = [float(low[0] + i * step) for i in range(count + 1)]
    for i in range(1, count):
        for a, b in extents:  # what is across the edge goes wholly to the panel after it
            if a - overlap < edges[i] < b:
                edges[i] = a - overlap
    ranges = [
        (edges[i] - overlap * (i > 0), edges[i + 1] + (overlap if i + 1 < count else 0.0))
        for i in range(count)
    ]
    widest = max(x1 - x0 for x0, x1 in ranges)  # every panel as wide: one scale for all
    top = float(high[0])
    return [(min(x0, top - widest), min(x0, top - widest) + widest) for x0, _ in ranges]


def panel_snapshots(result: RunResult, ranges: list[tuple[float, float]]) -> list[list[int]]:
    """Each snapshot's sample in the first panel that holds it wholly (none is drawn twice)."""
    chosen: list[list[int]] = [[] for _ in ranges]
    for k in clear_snapshots(result):
        a, b = _extent(result, int(k))
        fits = [i for i, (x0, x1) in enumerate(ranges) if x0 <= a and b <= x1]
        centre = 0.5 * (a + b)
        nearest = min(range(len(ranges)), key=lambda i: abs(sum(ranges[i]) / 2 - centre))
        chosen[fits[0] if fits else nearest].append(int(k))
    return chosen

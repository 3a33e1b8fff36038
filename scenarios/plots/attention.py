"""What the robots react to in each frame, which the camera keeps in view beside them: each wall
within WALL_REACH_M of a robot (its whole thickness where it is nearest), each disc within
the leader's sensing range of a robot (DISC_REACH_M where it senses anywhere), and where the
leader predicted such a disc to be, now and (within the same reach of a robot) ahead."""

import numpy as np
from numpy.typing import NDArray

from formation.control.model.obstacles import Wall
from formation.scenarios.jobs.pipeline import RunResult
from formation.scenarios.plots.predicted import predictions

WALL_REACH_M = 1.5
"""A wall this close to a robot is kept in view: what it steers by, and in a corridor of up to
this width the other side too."""
DISC_REACH_M = 5.0
"""A disc this close to a robot (its rim) is kept in view, unless the leader senses less far."""


def _wall_points(wall: Wall, robots: NDArray[np.float64]) -> NDArray[np.float64]:
    """Where the wall is nearest each robot within reach: the corners of the stretch of wall as
    long as it is thick round that point, across its whole thickness ``(4 n, 2)``."""
    near = robots[wall.distance(robots) <= WALL_REACH_M] if len(robots) else robots
    a, b = wall.half
    x = np.clip(wall.local(near)[:, 0], -a, a)
    stretch = [(np.clip(x + dx, -a, a), np.full_like(x, y)) for dx in (-b, b) for y in (-b, b)]
    local = np.concatenate([np.stack(pair, axis=1) for pair in stretch])
    c, s = np.cos(wall.angle), np.sin(wall.angle)
    points = local @ np.array([[c, s], [-s, c]]) + np.asarray(wall.center)
    return np.asarray(points, dtype=float).reshape(-1, 2)


def attention(result: RunResult, frames: NDArray[np.int_]) -> NDArray[np.float64]:
    """For each of the samples ``frames``, the box ``[[x_lo, y_lo], [x_hi, y_hi]]`` of what the
    robots react to then ``(K, 2, 2)``; NaN where nothing is within reach."""
    scenario, trajectory = result.scenario, result.trajectory
    prediction = scenario.prediction
    sensed = None if prediction is None else prediction.range
    reach = DISC_REACH_M if sensed is None else min(sensed, DISC_REACH_M)
    seen = predictions(result)
    boxes = np.full((len(frames), 2, 2), np.nan)
    for i, k in enumerate(frames):
        robots = trajectory.pose[k, :, :2]
        robots = robots[np.all(np.isfinite(robots), axis=1)]
        points = [_wall_points(wall, robots) for wall in scenario.walls]
        t = float(trajectory.t[k])
        for index, disc in enumerate(scenario.obstacles):
            centre = np.asarray(disc.center_at(t), dtype=float)
            gap = np.hypot(*(robots - centre).T) - disc.radius if len(robots) else np.inf
            if np.min(gap, initial=np.inf) > reach:
                continue
            points.append(centre + disc.radius * np.array([[-1.0, -1.0], [1.0, 1.0]]))
            track = None if seen is None or not disc.moving else seen.track(index, t, disc)
            if track is not None:  # the predicted disc now, and its track within reach
                points.append(track[-1] + disc.radius * np.array([[-1.0, -1.0], [1.0, 1.0]]))
                ahead = track[:-1]
                gaps = np.hypot(*(ahead[:, None, :] - robots[None]).transpose(2, 0, 1))
                points.append(ahead[gaps.min(axis=1, initial=np.inf) <= reach + disc.radius])
        every = np.vstack([np.zeros((0, 2)), *points])
        if len(every):
            boxes[i] = [every.min(axis=0), every.max(axis=0)]
    return boxes

"""An initial guess that goes around the obstacles: a polyline from start to goal, bent out of
every grown disc it crosses and round the nearest corner of every wall it meets, driven at
constant speed."""

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from formation.planner.problem import PlanningProblem

DETOUR = 1.3
"""A detour waypoint's distance from the disc centre, in grown radii."""
MAX_BENDS = 30
CORNER_ROOM = np.array([2.0, 1.5, 1.25])
"""How far a visibility node sits off a wall's corner, diagonally, in wall clearances: the
first of these that leaves the node clear, so a corner inside a narrow corridor has one too."""


Vector = NDArray[np.float64]


def _closest_on_segment(a: Vector, b: Vector, c: Vector) -> Vector:
    ab = b - a
    s = min(max(float((c - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0), 1.0)
    return a + s * ab


def _wall_bend(
    problem: PlanningProblem, points: list[Vector], inside: Callable[[Vector], bool]
) -> tuple[int, Vector] | None:
    """Where a segment passes within reach of a wall: the index to insert at and a waypoint
    off the corner that makes the shortest detour."""
    reach = problem.wall_clearance * 1.05
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        line = a + np.linspace(0.0, 1.0, 64)[:, None] * (b - a)
        for wall in problem.walls:
            if wall.distance(line).min() >= reach:
                continue
            centre = np.asarray(wall.center)
            out = wall.corners() - centre
            out /= np.linalg.norm(out, axis=1, keepdims=True)
            room = max(problem.wall_clearance, 0.05) * 3.0
            spots = [q for q in wall.corners() + room * out if not inside(q)]
            spots = [q for q in spots if not any(np.allclose(q, p) for p in points)]
            if not spots:
                continue
            best = min(spots, key=lambda q: float(np.linalg.norm(q - a) + np.linalg.norm(b - q)))
            return i + 1, best
    return None


def _clear(a: Vector, b: Vector, problem: PlanningProblem, reach: float) -> bool:
    """Whether the segment from ``a`` to ``b`` stays ``reach`` clear of every wall."""
    count = max(2, int(np.linalg.norm(b - a) / 0.05) + 1)
    line = a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)
    return all(float(wall.distance(line).min()) >= reach for wall in problem.walls)


def visibility_path(problem: PlanningProblem) -> list[Vector] | None:
    """The shortest polyline from start to goal through the walls' corners (each pushed out
    diagonally, see ``CORNER_ROOM``), every leg clear of every wall: a route through
    corridors that bending round one corner at a time does not find. None without one."""
    import networkx as nx

    clearance = max(problem.wall_clearance, 0.05)
    nodes = [np.asarray(problem.start[:2], float), np.asarray(problem.goal[:2], float)]
    for wall in problem.walls:
        a, b = wall.half
        c, s = np.cos(wall.angle), np.sin(wall.angle)
        for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            for room in CORNER_ROOM * clearance:
                local = np.array([sx * (a + room), sy * (b + room)])
                point = np.asarray(wall.center) + np.array(
                    [c * local[0] - s * local[1], s * local[0] + c * local[1]]
                )
                if all(float(w.distance(point)) >= clearance * 1.1 for w in problem.walls):
                    nodes.append(point)
                    break
    graph = nx.Graph()
    reach = clearance * 1.05
    for i in range(len(nodes)):
        for j in range(i + 1, len(nodes)):
            if _clear(nodes[i], nodes[j], problem, reach):
                graph.add_edge(i, j, weight=float(np.linalg.norm(nodes[i] - nodes[j])))
    try:
        route = nx.shortest_path(graph, 0, 1, weight="weight")
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return None
    return [nodes[k] for k in route]


def waypoints(problem: PlanningProblem) -> NDArray[np.float64]:
    """The bent polyline ``(M, 2)``."""
    discs = [(np.asarray(o.center, float), problem.grown_radius(o)) for o in problem.obstacles]
    points = [np.asarray(problem.start[:2], float), np.asarray(problem.goal[:2], float)]
    if problem.walls:
        points = visibility_path(problem) or points

    def inside(q: NDArray[np.float64]) -> bool:
        return any(np.linalg.norm(q - c) < r for c, r in discs)

    for _ in range(MAX_BENDS):
        hit = None
        for i in range(len(points) - 1):
            for c, r in discs:
                q = _closest_on_segment(points[i], points[i + 1], c)
                if np.linalg.norm(q - c) < r * 1.05:
                    hit = (i, c, r, q)
                    break
            if hit:
                break
        if hit is None:
            bend = _wall_bend(problem, points, inside)
            if bend is None:
                break
            points.insert(bend[0], bend[1])
            continue
        i, c, r, q = hit
        away = q - c
        if np.linalg.norm(away) < 1e-9:
            seg = points[i + 1] - points[i]
            away = np.array([-seg[1], seg[0]])
        away /= np.linalg.norm(away)
        candidate = c + DETOUR * r * away
        if inside(candidate):
            candidate = c - DETOUR * r * away
        points.insert(i + 1, candidate)
    return np.array(points)


def passing(problem: PlanningProblem, disc: int, side: float) -> NDArray[np.float64]:
    """A polyline ``(3, 2)`` from start to goal that passes disc ``disc`` on ``side`` (+1: to
    the left of the way from start to goal, −1: to its right) where the straight line, driven
    at constant speed, comes closest to it as it moves: one side of a choice that the bent
    polyline of :func:`waypoints` makes for the disc where it starts."""
    start = np.asarray(problem.start[:2], float)
    goal = np.asarray(problem.goal[:2], float)
    obstacle = problem.obstacles[disc]
    way = goal - start
    length = max(float(np.linalg.norm(way)), 1e-9)
    relative = way / problem.duration - np.asarray(obstacle.velocity, float)
    offset = start - np.asarray(obstacle.center, float)
    when = -float(offset @ relative) / max(float(relative @ relative), 1e-12)
    centre = obstacle.center_at(min(max(when, 0.0), problem.duration))
    left = np.array([-way[1], way[0]]) / length
    bend = centre + side * DETOUR * problem.grown_radius(obstacle) * left
    return np.array([start, bend, goal])


def initial_states(
    problem: PlanningProblem,
    times: NDArray[np.float64],
    states: int,
    path: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Guessed states ``(len(times), states)`` at ``times`` in [0, duration]: along the
    polyline (``path``, by default :func:`waypoints`) at constant speed, heading along it
    (with the start and goal headings at the ends), velocities in states 3–4 when the model
    has them. Also returns ``[v, ω]``."""
    path = waypoints(problem) if path is None else path
    lengths = np.linalg.norm(np.diff(path, axis=0), axis=1)
    total = max(float(lengths.sum()), 1e-9)
    travelled = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.clip(times / problem.duration, 0.0, 1.0) * total
    xy = np.stack([np.interp(s, travelled, path[:, k]) for k in range(2)], axis=1)
    segment = np.clip(np.searchsorted(travelled, s, side="right") - 1, 0, len(lengths) - 1)
    step = np.diff(path, axis=0)[segment]
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    heading += problem.start[2] - heading[0] if abs(lengths.sum()) < 1e-9 else 0.0
    speed = np.full(len(times), total / problem.duration)
    turn = np.gradient(heading, times) if len(times) > 1 else np.zeros(len(times))
    velocity = np.stack([speed, turn], axis=1)
    guess = np.concatenate([xy, heading[:, None]], axis=1)
    if states == 5:
        guess = np.concatenate([guess, velocity], axis=1)
    return guess, velocity

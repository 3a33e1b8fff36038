"""``[[obstacles]]``: discs standing, at a constant velocity, along a timed path or on a seeded
random walk (each the truth, which the followers sense and the leader only measures)."""

from collections.abc import Callable

from formation.control.model.obstacles import Disc, random_walk
from formation.control.model.validation import FieldError
from formation.scenarios.spec.reader import TableReader

DISC_KEYS = ("center", "radius", "velocity", "path", "walk")
WALK_KEYS = ("speed", "turn_rate", "seed", "heading", "step")
MAX_WAYPOINTS = 100_000
"""The most waypoints a disc's path, or a random walk (duration / step), may have."""


def disc(table: TableReader, duration: float) -> Disc:
    """One ``[[obstacles]]`` table; a walk lasts the scenario's ``duration`` (s)."""
    table.check_keys(DISC_KEYS)
    motions = [k for k in ("velocity", "path", "walk") if table.has(k)]
    if len(motions) > 1:
        raise table.error(motions[1], f"give one of velocity, path or walk (got {motions})")
    radius = table.number("radius")
    if table.has("path"):
        if table.has("center"):
            raise table.error("center", "a disc on a path starts where its path is at t = 0")
        count = table.length("path")
        if count > MAX_WAYPOINTS:
            raise table.error("path", f"at most {MAX_WAYPOINTS:,} waypoints (got {count:,})")
        return _checked(table, lambda: Disc.along(table.rows("path", 3), radius))
    center = table.vector("center", 2)
    if table.has("walk"):
        return _walk(table, center, radius, duration)
    velocity = table.vector("velocity", 2) if table.has("velocity") else (0.0, 0.0)
    return _checked(table, lambda: Disc((center[0], center[1]), radius, (velocity[0], velocity[1])))


def _walk(table: TableReader, center: tuple[float, ...], radius: float, duration: float) -> Disc:
    walk = table.table("walk")
    walk.check_keys(WALK_KEYS)
    step = walk.number("step", 0.5, positive=True)
    if duration / step > MAX_WAYPOINTS:
        raise walk.error("step", f"at most {MAX_WAYPOINTS:,} waypoints (got {duration / step:g})")

    def made() -> Disc:
        path = random_walk(
            (center[0], center[1]),
            walk.number("heading", 0.0),
            speed=walk.number("speed"),
            turn_rate=walk.number("turn_rate"),
            seed=walk.integer("seed", 0, 0),
            duration=duration,
            step=step,
        )
        return Disc.along(path, radius)

    return _checked(walk, made)


def _checked(table: TableReader, make: Callable[[], Disc]) -> Disc:
    """``make()``, a FieldError named as ``table``'s key."""
    try:
        return make()
    except FieldError as e:
        raise table.error(e.field, e.message) from None

"""An obstacle's row: a rounded rectangle, its centre, its rounding radius, its half length and
half width along and across its axis, and the axis' angle. A disc has no length or width; a
wall no radius."""

import enum


class Obstacle(enum.IntEnum):
    """An obstacle row's numbers, by index (each with its unit)."""

    unit: str

    def __new__(cls, unit: str) -> "Obstacle":
        index = len(cls.__members__)
        member = int.__new__(cls, index)
        member._value_ = index
        member.unit = unit
        return member

    X = "m"
    Y = "m"
    RADIUS = "m"
    HALF_LENGTH = "m"
    HALF_WIDTH = "m"
    ANGLE = "rad"


OBSTACLE = len(Obstacle)
NON_NEGATIVE = (Obstacle.RADIUS, Obstacle.HALF_LENGTH, Obstacle.HALF_WIDTH)
"""The numbers of a row that are never negative."""

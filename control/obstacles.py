"""Obstacles the formation moves among."""

from dataclasses import dataclass


@dataclass(frozen=True)
class Disc:
    """A circular obstacle: ``center = (x, y)`` in m, ``radius`` in m."""

    center: tuple[float, float]
    radius: float

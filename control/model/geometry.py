"""Lengths of planar vectors, fast on small arrays."""

import numpy as np
from numpy.typing import NDArray


def planar_length(dx: NDArray[np.float64], dy: NDArray[np.float64]) -> NDArray[np.float64]:
    """The lengths of vectors ``(dx, dy)``: ``np.linalg.norm`` of them stacked ``(..., 2)``
    over its last axis, to the bit (it sums the two squares in this order too), without its
    reduction over an axis of two and the strided gathers of one coordinate, which cost tens of
    nanoseconds an element."""
    length: NDArray[np.float64] = np.sqrt(dx * dx + dy * dy)
    return length

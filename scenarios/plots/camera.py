"""Where the animation looks: a view of fixed size and scale that follows the formation.

The scale is fixed for the whole animation, so that a robot keeps its size and a scale bar
stays true. A scene that fits the view whole with its robots at least MIN_ROBOT_PX pixels wide
is shown whole and still. Otherwise robots are ROBOT_PX pixels wide, fewer (down to
MIN_ROBOT_PX) where what they react to (:mod:`.attention`) would not fit the view, and fewer
still only where the formation at its widest over the run would not fit it with a margin. The
view's centre follows the centre of the box of the robots and what they react to, smoothed
over SMOOTH_S seconds so the picture does not shake, pulled back where that box would leave
the view, and where a robot would, and kept inside the scene."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

ROBOT_PX = 16.0
"""A robot's width (its collision disc's diameter) in pixels, where the formation allows."""
MIN_ROBOT_PX = 12.0
"""The least width a robot is drawn at, unless the formation itself is too wide for it."""
SMOOTH_S = 2.0
MARGIN_ROBOTS = 4.0
"""Room (robot radii) around the formation's box, and around the scene."""


@dataclass(frozen=True)
class Camera:
    """A view ``width`` × ``height`` (m) at ``px_per_m`` pixels a metre, centred at
    ``centre[k]`` (m) in frame ``k`` ``(K, 2)``; ``still`` when it shows the whole scene."""

    px_per_m: float
    width: float
    height: float
    centre: NDArray[np.float64]
    still: bool

    def limits(self, k: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """The view's ``(x_low, x_high), (y_low, y_high)`` in frame ``k``."""
        cx, cy = (float(c) for c in self.centre[k])
        return (cx - self.width / 2, cx + self.width / 2), (
            cy - self.height / 2,
            cy + self.height / 2,
        )


def extent(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[[x_low, y_low], [x_high, y_high]]`` of the finite rows of ``points`` ``(n, 2)``."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    if len(finite) == 0:
        return np.zeros((2, 2))
    return np.array([finite.min(axis=0), finite.max(axis=0)])


def _smooth(values: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """A centred moving average of ``values`` ``(K, 2)`` over ``window`` frames, the ends held."""
    if window <= 1 or len(values) <= 2:
        return values
    half = window // 2
    padded = np.concatenate(
        [np.repeat(values[:1], half, 0), values, np.repeat(values[-1:], half, 0)]
    )
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)], axis=1)


def _union(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Boxes ``(K, 2, 2)`` holding both ``a`` and ``b`` (a NaN box holds nothing)."""
    low = np.fmin(a[:, 0], b[:, 0])
    high = np.fmax(a[:, 1], b[:, 1])
    return np.stack([low, high], axis=1)


def follow(
    xy: NDArray[np.float64],
    t: NDArray[np.float64],
    radius: float,
    scene: NDArray[np.float64],
    *,
    view_px: tuple[float, float],
    keep: NDArray[np.float64] | None = None,
) -> Camera:
    """The camera for robots at ``xy`` ``(K, R, 2)`` in the frames at times ``t`` ``(K,)``, of
    collision radius ``radius``, in a scene of extent ``scene`` ``[[x_lo, y_lo], [x_hi, y_hi]]``,
    drawn in a view of at most ``view_px`` ``(width, height)`` pixels; ``keep`` ``(K, 2, 2)``
    boxes of what the robots react to in each frame (NaN: nothing), kept in view too, with
    robots drawn down to MIN_ROBOT_PX wide for it, where the view can hold them."""
    pad = MARGIN_ROBOTS * radius
    low, high = scene[0] - pad, scene[1] + pad
    size = high - low
    robots = np.array([extent(frame) for frame in xy])  # (K, 2, 2)
    boxes = robots if keep is None else _union(robots, keep)
    formation = (robots[:, 1] - robots[:, 0]).max(axis=0) + 2 * pad
    reacting = (boxes[:, 1] - boxes[:, 0]).max(axis=0) + 2 * pad
    max_px = np.asarray(view_px, dtype=float)
    whole = float(np.min(max_px / size))
    fits = float(np.min(max_px / formation))
    wanted = ROBOT_PX / (2 * radius)
    if whole * 2 * radius >= MIN_ROBOT_PX or fits <= whole:
        centre = np.repeat(((low + high) / 2)[None], len(xy), axis=0)
        return Camera(whole, float(size[0]), float(size[1]), centre, still=True)
    least = MIN_ROBOT_PX / (2 * radius)
    scale = min(wanted, fits, max(float(np.min(max_px / reacting)), least))
    span = max_px / scale
    span = np.minimum(span, size)  # never wider than the scene
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    centre = _smooth((boxes[:, 0] + boxes[:, 1]) / 2, max(1, round(SMOOTH_S / max(dt, 1e-9))))
    # The smoothing lags a turn: pulled back so that what the robots react to stays in the
    # view where it can, and every robot always.
    inside = 1.5 * radius
    for box, must in ((boxes, False), (robots, True)):
        need_low, need_high = box[:, 1] + inside - span / 2, box[:, 0] - inside + span / 2
        ok = need_low <= need_high
        pulled = np.clip(centre, need_low, need_high)
        centre = np.where(ok, pulled, (need_low + need_high) / 2 if must else centre)
    centre = np.clip(centre, low + span / 2, high - span / 2)
    return Camera(scale, float(span[0]), float(span[1]), centre, still=False)

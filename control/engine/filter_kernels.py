"""The safety filter's kernels (:mod:`formation.control.laws.filter_command`): the filter with
its programs' candidates evaluated in loops, the same written out in one expression, its fast
path (and that path where no obstacle row is used), and the castor's clearance from an
obstacle."""

import math
from collections.abc import Sequence

import casadi as ca

from formation.control.engine.kernel_ports import OPTIONS, declared, label, named
from formation.control.interface.filtering import (
    ClearanceIn,
    ClearanceOut,
    FilterIn,
    FilterOut,
    ScreenOut,
)
from formation.control.laws.barrier import (
    NEIGHBOUR,
    NEIGHBOURS,
    Headings,
    Neighbour,
    Sensed,
    clearance,
)
from formation.control.laws.filter_command import FilterArguments, safety_filter, screened
from formation.control.laws.staging import Staged, staged_function


def trig_of(pose: Sequence[float], neighbours: Sequence[float]) -> tuple[list[float], list[float]]:
    """The filter kernels' ``POSE_TRIG`` and ``NEIGHBOUR_TRIG`` of a ``pose`` and its
    ``neighbours`` rows (flat), by libm as the driver computes them."""
    thetas = [neighbours[NEIGHBOUR * k + Neighbour.THETA] for k in range(NEIGHBOURS)]
    own = [math.cos(pose[2]), math.sin(pose[2])]
    return own, [f(theta) for theta in thetas for f in (math.cos, math.sin)]


def _filter_inputs() -> tuple[dict[FilterIn, ca.SX], FilterArguments]:
    x = declared(FilterIn)
    sensed = Sensed(
        x[FilterIn.NEIGHBOURS],
        x[FilterIn.OBSTACLES],
        x[FilterIn.BEFORE],
        x[FilterIn.USED],
        x[FilterIn.OBSTACLE_SPAN],
    )
    arguments = FilterArguments(
        pose=x[FilterIn.POSE],
        nominal=x[FilterIn.NOMINAL],
        last=x[FilterIn.LAST],
        span=x[FilterIn.SPAN],
        sensed=sensed,
        shared=x[FilterIn.SHARED],
        params=x[FilterIn.PARAMS],
        headings=Headings(x[FilterIn.POSE_TRIG], x[FilterIn.NEIGHBOUR_TRIG]),
    )
    return x, arguments


def filter_kernel() -> ca.Function:
    """The filter, its programs' candidates evaluated in loops (:class:`Staged`)."""
    x, arguments = _filter_inputs()
    staged = Staged()
    command, status = safety_filter(arguments, staging=staged)
    inputs = list(x.values())
    names = ([label(s) for s in inputs], [FilterOut.COMMAND.label, FilterOut.STATUS.label])
    return staged_function(
        "formation_kernel_filter", inputs, [command, status], staged, names, OPTIONS
    )


def inline_filter_kernel() -> ca.Function:
    """The filter written out in one expression: what the staged kernel computes."""
    x, arguments = _filter_inputs()
    command, status = safety_filter(arguments)
    outputs = {FilterOut.COMMAND.label: command, FilterOut.STATUS.label: status}
    return named("formation_kernel_filter_inline", list(x.values()), outputs)


def screen_kernel(*, obstacles: bool = True, neighbours: int = NEIGHBOURS) -> ca.Function:
    """The filter's fast path: its command where the nominal is safe as it is; without
    ``obstacles`` for where no obstacle row and at most the first ``neighbours`` rows are
    used (it leaves the rest out)."""
    x, arguments = _filter_inputs()
    command, status, safe = screened(arguments, obstacles=obstacles, neighbours=neighbours)
    outputs = {
        ScreenOut.COMMAND.label: command,
        ScreenOut.STATUS.label: status,
        ScreenOut.SAFE.label: safe,
    }
    name = "formation_kernel_screen" if obstacles else f"formation_kernel_screen_clear_{neighbours}"
    return named(name, list(x.values()), outputs)


def clearance_kernel() -> ca.Function:
    """The filter's castor clearance from one obstacle."""
    x = declared(ClearanceIn)
    gap = clearance(x[ClearanceIn.POSE], x[ClearanceIn.OBSTACLE], x[ClearanceIn.PARAMS])
    return named("formation_kernel_clearance", list(x.values()), {ClearanceOut.GAP.label: gap})

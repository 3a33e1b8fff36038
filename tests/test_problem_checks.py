"""The planner's problem, its mesh and its obstacles check their own numbers, as the
controller's objects do: before, a NaN duration, a horizon of 1e6 s, a start at 1e8 m and a
v_min of 1e6 m/s each kept Fatrop iterating for minutes, deaf to interrupts; a NaN or infinite
start or goal failed inside CasADi ("Ill-posed problem detected"), a mesh of 0 intervals or
10 points an interval failed inside CasADi's collocation, a wall at 1e8 m asked for 30 GB, and
a disc at NaN planned."""

import math

import numpy as np
import pytest

from formation.control import Disc
from formation.control.model.obstacles import Wall
from formation.control.model.validation import FieldError
from formation.planner import Mesh, PlanningProblem

NAN, INF = math.nan, math.inf


def _problem(**changes: object) -> PlanningProblem:
    base: dict[str, object] = dict(start=(0.0, 0.0, 0.0), goal=(5.0, 0.0, 0.0), duration=10.0)
    return PlanningProblem(**(base | changes))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("start", (NAN, 0.0, 0.0)),
        ("start", (0.0, 0.0)),
        ("start", ("0", 0.0, 0.0)),
        ("start", (True, False, 0.0)),
        ("goal", (5.0, INF, 0.0)),
        ("duration", NAN),
        ("duration", 0.0),
        ("duration", INF),
        ("duration", 1e6),
        ("start", (1e8, 0.0, 0.0)),
        ("goal", (5.0, 0.0, 1e300)),
        ("v_min", 1e6),
        ("v_max", 1e5),
        ("robot_radius", -0.1),
        ("margin", NAN),
        ("time_weight", -1.0),
        ("v_min", NAN),
        ("v_min", INF),
        ("v_max", NAN),
        ("v_max", 0.0),
        ("w_max", NAN),
        ("w_max", -1.0),
        ("cost", "fuel"),
        ("mesh", 50),
        ("obstacles", ((1.0, 1.0, 0.5),)),
        ("duration", True),
        ("duration", "10"),
        ("duration", np.array(10.0)),
        ("v_max", np.array(1.0)),
        ("margin", None),
        ("free_time", "no"),
    ],
)
def test_a_problem_refuses_a_number_out_of_range_naming_its_field(field, value):
    with pytest.raises(FieldError) as refused:
        _problem(**{field: value})
    assert refused.value.field == field


def test_unbounded_speeds_and_reversing_are_still_problems():
    _problem(v_max=INF, w_max=INF)
    _problem(v_min=-INF, v_max=1.0)
    _problem(v_min=-1.5, v_max=1.5, w_max=2.0)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        (dict(intervals=0), "intervals"),
        (dict(intervals=2.5), "intervals"),
        (dict(intervals=True), "intervals"),
        (dict(degree=0), "degree"),
        (dict(degree=10), "degree"),
        (dict(intervals=2001), "intervals"),
        (dict(points="chebyshev"), "points"),
    ],
)
def test_a_mesh_refuses_what_collocation_cannot_take(changes, field):
    with pytest.raises(FieldError) as refused:
        Mesh(**changes)  # type: ignore[arg-type]
    assert refused.value.field == field


def test_a_mesh_takes_numpy_whole_numbers():
    assert Mesh(np.int64(12), np.int32(4)).intervals == 12


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Disc((NAN, 1.0), 0.5), "center"),
        (lambda: Disc((1.0, 1.0), 0.5, (INF, 0.0)), "velocity"),
        (lambda: Wall((0.0, NAN), (1.0, 1.0)), "center"),
        (lambda: Wall((0.0, 0.0), (1.0, 1.0), NAN), "angle"),
        (lambda: Wall((0.0, 0.0), (INF, 1.0)), "size"),
        (lambda: Wall((2.5, 1e8), (1.0, 1.0)), "center"),
        (lambda: Disc((1.0, 1.0), 1e7), "radius"),
    ],
)
def test_obstacles_refuse_positions_that_are_not_numbers(make, field):
    with pytest.raises(FieldError) as refused:
        make()
    assert refused.value.field == field

"""The NLP solvers the planner uses and their options: Fatrop, which exploits the stage
structure of the transcription (a Riccati recursion over the stages), and Ipopt, which solves
any NLP. A free final time couples every stage, so Ipopt takes those, and it takes over where
Fatrop fails (:data:`FATROP_MAX_ITERATIONS`)."""

import functools
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from formation.planner.problem import PlanningProblem

if TYPE_CHECKING:
    from formation.planner.transcription import Stages


class Solver(Enum):
    FATROP = "fatrop"
    IPOPT = "ipopt"


FATROP_MAX_ITERATIONS = 100
"""Iterations before Fatrop gives up and Ipopt takes over. Fatrop takes 6–40 on the problems
of ``tests/test_solvers.py`` where it converges; where it does not, it crawls at the optimum's
primal point with the dual infeasibility near 7e-6 (the 20-interval disc problem: 1,000
iterations at its cost to 1e-9, regularizing the Hessian by about 1 at each, as a disc
constraint's curvature makes a stage's Hessian indefinite)."""
HANDOVER_VIOLATION = 1e-6
"""The constraint violation under which Ipopt starts from Fatrop's last iterate, warm, rather
than from the planner's guess."""
WARM_MU = 1e-5
"""The barrier parameter a warm start begins with: near the previous solution's, not Ipopt's
default 0.1, which would push the iterate back into the interior."""
CLEAR_MU = 1e-7
"""Fatrop's initial barrier parameter for a warm start clear of every disc (:data:`CLEAR_M`).
Measured on crossing_turn's and crossing_walk's re-solves: such re-solves took 25 % fewer
iterations than from :data:`WARM_MU` (3 rather than 5 on crossing_turn's straight runs), those
near a disc 11 % more (Fatrop reads no multipliers from CasADi, only the primal start)."""
WARM_TOLERANCE = 1e-4
"""Fatrop's tolerance on a warm re-solve's optimality error (primal and dual infeasibility
and complementarity, scaled; its default 1e-8 stays on cold solves). A re-solve's plan is in
force until the next, its clearance and limits checked exactly after the solve (tightened and
re-solved where they fail), so the last digits buy nothing: measured on 680 warm re-solves of
crossing_walk (10, 5 and 2 Hz), 49 % fewer iterations than at 1e-8 and 23 % fewer than at
1e-5, the costs within 1.8e-5 relative, the constraints within 7e-6 and the plans within
1.2 mm of the optimum's (1e-5: 1.6e-6, 6e-7 and 0.07 mm); over 5 seeds of the Monte-Carlo at
every rate, 5 % less CPU time than at 1e-5 (15 % at 10 Hz)."""
CLEAR_M = 0.1
"""m: a warm start whose leader and followers' places keep this far beyond every grown disc at
each of its positions over the horizon is clear of them (:data:`CLEAR_MU`)."""
INSIDE_M = 0.2
"""m: a warm start whose leader or a follower's place reaches this far into a grown disc at one
of its positions is inside it (:data:`INSIDE_MU`): the disc's prediction has moved onto the
plan in force."""
INSIDE_MU = 0.1
"""Fatrop's initial barrier parameter for a warm start inside a disc (:data:`INSIDE_M`): its
default, a cold solve's. From :data:`WARM_MU` the slacks of the violated rows start small and
the steps to them are cut short, hundreds of times: measured on crossing_walk's warm re-solves
(5 seeds at 1, 2, 5 and 10 Hz), the 93 starts at least 0.2 m inside took 4,906 iterations
from 1e-5 and 13 failed (Ipopt taking over, at 60–150 ms each), from 0.1 2,428 and one
failed; from 0.1 the 117 starts 0.1–0.2 m inside took 25 % more, those less inside 40–120 %."""


class Start(Enum):
    """Where a warm start lies among the discs, which sets Fatrop's initial barrier
    parameter (:func:`initial_mu`)."""

    NEAR = "near"
    CLEAR = "clear"
    INSIDE = "inside"


def initial_mu(start: Start) -> float:
    match start:
        case Start.CLEAR:
            return CLEAR_MU
        case Start.INSIDE:
            return INSIDE_MU
        case _:
            return WARM_MU


def least_gap(
    problem: PlanningProblem,
    poses: NDArray[np.float64],
    times: NDArray[np.float64],
    places: tuple[tuple[float, float], ...] = (),
) -> float:
    """The least gap (m) between every grown disc of ``problem`` and the leader at ``poses``
    (P, 3), at ``times`` (P,), and the ``places`` in its frame (inf without discs)."""
    least = np.inf
    if not problem.obstacles:
        return least
    offsets = _offsets(places)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x = poses[None, :, 0] + offsets[:, :1] * c - offsets[:, 1:] * s
    y = poses[None, :, 1] + offsets[:, :1] * s + offsets[:, 1:] * c
    for o in problem.obstacles:
        centre = o.center_at(times)
        gap = np.hypot(x - centre[:, 0], y - centre[:, 1]).min() - problem.grown_radius(o)
        least = min(least, float(gap))
    return least


def start_among(
    problem: PlanningProblem,
    poses: NDArray[np.float64],
    times: NDArray[np.float64],
    places: tuple[tuple[float, float], ...] = (),
) -> Start:
    """Where the start of the leader at ``poses`` (P, 3), at ``times`` (P,), with ``places``
    (in its frame) lies among the discs of ``problem`` (:func:`least_gap`); near them with
    walls, whose gaps are not measured here."""
    if problem.walls:
        return Start.NEAR
    gap = least_gap(problem, poses, times, places)
    if gap > CLEAR_M:
        return Start.CLEAR
    return Start.INSIDE if gap <= -INSIDE_M else Start.NEAR


@functools.cache
def _offsets(places: tuple[tuple[float, float], ...]) -> NDArray[np.float64]:
    """The leader's own position and ``places``, ``(1 + places, 2)`` (read-only)."""
    offsets = np.array([(0.0, 0.0), *places])
    offsets.flags.writeable = False
    return offsets


def fatrop_options(
    stages: "Stages",
    equality: NDArray[np.bool_],
    verbose: bool = False,
    *,
    warm: bool = False,
    log: bool = False,
    start: Start = Start.NEAR,
    resolve: bool = False,
) -> dict[str, Any]:
    """``nlpsol`` options for Fatrop on a transcription of ``stages`` whose constraint rows
    ``equality`` are equalities; ``warm`` starts from a previous solution (``start``: where it
    lies among the discs, :func:`initial_mu`); ``resolve``: a cold start for a re-solve (a
    probe from a guess), which stops at :data:`WARM_TOLERANCE` as a warm one does; ``log``
    prints the iterations (``verbose`` does too, and the timings)."""
    fatrop: dict[str, Any] = {
        "print_level": 5 if verbose or log else 0,
        "max_iter": FATROP_MAX_ITERATIONS,
    }
    if warm:
        fatrop["mu_init"] = initial_mu(start)
    if warm or resolve:
        fatrop["tolerance"] = WARM_TOLERANCE
    return {
        "structure_detection": "manual",
        "N": stages.count,
        "nx": stages.nx,
        "nu": stages.nu,
        "ng": stages.ng,
        "equality": [bool(e) for e in equality],
        "fatrop": fatrop,
        "print_time": verbose,
    }

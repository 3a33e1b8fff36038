"""The safety filter's fast path: where its screen kernel says the nominal command is safe as
it is, its command and status are the full filter's bit for bit, and it says so exactly where
the full filter keeps the nominal. The compiled controller runs the full filter only where the
screen fails, so these are what keep the C and the VM (which runs the full filter) equal."""

import itertools

import casadi as ca
import numpy as np

from formation.control.engine.filter_kernels import inline_filter_kernel, trig_of
from formation.control.engine.kernels import KernelSet
from formation.control.engine.source import _generated
from formation.control.laws.barrier import (
    FILTER_PARAMS,
    NEIGHBOUR,
    NEIGHBOURS,
    OBSTACLES,
    FilterParam,
    Neighbour,
    Status,
)
from formation.control.laws.slots import NO_COMMAND, OBSTACLE, SHARED, Obstacle, Shared


def _inputs(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """A robot among random neighbours and discs, close enough that the filter often acts."""
    pose = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    nominal = rng.uniform([-0.3, -2.0], [0.8, 2.0])
    last = nominal + rng.normal(scale=0.05, size=2) if rng.random() < 0.8 else [NO_COMMAND] * 2
    rows = np.zeros((NEIGHBOURS, NEIGHBOUR))
    for k in range(rng.integers(0, NEIGHBOURS + 1)):
        rows[k, :2] = rng.uniform(-1.2, 1.2, 2)
        rows[k, 2] = rng.uniform(-np.pi, np.pi)
        rows[k, 3:5] = rng.uniform([-0.3, -1.0], [0.6, 1.0])
        rows[k, Neighbour.USED] = 1
    now, used = np.zeros((OBSTACLES, OBSTACLE)), np.zeros(OBSTACLES)
    for k in range(rng.integers(0, OBSTACLES + 1)):
        now[k, Obstacle.X : Obstacle.Y + 1] = rng.uniform(-1.5, 1.5, 2)
        now[k, Obstacle.RADIUS] = rng.uniform(0.05, 0.4)
        used[k] = 1
    before = now.copy()
    before[:, :2] += rng.normal(scale=0.01, size=(OBSTACLES, 2))
    shared = np.zeros(SHARED)
    shared[Shared.V_MAX], shared[Shared.W_MAX], shared[Shared.V_MIN] = 0.6, 1.5, -0.6
    shared[Shared.A_MAX], shared[Shared.ALPHA_MAX], shared[Shared.RADIUS] = 2.0, 8.0, 0.15
    params = np.zeros(FILTER_PARAMS)
    params[FilterParam.ENABLED], params[FilterParam.MARGIN] = 1.0, 0.05
    params[FilterParam.GAIN], params[FilterParam.PROJECTION] = 4.0, 0.05
    params[FilterParam.RANGE], params[FilterParam.TURN] = 1e300, 0.3
    span = 0.02
    ahead = (pose, nominal, np.asarray(last), span, rows.ravel(), now.ravel(), before.ravel())
    return (*ahead, used, span, shared, params, *trig_of(pose, rows.ravel()))


def test_the_screen_is_the_filter_where_it_passes_and_fails_exactly_where_the_filter_acts():
    kernels = KernelSet()
    rng = np.random.default_rng(11)
    passed = acted = 0
    for _ in range(1500):
        args = _inputs(rng)
        command, status = (np.asarray(x).ravel() for x in kernels.filter(*args))
        quick, quick_status, safe = (np.asarray(x).ravel() for x in kernels.screen(*args))
        assert safe[0] in (0.0, 1.0)
        if safe[0] == 1:
            passed += 1
            assert np.array_equal(quick, command) and quick_status[0] == status[0]
            assert status[0] in (Status.NOMINAL, Status.CHANGED)
        else:
            acted += 1
            # Not safe as it is: the full filter changed the command or found none.
            assert not np.array_equal(command, quick) or status[0] == Status.BRAKING
    assert passed > 300 and acted > 300, (passed, acted)


def test_the_screen_leaves_out_most_of_the_filters_work():
    kernels = KernelSet()
    assert kernels.screen.n_instructions() * 10 < inline_filter_kernel().n_instructions()


def test_the_compiled_filters_loops_compute_what_its_one_expression_does():
    """The kernel evaluates its programs' candidates in loops (CasADi maps and folds); the same
    filter written out as one expression gives the same command and status, bit for bit, where
    it keeps, changes and falls back."""
    staged, inline = KernelSet().filter, inline_filter_kernel()
    rng = np.random.default_rng(5)
    seen: set[float] = set()
    for _ in range(1500):
        args = _inputs(rng)
        command, status = (np.asarray(x).ravel() for x in staged(*args))
        written, written_status = (np.asarray(x).ravel() for x in inline(*args))
        assert np.array_equal(command, written) and status[0] == written_status[0]
        seen.add(float(status[0]))
    assert seen == {Status.NOMINAL, Status.CHANGED, Status.BRAKING}
    # Its C is under half the one expression's (the candidates' generation is written out).
    assert 2 * len(_generated([staged], "double", "f_")) < len(_generated([inline], "double", "f_"))


def test_without_obstacle_rows_the_clear_screens_are_the_screen_bit_for_bit():
    """The controller runs a screen without obstacle rows where none is used, of the
    neighbour rows used (at least one): there it gives the screen's command, status and
    verdict bit for bit, safe or not, as does each clear screen of more rows."""
    kernels = KernelSet()
    rng = np.random.default_rng(23)
    verdicts: set[tuple[int, float]] = set()
    for _ in range(3000):
        args = list(_inputs(rng))
        args[7] = np.zeros(OBSTACLES)  # USED: no obstacle row in use
        rows = np.asarray(args[4]).reshape(NEIGHBOURS, NEIGHBOUR)
        in_use = int(rows[:, Neighbour.USED].sum())
        general = [np.asarray(x).ravel() for x in kernels.screen(*args)]
        for clear in kernels.clear_screens[max(in_use, 1) - 1 :]:
            for a, b in zip(general, (np.asarray(x).ravel() for x in clear(*args)), strict=True):
                assert a.tobytes() == b.tobytes()
        verdicts.add((in_use, float(general[2][0])))
    assert {(k, v) for k in range(1, NEIGHBOURS + 1) for v in (0.0, 1.0)} <= verdicts


def test_the_clear_screen_differs_where_an_obstacle_row_is_used():
    """Where an obstacle row is used the clear screen would miss it: the general one, which
    the controller runs there, finds the command unsafe where the clear one does not."""
    kernels = KernelSet()
    rng = np.random.default_rng(29)
    missed = 0
    for _ in range(1000):
        args = _inputs(rng)
        if (
            args[7][0] == 1
            and kernels.screen(*args)[2] == 0
            and kernels.clear_screens[-1](*args)[2] == 1
        ):
            missed += 1
    assert missed > 10


def _ops(f: ca.Function) -> list[int]:
    return [f.instruction_id(k) for k in range(f.n_instructions())]


def test_the_screens_take_the_headings_and_the_clear_one_is_cheaper():
    """The robots' headings' cos and sin are inputs (the driver computes each once a stage):
    the screen computes only the obstacles' angles', the clear screen no trig at all and
    no escape lead's acos."""
    kernels = KernelSet()
    general = _ops(kernels.screen)
    clear = [_ops(f) for f in kernels.clear_screens]
    assert general.count(ca.OP_COS) == general.count(ca.OP_SIN) == OBSTACLES
    assert not {ca.OP_COS, ca.OP_SIN, ca.OP_ACOS} & set(clear[-1])
    assert 3 * len(clear[-1]) < 2 * len(general)
    assert all(len(fewer) < len(more) for fewer, more in itertools.pairwise(clear))


def test_for_a_command_that_is_not_finite_the_clear_screens_are_not_the_screen():
    """An infinite command fails unused rows too (inf times 0 is not a number): the screen
    says so where a clear one, without those rows, may not, so the controller takes a clear
    screen only for a finite command."""
    kernels = KernelSet()
    rng = np.random.default_rng(31)
    differ = 0
    for _ in range(200):
        args = list(_inputs(rng))
        args[7] = np.zeros(OBSTACLES)
        args[1] = np.array([np.inf, rng.choice([0.0, np.inf])])
        args[2] = np.array([NO_COMMAND, NO_COMMAND])  # none applied: the nominal as it is
        general = [np.asarray(x).ravel() for x in kernels.screen(*args)]
        clear = [np.asarray(x).ravel() for x in kernels.clear_screens[0](*args)]
        differ += any(a.tobytes() != b.tobytes() for a, b in zip(general, clear, strict=True))
    assert differ > 20


def test_the_clear_screens_are_the_screen_for_moderate_commands_and_may_not_be_beyond():
    """The controller takes a clear screen only for a nominal and a last command of at most
    1e290 a component (``formation_moderate``): the command tested lies between them, and an
    unused row meets it. At 1e306 (finite, no acceleration limit) an unused row's product
    reaches its bound and the clear screens may disagree with the screen (they did in C: the
    VM, which runs the full filter, gave another command)."""
    kernels = KernelSet()
    rng = np.random.default_rng(37)
    differ = 0
    for size in (1e6, 1e100, 1e200, 1e290, 1e306):
        for _ in range(100):
            args = list(_inputs(rng))
            args[7] = np.zeros(OBSTACLES)
            args[1] = rng.choice([-1.0, 1.0], 2) * size * rng.uniform(0.5, 1.0, 2)
            if rng.random() < 0.5:
                args[2] = np.asarray(args[1]) * rng.uniform(0.5, 1.0, 2)
            shared = np.array(args[9])
            shared[[Shared.V_MAX, Shared.W_MAX, Shared.A_MAX, Shared.ALPHA_MAX]] = 1e300
            shared[Shared.V_MIN] = -1e300
            args[9] = shared
            general = [np.asarray(x).ravel() for x in kernels.screen(*args)]
            in_use = int(
                np.asarray(args[4]).reshape(NEIGHBOURS, NEIGHBOUR)[:, Neighbour.USED].sum()
            )
            for clear in kernels.clear_screens[max(in_use, 1) - 1 :]:
                same = all(
                    a.tobytes() == b.tobytes()
                    for a, b in zip(
                        general, (np.asarray(x).ravel() for x in clear(*args)), strict=True
                    )
                )
                if size <= 1e290:
                    assert same, size
                differ += not same
    assert differ > 20

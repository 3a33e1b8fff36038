"""The NLP's functions for Fatrop and Ipopt built from one stage's derivatives, compiled to C.

The Lagrangian's Hessian is block diagonal by stage (a stage's rows and cost depend on its own
unknowns, and on the next start only linearly) and its constraints' Jacobian is a stage's
Jacobian per stage beside an identity, so both are one stage's derivatives, taken once
symbolically and applied to every stage (CasADi's ``map``: a loop in C, whose code does not
grow with the stages), their nonzeros laid where the whole NLP's sparsity puts them. The
values are the whole NLP's, bit for bit (``tests/test_compiled.py``); the 50-interval disc
problem's Hessian costs 0.03 ms a call compiled, 0.4 ms in CasADi's virtual machine.

The C is compiled once per machine into the project's compile cache, keyed by its text, and
loaded only after the cache's checks (:func:`~formation.control.engine.compiler.build_shared`),
from the descriptor it was checked on, which stays open. The solver is made from that
descriptor (CasADi's ``nlpsol`` of ``/proc/self/fd/N``, with CasADi's own search path emptied
for the call, :func:`~formation.planner.builds.build`): no file is opened by its name after
the check. Where the system shows no descriptors, nothing is loaded into the solver: it runs
on CasADi's own functions. A free final time couples every stage, so only fixed horizons are
staged."""

import casadi as ca
import numpy as np

from formation.control.engine.compiler import Build, build_shared
from formation.planner.solvers import Solver
from formation.planner.transcription import Transcription

FLAGS = ("-O1", "-fPIC", "-shared", "-std=c99")
"""Measured on the 50-interval disc problem: -O1 compiles in half the time of -O2 (1.2 s
against 2.3 s), for solves as fast."""
ORACLE = ("nlp", "nlp_f", "nlp_g", "nlp_grad_f", "nlp_grad", "nlp_jac_g", "nlp_hess_l")
"""The functions ``nlpsol`` reads from a library, by their names."""


def stageable(tr: Transcription) -> bool:
    """Whether ``tr``'s NLP is its stages' alone (a subclass adds its rows to the stages, not
    to the whole NLP) and its horizon fixed."""
    return type(tr)._build is Transcription._build and tr.time_index is None


def oracle(tr: Transcription, which: Solver) -> list[ca.Function]:
    """The functions of :data:`ORACLE`, with the inputs and outputs ``nlpsol`` gives them for
    ``which`` (Ipopt reads the objective with its gradient, and the Hessian's upper triangle
    alone), of ``tr``'s NLP (:func:`stageable`)."""
    if not stageable(tr):
        raise ValueError("only a fixed-horizon NLP of its stages alone is staged")
    n, nx, rows = tr.structure.intervals, tr.structure.model.states, tr.stage.rows
    values, jacobians, hessians, jacobian, hessian = _stage_functions(tr, which)
    x, p = ca.MX.sym("x", tr.size), ca.MX.sym("p", tr.n_params)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.lbg.size)
    args = _stage_arguments(tr, x, p)
    costs, g_columns = values(*args)
    f, g = ca.sum2(costs), ca.vec(g_columns)
    by_stage = ca.reshape(lam_g, rows, n)
    entering = ca.horzcat(ca.MX(nx, 1), by_stage[:nx, :-1])
    gradients, blocks = hessians(*args, ca.repmat(lam_f, 1, n), by_stage, entering)
    grad_x = ca.vertcat(ca.vec(gradients), by_stage[:nx, -1])
    hess = ca.MX(ca.diagcat(*[hessian] * n, ca.Sparsity(nx, nx)), ca.vec(blocks))
    jac = _jacobian(tr, jacobian, ca.vec(jacobians(*args)))
    grad_p = ca.densify(ca.gradient(lam_f * f + ca.dot(lam_g, g), p))
    grad_f = ca.gradient(f, x)
    ipopt = which is Solver.IPOPT
    primal, dual = ([x, p], ["x", "p"]), ([x, p, lam_f, lam_g], ["x", "p", "lam_f", "lam_g"])
    made = [
        ("nlp", primal, {"f": f, "g": g}),
        ("nlp_f", primal, {"f": f}),
        ("nlp_g", primal, {"g": g}),
        ("nlp_grad_f", primal, {"f": f, "grad_f_x": grad_f} if ipopt else {"grad_f_x": grad_f}),
        ("nlp_grad", dual, {"f": f, "g": g, "grad_gamma_x": grad_x, "grad_gamma_p": grad_p}),
        ("nlp_jac_g", primal, {"g": g, "jac_g_x": jac}),
        (
            "nlp_hess_l",
            dual,
            {"triu_hess_gamma_x_x": hess}
            if ipopt
            else {"grad_gamma_x": grad_x, "hess_gamma_x_x": hess},
        ),
    ]
    return [
        ca.Function(name, inputs, list(outputs.values()), names, list(outputs))
        for name, (inputs, names), outputs in made
    ]


def _stage_functions(
    tr: Transcription, which: Solver
) -> tuple[ca.Function, ca.Function, ca.Function, ca.Sparsity, ca.Sparsity]:
    """One stage's ``(cost, rows)``, the nonzeros of its rows' Jacobian, and its Lagrangian's
    gradient and the nonzeros of its Hessian (the upper triangle for Ipopt) in its unknowns,
    each mapped over the stages; and the Jacobian's and the Hessian's sparsity. The gradient
    counts the multipliers of the continuity into the stage's start (``into``)."""
    stage, nx = tr.stage, tr.structure.model.states
    f = stage.function
    given = [f.sx_in(i) for i in range(f.n_in())]
    z = given[0]
    cost, rows = f(*given)
    lam_f, lam, into = ca.SX.sym("lam_f"), ca.SX.sym("lam", stage.rows), ca.SX.sym("into", nx)
    hessian, gradient = ca.hessian(lam_f * cost + ca.dot(lam, rows), z)
    if which is Solver.IPOPT:
        hessian = ca.triu(hessian)
    gradient += ca.vertcat(into, ca.SX(z.numel() - nx, 1))
    jacobian = ca.jacobian(rows, z)
    n = tr.structure.intervals
    values = ca.Function("stage_values", given, [cost, rows]).map(n)
    jacobians = ca.Function("stage_jac", given, [_nonzeros(jacobian)]).map(n)
    duals = [lam_f, lam, into]
    hessians = ca.Function("stage_hess", given + duals, [gradient, _nonzeros(hessian)]).map(n)
    return values, jacobians, hessians, jacobian.sparsity(), hessian.sparsity()


def _stage_arguments(tr: Transcription, x: ca.MX, p: ca.MX) -> list[ca.MX]:
    """The stage function's inputs, a column per stage, from the NLP's ``x`` and ``p``."""
    s, n = tr.structure, tr.structure.intervals
    nexts = np.concatenate([tr.node_index[1:n].T, tr.node_index[n][:, None]], axis=1)
    per = s.degree + 1
    planes = tr.plane_index.reshape(s.walls, n, per, 3).transpose(1, 2, 0, 3).reshape(n, -1).T
    step = p[0] / n
    return [
        _take(x, tr.stage_index.T),
        _take(x, nexts),
        step * ca.DM(np.arange(n, dtype=float)).T,
        ca.repmat(step, 1, n),
        ca.repmat(p[: tr.stage.shared], 1, n),
        _take(p, planes),
    ]


def _nonzeros(matrix: ca.SX) -> ca.SX:
    column: ca.SX = matrix.nz[:]
    return column


def _take(vector: ca.MX, index: np.ndarray) -> ca.MX:
    """The entries of ``vector`` at ``index`` (rows, columns), as a matrix of that shape."""
    rows, columns = index.shape
    flat = [int(i) for i in index.ravel(order="F")]
    return ca.reshape(vector[flat], rows, columns) if flat else ca.MX(rows, columns)


def _jacobian(tr: Transcription, stage: ca.Sparsity, values: ca.MX) -> ca.MX:
    """The constraints' Jacobian from each stage's nonzeros ``values`` (stage by stage, a
    stage's in the order of its ``stage`` sparsity) and the continuity's identity blocks on
    the next start, in the whole NLP's sparsity."""
    n, nx, ng = tr.structure.intervals, tr.structure.model.states, tr.stage.rows
    local_rows, local_columns = (np.asarray(v) for v in stage.get_triplet())
    index = tr.stage_index
    rows = [k * ng + local_rows for k in range(n)]
    columns = [index[k][local_columns] for k in range(n)]
    nexts = np.concatenate([tr.node_index[1:n], tr.node_index[n][None, :]])
    rows += [k * ng + np.arange(nx) for k in range(n)]
    columns += [nexts[k] for k in range(n)]
    row, column = np.concatenate(rows), np.concatenate(columns)
    order = np.lexsort((row, column))
    pattern = ca.Sparsity.triplet(tr.lbg.size, tr.size, row[order].tolist(), column[order].tolist())
    every = ca.vertcat(values, ca.DM.ones(n * nx))
    return ca.MX(pattern, every[order.tolist()])


def source(tr: Transcription, which: Solver) -> str:
    """The C of :func:`oracle`."""
    generator = ca.CodeGenerator("planner.c", {"with_header": False})
    for function in oracle(tr, which):
        generator.add(function)
    return str(generator.dump())


def library(tr: Transcription, which: Solver) -> Build:
    """The compiled :func:`oracle` of ``tr`` for ``which``, from the cache or compiled into
    it, verified and loaded (raises :class:`~formation.control.engine.compiler.CompilerError`
    when it cannot be built)."""
    return build_shared(source(tr, which), "planner", FLAGS, symbols=ORACLE)

"""The NLP's functions built from one stage's derivatives (planner.compiled) against CasADi's
of the whole NLP: the same values bit for bit, the same sparsity, the same plans; and the
solver on CasADi's own functions where nothing can be compiled."""

import dataclasses
import functools
import os
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from formation.control import Disc
from formation.control.engine import entry
from formation.control.engine.compiler import CompilerError
from formation.planner import Mesh, Planner, PlanningProblem, Solver, builds, compiled
from formation.planner.footprint import Footprint, FootprintRecipe
from formation.planner.ipopt import ipopt_options
from formation.planner.models import DYNAMIC, KINEMATIC
from formation.planner.solvers import fatrop_options
from formation.planner.transcription import Structure, Transcription


def _disc(intervals: int = 12, dx: float = 0.0, cost: str = "velocity") -> PlanningProblem:
    return PlanningProblem(
        (0.0, 0.0, 0.0), (8.0, 0.0, 0.0), 10.0, (Disc((4.0 + dx, 0.1), 1.0),), 0.3,
        v_min=-1.5, v_max=1.5, w_max=2.0, cost=cost, mesh=Mesh(intervals),
    )  # fmt: skip


PLACES = Footprint(((-1.0, 0.6), (-1.0, -0.6)))
RECIPES = [
    Structure(KINEMATIC, 5, 3, "legendre", 1, False, 0),
    Structure(KINEMATIC, 4, 2, "radau", 2, False, 2),
    Structure(DYNAMIC, 3, 3, "legendre", 1, False, 1),
    Structure(DYNAMIC, 1, 3, "radau", 0, False, 0),
    FootprintRecipe(Structure(KINEMATIC, 4, 3, "legendre", 2, False, 1), PLACES),
    FootprintRecipe(Structure(DYNAMIC, 3, 3, "legendre", 1, False, 0), PLACES),
]


def _whole(tr: Transcription, which: Solver) -> ca.Function:
    """The solver on CasADi's functions of the whole NLP."""
    if which is Solver.FATROP:
        return ca.nlpsol("whole", "fatrop", tr.nlp, fatrop_options(tr.stages, tr.equality))
    return ca.nlpsol("whole", "ipopt", tr.nlp, ipopt_options())


@pytest.mark.parametrize("which", list(Solver))
@pytest.mark.parametrize("recipe", RECIPES, ids=str)
def test_the_staged_functions_are_the_whole_nlps_bit_for_bit(recipe, which):
    """At random unknowns, parameters and multipliers, each of the functions the solver reads
    gives what CasADi derives from the whole NLP, to the last bit, in the same sparsity
    (``grad_gamma_p``, read once after the solve, to rounding); a footprint's rows too."""
    tr = recipe.transcribe()
    whole = _whole(tr, which)
    rng = np.random.default_rng(7)
    x, p = rng.normal(size=tr.size), rng.normal(size=tr.n_params)
    p[0] = 4.0
    lam_f, lam_g = np.array([1.3]), rng.normal(size=tr.lbg.size)
    for function in compiled.oracle(tr, which):
        reference = whole.oracle() if function.name() == "nlp" else whole.get_function(
            function.name()
        )  # fmt: skip
        given = [x, p, lam_f, lam_g][: function.n_in()]
        for i, (ours, theirs) in enumerate(
            zip(function.call(given), reference.call(given), strict=True)
        ):
            if function.name_out(i) == "grad_gamma_p":
                assert np.allclose(np.asarray(ours), np.asarray(ca.densify(theirs)), atol=1e-12)
                continue
            assert ours.sparsity() == theirs.sparsity(), (function.name(), function.name_out(i))
            assert np.array_equal(np.asarray(ours.nonzeros()), np.asarray(theirs.nonzeros()))


class _Appended(Transcription):
    """Rows appended to the whole NLP, not to its stages."""

    def _build(self):
        nlp, lbg, ubg = super()._build()
        return {**nlp, "g": ca.vertcat(nlp["g"], nlp["x"][0])}, np.append(lbg, 0), np.append(ubg, 1)


def test_only_a_fixed_horizon_nlp_of_its_stages_alone_is_staged():
    fixed = Structure.of(_disc())
    free = Structure(KINEMATIC, 5, 3, "legendre", 1, True, 0)
    assert compiled.stageable(Transcription(fixed))
    assert compiled.stageable(FootprintRecipe(fixed, PLACES).transcribe())
    assert not compiled.stageable(Transcription(free))
    assert not compiled.stageable(_Appended(fixed))
    for refused in (Transcription(free), _Appended(fixed)):
        with pytest.raises(ValueError, match="fixed-horizon"):
            compiled.oracle(refused, Solver.FATROP)


def _arguments(planner: Planner, problem: PlanningProblem) -> dict[str, np.ndarray]:
    tr = planner.transcription
    lbx, ubx = tr.bounds(problem)
    lbg, ubg = tr.constraint_bounds(problem)
    guess, _ = planner._guess(problem)
    return dict(x0=guess, p=tr.params(problem), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)


@pytest.mark.parametrize("which", list(Solver))
@pytest.mark.parametrize("cost", ["velocity", "effort"])
def test_the_solvers_solve_alike_on_the_compiled_functions_and_on_casadis(cost, which):
    """Cold, then warm after the disc moved, the same solution to the last bit in the same
    iterations."""
    problem, moved = _disc(cost=cost), _disc(cost=cost, dx=0.05)
    recipe = Structure.of(problem)
    assert builds.library(recipe, which) is not None, "the suite has a C compiler"
    planner = Planner(problem, solver=which)
    found = []
    for staged in (True, False):
        cold, warm = (
            builds.build(recipe, builds.Setting(which, w, compiled=staged)).solver
            for w in (False, True)
        )
        hessian = cold.get_function("nlp_hess_l").class_name()
        assert (hessian == "SXFunction") is not staged
        first = cold(**_arguments(planner, problem))
        again = warm(
            **_arguments(planner, moved)
            | dict(x0=first["x"], lam_x0=first["lam_x"], lam_g0=first["lam_g"])
        )
        found.append(
            [(out, solver.stats()["iter_count"]) for out, solver in ((first, cold), (again, warm))]
        )
    for (ours, count), (theirs, reference) in zip(*found, strict=True):
        assert count == reference
        for key in ("x", "f", "lam_g", "lam_x"):
            assert np.array_equal(np.asarray(ours[key]), np.asarray(theirs[key])), key


def test_without_a_compiler_fatrop_runs_on_casadis_functions(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-anywhere")
    monkeypatch.setattr(builds, "library", functools.lru_cache(builds.library.__wrapped__))
    recipe = Structure.of(_disc(7))
    with pytest.raises(CompilerError):
        compiled.library(Transcription(recipe), Solver.FATROP)
    builds.fell_back.cache_clear()
    with pytest.warns(builds.CompiledFallbackWarning, match="no C compiler found") as said:
        assert builds.library(recipe, Solver.FATROP) is None
        assert builds.library(Structure.of(_disc(8)), Solver.FATROP) is None
    assert len(said) == 1, "one warning, however many structures fall back"
    solver = builds.build(recipe, builds.Setting(Solver.FATROP, False)).solver
    assert solver.get_function("nlp_hess_l").class_name() == "SXFunction"
    planner = Planner(_disc(7), solver=Solver.FATROP)
    assert solver(**_arguments(planner, _disc(7))) is not None
    assert solver.stats()["success"]


PLANT = (
    "#include <stdio.h>\n__attribute__((constructor)) static void planted(void) "
    '{ FILE *f = fopen("%s", "w"); if (f) fclose(f); }\n'
)


def _fresh_library(tmp_path, monkeypatch) -> tuple[Structure, builds.Library]:
    """A recipe whose library is compiled into a cache of the test's own, checked, loaded."""
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(builds, "library", functools.lru_cache(builds.library.__wrapped__))
    recipe = Structure.of(_disc(7))
    found = builds.library(recipe, Solver.FATROP)
    assert found is not None, "the suite has a C compiler and /proc"
    return recipe, found


def _plant(path, marker) -> None:
    """A library at ``path`` whose constructor leaves ``marker``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    source = path.parent / "plant.c"
    source.write_text(PLANT % marker)
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(path), str(source)], check=True)


def _solver_is_compiled(recipe: Structure) -> bool:
    solver = builds.build(recipe, builds.Setting(Solver.FATROP, True)).solver
    return solver.get_function("nlp_hess_l").class_name() != "SXFunction"


@pytest.mark.parametrize("how", ["$CASADIPATH", "GlobalOptions.setCasadiPath"])
def test_a_library_planted_on_casadis_search_path_never_runs(tmp_path, monkeypatch, how):
    """CasADi looks for the name it is handed under its search path first: a library planted
    there in its place is never loaded, the checked one is, and the path is left as it was."""
    recipe, found = _fresh_library(tmp_path, monkeypatch)
    marker, evil = tmp_path / "planted-code-ran", tmp_path / "evil"
    _plant(evil / found.name.lstrip("/"), marker)
    before = ca.GlobalOptions.getCasadiPath()
    if how == "$CASADIPATH":
        monkeypatch.setenv("CASADIPATH", str(evil))
    else:
        monkeypatch.delenv("CASADIPATH", raising=False)
        ca.GlobalOptions.setCasadiPath(str(evil))
    try:
        assert _solver_is_compiled(recipe)
        assert not marker.exists()
        assert ca.GlobalOptions.getCasadiPath() == (before if how == "$CASADIPATH" else str(evil))
        assert os.environ.get("CASADIPATH") == (str(evil) if how == "$CASADIPATH" else None)
    finally:
        ca.GlobalOptions.setCasadiPath(before)


def test_a_library_planted_in_the_working_folder_never_runs(tmp_path, monkeypatch):
    """The cache cleared since the check, and a library planted at ``./<name>``, which CasADi
    tries when the name itself does not open: the checked one, still open, is loaded."""
    recipe, found = _fresh_library(tmp_path, monkeypatch)
    shutil.rmtree(tmp_path / "cache")
    marker, cwd = tmp_path / "planted-code-ran", tmp_path / "cwd"
    _plant(cwd / found.name.lstrip("/"), marker)
    monkeypatch.chdir(cwd)
    assert _solver_is_compiled(recipe)
    assert not marker.exists()


def test_a_descriptor_that_no_longer_holds_the_checked_library_leaves_casadis_functions(
    tmp_path, monkeypatch
):
    """Where the name would open another file than the one checked, nothing is loaded."""
    recipe, found = _fresh_library(tmp_path, monkeypatch)
    other = dataclasses.replace(found, inode=found.inode + 1)
    monkeypatch.setattr(builds, "library", lambda recipe, which: other)
    builds.fell_back.cache_clear()
    with pytest.warns(builds.CompiledFallbackWarning, match="no longer holds"):
        assert not _solver_is_compiled(recipe)


def test_without_descriptors_to_load_from_the_solver_runs_on_casadis_functions(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(entry, "_DESCRIPTORS", tmp_path / "no-proc")
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(builds, "library", functools.lru_cache(builds.library.__wrapped__))
    builds.fell_back.cache_clear()
    recipe = Structure.of(_disc(7))
    with pytest.warns(builds.CompiledFallbackWarning, match="descriptor"):
        assert builds.library(recipe, Solver.FATROP) is None
    assert not _solver_is_compiled(recipe)


def test_a_planner_that_compiles_its_functions_says_so_once(tmp_path, monkeypatch):
    monkeypatch.setenv("FORMATION_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(builds, "library", functools.lru_cache(builds.library.__wrapped__))
    said: list[str] = []
    Planner(_disc(7), solver=Solver.FATROP, progress=said.append)
    Planner(_disc(7), solver=Solver.FATROP, progress=said.append)
    compiles = [line for line in said if line.startswith("compiled the planner's")]
    assert len(compiles) == 1 and compiles[0].endswith(" s"), said
    monkeypatch.setattr(builds, "library", functools.lru_cache(builds.library.__wrapped__))
    said.clear()
    Planner(_disc(7), solver=Solver.FATROP, progress=said.append)
    assert not [line for line in said if line.startswith("compiled")], "a cache hit says nothing"


@pytest.mark.parametrize("cost", ["velocity", "effort"])
def test_a_planner_plans_alike_compiled_or_not(cost):
    """The whole plan (its tightening rounds, clearance and limit checks included) and its
    warm re-solve, to the last bit."""
    plans = []
    for staged in (True, False):
        planner = Planner(_disc(cost=cost), compiled=staged)
        first = planner.solve()
        plans.append((first, planner.solve(_disc(cost=cost, dx=0.05), warm=first)))
    for ours, theirs in zip(*plans, strict=True):
        assert (ours.cost, ours.iterations, ours.solver) == (
            theirs.cost,
            theirs.iterations,
            theirs.solver,
        )
        assert np.array_equal(ours.solution, theirs.solution)

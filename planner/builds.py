"""The NLP of each problem structure and its solvers, built once per process and shared by every
:class:`~formation.planner.solve.Planner` of that structure: building them costs 0.08 s for the
50-interval disc problem where its compiled functions are in the compile cache (the
transcription, their C to key them, the solver made from the library; 1–3 s more to compile
them where they are not), 0.18 s on CasADi's derivatives of the whole NLP, a solve 0.017 s.
What is shared never changes after it is built but for one thing: a Fatrop solve that fails
leaves state in its solver's CasADi memory that changes the later solves on it, so such a solver
is made anew (:meth:`Built.renew`). A solver is called under its lock, so that its statistics
are those of the call that reads them.

Fatrop prints at the print level of the solver that last ran for the first time, whichever
solver runs (measured with CasADi 3.8's Fatrop): after a solver that logs has run, a shared
quiet one would print its log to stdout. So a solver that prints is never shared, and after
it runs :func:`quiet_fatrop` sets the level back."""

import contextlib
import functools
import os
import sys
import threading
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca

from formation.control.engine.compiler import CompilerError
from formation.planner import compiled
from formation.planner.buffered import Buffered
from formation.planner.ipopt import ipopt_options
from formation.planner.progress import Report
from formation.planner.solvers import Solver, Start, fatrop_options
from formation.planner.transcription import Transcription

CACHED_STRUCTURES = 16
"""How many structures' transcriptions (and 4 times as many solvers) a process keeps."""


@dataclass(frozen=True)
class Built:
    """A solver on one structure's NLP, as ``make`` makes it; whether it prints (``loud``),
    the lock its calls hold, and the solver called on arrays in place (:mod:`.buffered`)."""

    make: Callable[[], ca.Function]
    loud: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock, compare=False)
    call: Buffered = field(init=False, compare=False)

    def __post_init__(self) -> None:
        self.renew()

    @property
    def solver(self) -> ca.Function:
        return self.call.function

    def renew(self) -> None:
        """A new solver in this one's place, with memory of its own: after a Fatrop solve
        fails, the next solve on the same CasADi memory does not solve as on a new one
        (CasADi 3.8.2: on crossing_walk, one failed warm re-solve took a later re-solve from 10
        iterations to 19 and moved its plan by 8 µm, so a run's outcome hung on the runs its
        process had solved before; ``tests/test_solver_memory.py``). Making it costs about
        10 ms where its library is loaded (more where the library or the transcription has
        left its cache)."""
        object.__setattr__(self, "call", Buffered(self.make()))


class Recipe(Protocol):
    """What a transcription is made from: hashable, so that equal recipes share one build
    (a :class:`~formation.planner.transcription.Structure`, or one with extra rows)."""

    def __hash__(self) -> int: ...

    def transcribe(self) -> Transcription: ...


@functools.lru_cache(maxsize=CACHED_STRUCTURES)
def transcription(recipe: Recipe) -> Transcription:
    return recipe.transcribe()


@dataclass(frozen=True)
class Setting:
    """How a solver is built: which, for warm starts or cold, printing its log or not."""

    which: Solver
    warm: bool
    verbose: bool = False
    log: bool = False
    compiled: bool = True
    """On the NLP's functions compiled from its stages where that can be
    (:mod:`~formation.planner.compiled`), else on CasADi's of the whole NLP."""
    start: Start = Start.NEAR
    """Where a warm Fatrop's starts lie among the discs (:func:`~.solvers.initial_mu`)."""
    resolve: bool = False
    """A cold Fatrop for re-solves from a guess, to a re-solve's tolerance
    (:data:`~.solvers.WARM_TOLERANCE`)."""


def build(recipe: Recipe, setting: Setting, callback: Any = None) -> Built:
    """A new solver of ``recipe``'s NLP (:func:`transcription`) as ``setting`` says; Ipopt
    calls ``callback`` (a ``casadi.Callback``) at each iteration."""
    tr = transcription(recipe)
    if setting.which is Solver.FATROP:
        options = fatrop_options(
            tr.stages,
            tr.equality,
            setting.verbose,
            warm=setting.warm,
            log=setting.log,
            start=setting.start,
            resolve=setting.resolve,
        )
    else:
        options = ipopt_options(setting.verbose, warm=setting.warm)
        if callback is not None:
            options["iteration_callback"] = callback
    loud = setting.which is Solver.FATROP and (setting.verbose or setting.log)

    def make() -> ca.Function:
        found = library(recipe, setting.which) if setting.compiled else None
        if found is not None:
            if not found.intact():
                fell_back("the compiled library's descriptor no longer holds the file checked")
            else:
                try:
                    with _own_search_path():
                        return ca.nlpsol("leader", setting.which.value, found.name, options)
                except RuntimeError as e:
                    first = str(e).splitlines()[0]
                    fell_back(f"CasADi did not load the compiled library ({first})")
        return ca.nlpsol("leader", setting.which.value, transcription(recipe).nlp, options)

    return Built(make, loud)


class CompiledFallbackWarning(UserWarning):
    """The planner's solvers run on CasADi's functions, not the compiled ones (slower)."""


@functools.cache
def fell_back(reason: str) -> None:
    """Warn, once per ``reason``, that the solvers run on CasADi's functions."""
    warnings.warn(
        f"{reason}; the planner runs on CasADi's functions of the whole NLP (slower)",
        CompiledFallbackWarning,
        stacklevel=2,
    )


def announce(recipe: Recipe, which: Solver, report: Report) -> None:
    """Compile ``recipe``'s NLP functions for ``which`` if they are not yet (:func:`library`),
    and ``report`` how long that took, once."""
    found = library(recipe, which)
    if found is not None and found.compile_time_s > 0:
        _announced(found, report)


@functools.cache
def _announced(found: "Library", report: Report) -> None:
    report(f"compiled the planner's {found.solver} functions in {found.compile_time_s:.2f} s")


@dataclass(frozen=True)
class Library:
    """A compiled NLP library as checked and loaded (:func:`.compiled.library`): the open
    ``descriptor`` it was checked and loaded from, that file's device and inode, and the
    ``solver`` it is for."""

    descriptor: int
    device: int
    inode: int
    solver: str
    compile_time_s: float
    """The seconds this process spent compiling it (0: found in the cache)."""

    @property
    def name(self) -> str:
        """The name CasADi is handed: the descriptor itself. CasADi adds ``.so`` to a name
        without a dot; the ``./`` keeps it from doing so (measured with CasADi 3.8)."""
        return f"/proc/self/fd/./{self.descriptor}"

    def intact(self) -> bool:
        """Whether :attr:`name` still opens the very file that was checked."""
        try:
            info = os.stat(self.name)
        except OSError:
            return False
        return (info.st_dev, info.st_ino) == (self.device, self.inode)


_SEARCH = threading.Lock()
"""Held while CasADi's search path is emptied (it is the process's)."""


@contextlib.contextmanager
def _own_search_path() -> Iterator[None]:
    """CasADi looks for a library name under ``GlobalOptions.getCasadiPath()`` and then under
    ``$CASADIPATH`` (read when it loads, measured with CasADi 3.8) before the name itself: with
    both emptied meanwhile, the name itself is the first file it opens."""
    with _SEARCH:
        path = ca.GlobalOptions.getCasadiPath()
        variable = os.environ.pop("CASADIPATH", None)
        ca.GlobalOptions.setCasadiPath("")
        try:
            yield
        finally:
            ca.GlobalOptions.setCasadiPath(path)
            if variable is not None:
                os.environ["CASADIPATH"] = variable


@functools.lru_cache(maxsize=2 * CACHED_STRUCTURES)
def library(recipe: Recipe, which: Solver) -> Library | None:
    """``recipe``'s compiled NLP functions for ``which`` (:func:`.compiled.library`), or None
    where its NLP is not staged, there is no working C compiler, or the system shows no
    descriptors to load it from (the solver then runs on CasADi's own functions, to the same
    values)."""
    tr = transcription(recipe)
    if not compiled.stageable(tr):
        return None
    try:
        build = compiled.library(tr, which)
    except CompilerError as e:
        fell_back(str(e))
        return None
    if build.descriptor is None or not sys.platform.startswith("linux"):
        fell_back(
            "a compiled library is loaded only from its descriptor, and this system shows none"
        )
        return None
    info = os.fstat(build.descriptor)
    seconds = build.compile_time_s if build.compiled else 0.0
    return Library(build.descriptor, info.st_dev, info.st_ino, which.value, seconds)


@functools.lru_cache(maxsize=4 * CACHED_STRUCTURES)
def solver(recipe: Recipe, setting: Setting) -> Built:
    """The shared solver of ``recipe`` as ``setting`` says, built when first asked for;
    ``setting`` must not print (:func:`build` makes those)."""
    if setting.verbose or setting.log:
        raise ValueError("a solver that prints is not shared")
    return build(recipe, setting)


def quiet_fatrop() -> None:
    """Run a new, quiet Fatrop solver of a one-stage problem for the first time (2 ms): Fatrop
    prints at its level from then on."""
    x = ca.SX.sym("x", 2)
    nlp = {"x": x, "f": ca.sumsqr(x), "g": x[1] - x[0]}
    options: dict[str, Any] = {
        "structure_detection": "manual",
        "N": 1,
        "nx": [1, 1],
        "nu": [0, 0],
        "ng": [0, 0],
        "equality": [True],
        "fatrop": {"print_level": 0},
        "print_time": False,
    }
    ca.nlpsol("quiet", "fatrop", nlp, options)(x0=[1.0, 1.0], lbg=0.0, ubg=0.0)

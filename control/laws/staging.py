"""How the safety filter's programs evaluate one function at each of their candidates.

:class:`Inline` writes every evaluation out: one straight-line expression, the reference.
:class:`Staged` leaves symbols in their place and records the evaluations, so that the compiled
kernel runs them as loops over the candidates (CasADi's ``map`` and ``mapaccum``) between what
comes before and after (:func:`staged_function`): the same operations on the same numbers, in
under half the C (``tests/test_filter_screen.py``). The VM calls that kernel on symbols, which
writes its loops out again."""

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import casadi as ca

Values = tuple[ca.SX, ...]


class Staging(Protocol):
    """Evaluates ``f`` at each candidate: ``f(*candidate, *shared)``."""

    def each(
        self, f: ca.Function, candidates: Sequence[Values], shared: Values
    ) -> tuple[list[Values], list[Values]]:
        """The candidates as the code after sees them, and ``f``'s outputs at each."""
        ...

    def cut(self, value: ca.SX) -> ca.SX:
        """``value`` as the code after the evaluations sees it."""
        ...

    def fold(self, f: ca.Function, initial: Values, steps: Sequence[Values]) -> Values:
        """The state ``f(*state, *step)`` leaves after every step in order, from ``initial``
        (``f``'s first outputs are the next state)."""
        ...


def _listed(values: Any) -> list[Any]:
    """A CasADi call's outputs as a list: one output comes back alone, several as a tuple."""
    return list(values) if isinstance(values, (list, tuple)) else [values]


class Inline:
    """Every evaluation written out."""

    def each(
        self, f: ca.Function, candidates: Sequence[Values], shared: Values
    ) -> tuple[list[Values], list[Values]]:
        return list(candidates), [tuple(_listed(f(*c, *shared))) for c in candidates]

    def cut(self, value: ca.SX) -> ca.SX:
        return value

    def fold(self, f: ca.Function, initial: Values, steps: Sequence[Values]) -> Values:
        state = initial
        for step in steps:
            state = tuple(_listed(f(*state, *step)))
        return state


@dataclass(frozen=True)
class _Fold:
    f: ca.Function
    initial: Values
    stacked: Values
    final_symbols: Values


@dataclass(frozen=True)
class _Loop:
    f: ca.Function
    stacked: Values  # each candidate part, horizontally stacked (in the inputs' terms)
    shared: Values
    stacked_symbols: Values  # the same, as the code after sees them
    output_symbols: Values  # f's outputs, stacked


@dataclass
class Staged:
    """Evaluations recorded as loops; values crossing them as symbols."""

    loops: list[_Loop] = field(default_factory=list)
    cuts: list[tuple[ca.SX, ca.SX]] = field(default_factory=list)
    folds: list[_Fold] = field(default_factory=list)

    def each(
        self, f: ca.Function, candidates: Sequence[Values], shared: Values
    ) -> tuple[list[Values], list[Values]]:
        n, tag = len(candidates), len(self.loops)
        parts = len(candidates[0])
        stacked = tuple(ca.horzcat(*(c[k] for c in candidates)) for k in range(parts))
        symbols = tuple(
            ca.SX.sym(f"candidates{tag}_{k}", stacked[k].shape[0], n) for k in range(parts)
        )
        outputs = tuple(
            ca.SX.sym(f"evaluated{tag}_{k}", f.size1_out(k), n) for k in range(f.n_out())
        )
        self.loops.append(_Loop(f, stacked, shared, symbols, outputs))
        seen = [tuple(s[:, i] for s in symbols) for i in range(n)]
        return seen, [tuple(o[:, i] for o in outputs) for i in range(n)]

    def cut(self, value: ca.SX) -> ca.SX:
        symbol = ca.SX.sym(f"cut{len(self.cuts)}", value.shape[0], value.shape[1])
        self.cuts.append((symbol, value))
        return symbol

    def fold(self, f: ca.Function, initial: Values, steps: Sequence[Values]) -> Values:
        tag, parts = len(self.folds), len(steps[0])
        stacked = tuple(ca.horzcat(*(step[k] for step in steps)) for k in range(parts))
        final = tuple(ca.SX.sym(f"folded{tag}_{k}", v.shape[0]) for k, v in enumerate(initial))
        self.folds.append(_Fold(f, initial, stacked, final))
        return final


def _matching(part: ca.SX, symbols: list[ca.SX], values: list[ca.MX]) -> ca.MX:
    """The value of a fold's stacked step ``part``: a loop's stacked candidates or outputs, as
    they are (a fold steps through what a loop evaluated, not through new expressions)."""
    for symbol, value in zip(symbols, values, strict=True):
        if symbol.shape == part.shape and ca.is_equal(symbol, part, 1):
            return value
    raise ValueError("a fold's steps are a loop's candidates or outputs")


def staged_function(
    name: str,
    inputs: list[ca.SX],
    outputs: list[ca.SX],
    staged: Staged,
    names: tuple[list[str], list[str]],
    options: dict[str, bool],
) -> ca.Function:
    """The function of ``inputs`` to ``outputs`` (built under ``staged``) in stages: what comes
    before the evaluations, the evaluations as loops, what comes between them and the folds,
    the folds as loops, and what comes after."""
    x = [ca.MX.sym(names[0][k], s.shape[0], s.shape[1]) for k, s in enumerate(inputs)]
    cut_symbols = [symbol for symbol, _ in staged.cuts]
    before_out: list[ca.SX] = [value for _, value in staged.cuts]
    for loop in staged.loops:
        before_out += [*loop.stacked, *loop.shared]
    before = ca.Function(f"{name}_before", inputs, before_out, options)
    values = _listed(before(*x))
    known_symbols: list[ca.SX] = [*inputs, *cut_symbols]
    known: list[ca.MX] = [*x, *values[: len(cut_symbols)]]
    rest = values[len(cut_symbols) :]
    for loop in staged.loops:
        parts, shared = len(loop.stacked), len(loop.shared)
        stacked, common, rest = rest[:parts], rest[parts : parts + shared], rest[parts + shared :]
        n = int(loop.stacked[0].shape[1])
        mapped = loop.f.map(n, [False] * parts + [True] * shared, [False] * loop.f.n_out())
        known_symbols += [*loop.stacked_symbols, *loop.output_symbols]
        known += [*stacked, *_listed(mapped(*stacked, *common))]
    between_out: list[ca.SX] = []
    for fold in staged.folds:
        between_out += list(fold.initial)
    if staged.folds:
        between = ca.Function(f"{name}_between", known_symbols, between_out, options)
        rest = _listed(between(*known))
        for fold in staged.folds:
            state = len(fold.initial)
            initial, rest = rest[:state], rest[state:]
            stacked = [_matching(part, known_symbols, known) for part in fold.stacked]
            n = int(fold.stacked[0].shape[1])
            folded = _listed(fold.f.mapaccum(f"{fold.f.name()}_fold", n, state)(*initial, *stacked))
            known_symbols += list(fold.final_symbols)
            known += [v[:, n - 1] for v in folded[:state]]
    after = ca.Function(f"{name}_after", known_symbols, outputs, options)
    return ca.Function(name, x, _listed(after(*known)), names[0], names[1])

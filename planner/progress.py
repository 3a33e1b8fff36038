"""What a long solve says while it runs: the solver's iteration and the constraint violation,
at most once a second and only once the solve has taken a second (re-solves say nothing).
Ipopt tells it through an iteration callback; Fatrop, which calls none, through the lines of
its log (:class:`FatropLog`)."""

import io
import re
import time
from collections.abc import Callable, Sequence
from typing import Any, TextIO

import casadi as ca
import numpy as np

Report = Callable[[str], None]

QUIET_S = 1.0
"""How long a solve runs before it reports, and then between reports (s)."""


class SolveProgress(ca.Callback):
    """An Ipopt iteration callback for an NLP of ``nx`` variables and ``ng`` constraints with
    bounds ``lbg``/``ubg``; :meth:`start` before each solve. A ``report`` that raises (Ctrl-C)
    stops Ipopt, which then returns a failed solve."""

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray, report: Report) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = np.asarray(lbg, dtype=float), np.asarray(ubg, dtype=float)
        self.report = report
        self.iteration = 0
        self.began = self.said = time.perf_counter()
        self.construct("progress", {})

    def start(self) -> None:
        self.iteration = 0
        self.began = self.said = time.perf_counter()

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> Any:
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng}
        return ca.Sparsity.dense(size.get(name, 0), 1)

    def eval(self, arg: Sequence[ca.DM]) -> list[int]:
        self.iteration += 1
        if not self._due():
            return [0]
        g = np.asarray(arg[ca.nlpsol_out().index("g")], dtype=float).ravel()
        violation = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
        return [0 if self.tick(self.iteration, violation) else 1]

    def _due(self) -> bool:
        now = time.perf_counter()
        return now - self.began >= QUIET_S and now - self.said >= QUIET_S

    def tick(self, iteration: int, violation: float) -> bool:
        """Report ``iteration`` if one is due; False if the report raised (Ctrl-C)."""
        if not self._due():
            return True
        self.said = now = time.perf_counter()
        try:
            self.report(
                f"planning: iteration {iteration}, constraint violation {violation:.1e}, "
                f"{now - self.began:.0f} s"
            )
        except BaseException:
            return False
        return True


ITERATION_LINE = re.compile(r"\s*(\d+)\s+(\S+)\s+(\S+)\s")
"""A line of Fatrop's iteration log: iteration, objective, primal infeasibility, ..."""


class FatropLog(io.TextIOBase):
    """Where Fatrop's log goes while a solve runs (in place of stdout): each iteration line
    ticks ``progress``; with ``echo`` the log is also written there (``--verbose``). After a
    report raised (Ctrl-C) it says nothing more: the interrupt handler has remembered it and
    the planner stops once Fatrop returns."""

    def __init__(self, progress: SolveProgress, echo: TextIO | None = None) -> None:
        super().__init__()
        self.progress, self.echo = progress, echo
        self.pending = ""
        self.stopped = False

    def write(self, text: str) -> int:
        if self.echo is not None:
            self.echo.write(text)
        self.pending += text
        *lines, self.pending = self.pending.split("\n")
        for line in lines:
            found = ITERATION_LINE.match(line)
            if found is None or self.stopped:
                continue
            try:
                violation = float(found.group(3))
            except ValueError:
                continue
            self.progress.iteration += 1
            self.stopped = not self.progress.tick(self.progress.iteration, violation)
        return len(text)

"""What a long solve says while it runs: Ipopt's iteration and the constraint violation, at
most once a second and only once the solve has taken a second (re-solves say nothing)."""

import time
from collections.abc import Callable, Sequence
from typing import Any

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
        now = time.perf_counter()
        if now - self.began < QUIET_S or now - self.said < QUIET_S:
            return [0]
        self.said = now
        g = np.asarray(arg[ca.nlpsol_out().index("g")], dtype=float).ravel()
        violation = float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
        try:
            self.report(
                f"planning: iteration {self.iteration}, constraint violation {violation:.1e}, "
                f"{now - self.began:.0f} s"
            )
        except BaseException:
            return [1]
        return [0]

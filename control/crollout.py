"""The closed-loop rollout in C: CasADi generates the step and controls functions, a fixed C
driver (``rollout_driver.c``) loops over the steps, and ctypes runs it on preallocated NumPy
arrays — nothing goes through CasADi's DM. The step count, like every number of the formation,
is a runtime input: one compiled library serves every scenario with the same graph."""

import ctypes
import tempfile
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from control.compiler import Build, build_shared

LIBRARY = "formation_rollout"
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def rollout_source(step: ca.Function, controls: ca.Function) -> str:
    """C source of the generated ``step`` and ``controls`` functions and the step driver; every
    generated symbol carries the ``formation_`` prefix."""
    generator = ca.CodeGenerator(f"{LIBRARY}.c", {"prefix": "formation_", "with_header": False})
    generator.add(step)
    generator.add(controls)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(generator.generate(folder + "/"))
        generated = path.read_text()
    driver = resources.files("control").joinpath("rollout_driver.c").read_text()
    return generated + "\n" + driver


def _pointer(array: NDArray[np.float64]) -> "ctypes._Pointer[ctypes.c_double]":
    return array.ctypes.data_as(_DOUBLE_P)


class CompiledRollout:
    """A compiled rollout of one closed-loop structure (raises CompilerError without a working C
    compiler). ``sizes`` are the state's, the controls', the determinants' and the modes'."""

    def __init__(self, step: ca.Function, controls: ca.Function) -> None:
        self.sizes = tuple(int(step.numel_out(i)) for i in (0, 1, 2, 3))
        self.build: Build = build_shared(rollout_source(step, controls), LIBRARY)
        library = ctypes.CDLL(str(self.build.path))
        self._run = library.formation_rollout
        self._run.restype = ctypes.c_int
        self._run.argtypes = [ctypes.c_longlong] * 5 + [
            _DOUBLE_P,
            _DOUBLE_P,
            _DOUBLE_P,
            ctypes.c_longlong,
            _DOUBLE_P,
            ctypes.c_double,
            _DOUBLE_P,
            _DOUBLE_P,
            _DOUBLE_P,
            _DOUBLE_P,
        ]

    def run(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        desired: NDArray[np.float64],
        params: NDArray[np.float64],
        dt: float,
    ) -> tuple[NDArray[np.float64], ...]:
        """``(state, control, sin_gap, modes)``, each ``(steps + 1, size)``, for ``lead``
        (steps, 3, 2) and ``desired`` (F, 2) or (steps, F, 2)."""
        steps = lead.shape[0]
        lead_c = np.ascontiguousarray(lead, dtype=float)
        desired_c = np.ascontiguousarray(desired, dtype=float)
        stride = 0 if desired_c.ndim == 2 else desired_c[0].size
        outputs = [np.empty((steps + 1, max(size, 1))) for size in self.sizes]
        status = self._run(
            steps,
            *self.sizes,
            _pointer(np.ascontiguousarray(state0, dtype=float)),
            _pointer(lead_c),
            _pointer(desired_c),
            stride,
            _pointer(np.ascontiguousarray(params, dtype=float)),
            dt,
            *(_pointer(out) for out in outputs),
        )
        if status != 0:
            raise RuntimeError(f"the compiled rollout failed (status {status})")
        return tuple(out[:, :size] for out, size in zip(outputs, self.sizes, strict=True))

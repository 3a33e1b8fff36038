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
from formation.control.engine.compiler import Build, build_shared
from numpy.typing import NDArray

LIBRARY = "formation_rollout"
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def rollout_source(step: ca.Function, controls: ca.Function | None) -> str:
    """C source of the generated ``step`` (and ``controls``) functions and the step driver
    (``rollout_driver.c``, or ``sampled_driver.c`` for a sampled closed loop, which has no
    ``controls``); every generated symbol carries the ``formation_`` prefix."""
    generator = ca.CodeGenerator(f"{LIBRARY}.c", {"prefix": "formation_", "with_header": False})
    generator.add(step)
    if controls is not None:
        generator.add(controls)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(generator.generate(folder + "/"))
        generated = path.read_text()
    driver = "rollout_driver.c" if controls is not None else "sampled_driver.c"
    return (
        generated + "\n" + resources.files("formation.control.engine").joinpath(driver).read_text()
    )


def _pointer(array: NDArray[np.float64]) -> "ctypes._Pointer[ctypes.c_double]":
    return array.ctypes.data_as(_DOUBLE_P)


class CompiledRollout:
    """A compiled rollout of one closed-loop structure (raises CompilerError without a working C
    compiler): of an exact closed loop given its ``controls``, of a sampled one without.
    ``sizes`` are the state's, the controls', the determinants' and the modes'."""

    def __init__(self, step: ca.Function, controls: ca.Function | None) -> None:
        self.sizes = tuple(int(step.numel_out(i)) for i in (0, 1, 2, 3))
        self.sampled = controls is None
        symbol = "formation_rollout_sampled" if self.sampled else "formation_rollout"
        source = rollout_source(step, controls)
        self.build: Build = build_shared(source, LIBRARY, symbols=(symbol,))
        library = ctypes.CDLL(str(self.build.path))
        outputs = [_DOUBLE_P] * 4
        if self.sampled:
            self._run = library.formation_rollout_sampled
            self._run.argtypes = [ctypes.c_longlong] * 8 + [
                *[_DOUBLE_P] * 3,
                ctypes.c_longlong,
                _DOUBLE_P,
                ctypes.c_double,
                _DOUBLE_P,
                _DOUBLE_P,
                *outputs,
            ]
        else:
            self._run = library.formation_rollout
            self._run.argtypes = [ctypes.c_longlong] * 5 + [
                *[_DOUBLE_P] * 3,
                ctypes.c_longlong,
                _DOUBLE_P,
                ctypes.c_double,
                *outputs,
            ]
        self._run.restype = ctypes.c_int

    def run(
        self,
        state0: NDArray[np.float64],
        lead: NDArray[np.float64],
        desired: NDArray[np.float64],
        params: NDArray[np.float64],
        dt: float,
        sampling: tuple[NDArray[np.float64], int, int, NDArray[np.float64]] | None = None,
    ) -> tuple[NDArray[np.float64], ...]:
        """``(state, control, sin_gap, modes)``, each ``(steps + 1, size)``, for ``lead``
        (steps, 3, 2) and ``desired`` (F, 2) or (steps, F, 2); a sampled rollout takes
        ``sampling = (noise (steps + 1, n_noise), delay, window, prior velocity (2R))``."""
        steps = lead.shape[0]
        keep = [np.ascontiguousarray(a, dtype=float) for a in (state0, lead, desired, params)]
        stride = 0 if keep[2].ndim == 2 else keep[2][0].size
        outputs = [np.empty((steps + 1, max(size, 1))) for size in self.sizes]
        head: list[object] = [steps, *self.sizes]
        tail: list[object] = []
        if self.sampled:
            if sampling is None:
                raise ValueError("a sampled rollout needs its noise, delay and window")
            noise, delay, window, prior = sampling
            keep += [
                np.ascontiguousarray(noise, dtype=float),
                np.ascontiguousarray(prior, dtype=float),
            ]
            head += [max(noise.shape[1], 1), delay, window]
            tail = [_pointer(keep[4]), _pointer(keep[5])]
        status = self._run(
            *head,
            _pointer(keep[0]),
            _pointer(keep[1]),
            _pointer(keep[2]),
            stride,
            _pointer(keep[3]),
            dt,
            *tail,
            *(_pointer(out) for out in outputs),
        )
        if status != 0:
            raise RuntimeError(f"the compiled rollout failed (status {status})")
        return tuple(out[:, :size] for out, size in zip(outputs, self.sizes, strict=True))

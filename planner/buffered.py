"""A solver called through CasADi's ``FunctionBuffer``: its inputs and outputs are NumPy arrays
it reads and writes in place. Called as a ``Function``, with NumPy arguments, CasADi converts
every input to a ``DM`` and every output back (measured with CasADi 3.8 on crossing_turn's
453-unknown NLP: 1.1 ms a call, as long as 2 of Fatrop's iterations), and its statistics are
another call."""

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray


class Buffered:
    """``function`` with its inputs and outputs in arrays of its own; not thread-safe (the
    caller holds a lock)."""

    def __init__(self, function: ca.Function) -> None:
        self.function: ca.Function = function
        self.stats: dict[str, Any] = {}
        """The last call's statistics (the function's own ``stats()`` has none of them); its
        functions' evaluation times (``t_proc_*``, ``t_wall_*``) add up over the calls."""
        self._buffer, self._eval = function.buffer()
        self._defaults = {
            name: float(function.default_in(i)) for i, name in enumerate(function.name_in())
        }
        self._inputs = {name: np.zeros(function.nnz_in(name)) for name in function.name_in()}
        self._outputs = {name: np.zeros(function.nnz_out(name)) for name in function.name_out()}
        # CasADi 3.8's stubs ask for a size in bytes that its binding refuses: typed as Any.
        buffer: Any = self._buffer
        for name, values in self._inputs.items():
            buffer.set_arg(function.index_in(name), values.data)
        for name, values in self._outputs.items():
            buffer.set_res(function.index_out(name), values.data)

    def __call__(self, **arguments: ArrayLike) -> tuple[dict[str, NDArray[np.float64]], Any]:
        """The outputs (copies) for ``arguments`` (the function's defaults for those not
        given), and the call's statistics."""
        out = self.values(**arguments)
        self.stats = dict(self._buffer.stats())
        return out, self.stats

    def values(self, **arguments: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """The outputs (copies) for ``arguments``, without the statistics (converting them
        to a dict costs 19 µs, as much as evaluating a small function)."""
        unknown = arguments.keys() - self._inputs.keys()
        if unknown:
            raise KeyError(f"no such inputs: {sorted(unknown)}")
        for name, values in self._inputs.items():
            given = arguments.get(name)
            if given is None:
                values[:] = self._defaults[name]
            elif isinstance(given, np.ndarray) and given.shape == values.shape:
                values[:] = given  # np.ravel's copy, without its wrapper
            else:
                values[:] = np.ravel(given)
        self._eval()
        return {name: values.copy() for name, values in self._outputs.items()}

"""Ctrl-C for the ``formation`` command. CasADi and Ipopt catch SIGINT inside their own calls
and may swallow it; the handler here remembers it, so the command still stops at its next step
with exit 130 instead of finishing, or reporting a failed plan."""

import signal
import sys

TYPE_CHECKING = False  # as in formation/__init__: no typing import before the handler
if TYPE_CHECKING:
    from types import FrameType
    from typing import Any


class Interrupts:
    """A SIGINT/SIGTERM handler that raises KeyboardInterrupt and remembers that it did."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, signum: int, frame: "FrameType | None") -> None:
        self.seen = True
        raise KeyboardInterrupt


def install() -> Interrupts:
    """Handle SIGINT (unless the shell ignores it, as for a background job) and SIGTERM."""
    handler = Interrupts()
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    default = sys.unraisablehook

    def quiet(unraisable: "Any") -> None:
        # An interrupt that lands in a finaliser or a weakref callback cannot propagate, and
        # Python would print its traceback; it is remembered, and acted on at the next step.
        # Once one has come, what it broke is not reported either: an object whose __init__
        # it cut short fails in its __del__ (dask's Future: "no attribute '_client'").
        if not isinstance(unraisable.exc_value, KeyboardInterrupt) and not handler.seen:
            default(unraisable)

    sys.unraisablehook = quiet
    return handler


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if an interrupt came and was swallowed on its way."""
    handler = signal.getsignal(signal.SIGINT)
    if isinstance(handler, Interrupts) and handler.seen:
        raise KeyboardInterrupt

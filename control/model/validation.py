"""The one place a domain object checks its own numbers: a :class:`FieldError` names the field
that is out of range, and the scenario reader turns it into an error naming the file's key."""

import math
import numbers


class FieldError(ValueError):
    """``field`` of a domain object is out of range: ``message`` says how."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


def check(ok: bool, field: str, message: str) -> None:
    """Raise FieldError(field, message) unless ``ok``."""
    if not ok:
        raise FieldError(field, message)


def positive(value: float, field: str) -> None:
    check(math.isfinite(value) and value > 0, field, f"must be positive (got {value:g})")


def non_negative(value: float, field: str) -> None:
    check(math.isfinite(value) and value >= 0, field, f"must not be negative (got {value:g})")


def finite(values: tuple[float, ...], field: str, count: int, bound: float = math.inf) -> None:
    """``values`` are ``count`` finite numbers, each at most ``bound`` in magnitude."""
    ok = len(values) == count and all(_real(v) and abs(v) <= bound for v in values)
    within = "" if bound == math.inf else f" within ±{bound:g}"
    what = "a finite number" if count == 1 else f"{count} finite numbers"
    check(ok, field, f"must be {what}{within} (got {values!r})")


def _real(value: object) -> bool:
    """A finite real number, not a bool."""
    real = isinstance(value, numbers.Real) and not isinstance(value, bool)
    return real and math.isfinite(value)  # type: ignore[arg-type]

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


def positive(value: float, field: str, at_most: float = math.inf) -> None:
    ok = math.isfinite(value) and 0 < value <= at_most
    check(ok, field, f"must be positive{_at_most(at_most)} (got {value:g})")


def non_negative(value: float, field: str, at_most: float = math.inf) -> None:
    ok = math.isfinite(value) and 0 <= value <= at_most
    check(ok, field, f"must not be negative{_at_most(at_most)} (got {value:g})")


def finite(values: tuple[float, ...], field: str, count: int, bound: float = math.inf) -> None:
    """``values`` are ``count`` finite numbers, each at most ``bound`` in magnitude."""
    ok = len(values) == count and all(
        is_real(v) and math.isfinite(v) and abs(v) <= bound for v in values
    )
    within = "" if bound == math.inf else f" within ±{bound:g}"
    what = "a finite number" if count == 1 else f"{count} finite numbers"
    check(ok, field, f"must be {what}{within} (got {values!r})")


def is_real(value: object) -> bool:
    """A real number (NumPy's too), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _at_most(bound: float) -> str:
    return "" if bound == math.inf else f" and at most {bound:g}"

"""The generated README's lists that the interface declares: the statuses and what to do on
each (:mod:`formation.control.interface.status`), and the safety filter's numbers with their
defaults (:class:`~formation.control.laws.barrier.FilterParam`, :class:`SafetyFilter`), so the
README cannot drift from the header."""

from formation.control.interface.parameters import NO_LIMIT
from formation.control.interface.status import Response, Status
from formation.control.laws.barrier import FilterParam, SafetyFilter


def _names(response: Response) -> str:
    return ", ".join(f"`FORMATION_{s.name}`" for s in Status if s.response is response)


def status_list() -> str:
    """One line a status: ``FORMATION_<name>`` (its value): what it means."""
    return "\n".join(f"- `FORMATION_{s.name}` ({int(s)}): {s.doc}." for s in Status)


def _number(value: float) -> str:
    return "`FORMATION_NO_LIMIT`" if value == NO_LIMIT else f"{value:g}"


def filter_list() -> str:
    """One line a filter number: ``FORMATION_FILTER_<name>`` and the scenarios' default."""
    values = SafetyFilter().values()
    return "\n".join(f"  - `FORMATION_FILTER_{p.name}`: {_number(values[p])}" for p in FilterParam)


def readme_fields() -> dict[str, str]:
    """The README template's fields that come from the interface's declarations."""
    return {
        "HOLD_STATUSES": _names(Response.HOLD),
        "STOP_STATUSES": _names(Response.STOP),
        "STATUS_LIST": status_list(),
        "FILTER_LIST": filter_list(),
    }

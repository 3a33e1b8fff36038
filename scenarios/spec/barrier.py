"""``[safety_filter]``: every robot's safety filter (:mod:`formation.control.laws.barrier`), on
unless the file turns it off; it senses within ``[sensing]`` ``range``."""

from formation.control.laws.barrier import SafetyFilter
from formation.scenarios.spec.fields import build, keys_of
from formation.scenarios.spec.reader import TableReader

SET_ELSEWHERE = "range"
"""The filter's sensing range: ``[sensing]`` ``range``'s, not a key of its own."""


def safety_filter(table: TableReader, sensing_range: float | None) -> SafetyFilter:
    """The filter that ``table`` (``[safety_filter]``) sets, sensing within ``sensing_range``
    (None: everything)."""
    if table.has(SET_ELSEWHERE):
        raise table.error(SET_ELSEWHERE, "is [sensing] range's: set it there")
    table.check_keys(k for k in keys_of(SafetyFilter) if k != SET_ELSEWHERE)
    return build(SafetyFilter, table, range=sensing_range)

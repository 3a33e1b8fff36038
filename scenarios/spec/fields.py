"""A domain dataclass read from its TOML table, field by field: the keys are the fields' names,
the types their annotations, the defaults theirs, and the ranges what the dataclass checks
itself (a :class:`FieldError` becomes a ScenarioError naming the key)."""

import dataclasses
import functools
import types
import typing
from typing import Any, TypeVar

from formation.control.model.validation import FieldError
from formation.scenarios.spec.reader import TableReader

T = TypeVar("T")
_INT_RANGE = (-(2**31), 2**31 - 1)


def keys_of(cls: type) -> tuple[str, ...]:
    """The TOML keys of a dataclass: its fields' names."""
    return tuple(f.name for f in dataclasses.fields(cls))


def _read(table: TableReader, field: dataclasses.Field[Any], kind: Any) -> Any:
    name = field.name
    optional = False
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        optional, kind = True, args[0]
    if typing.get_origin(kind) is tuple:
        return table.vector(name, len(typing.get_args(kind)))
    if kind is bool:
        return table.boolean(name, bool(field.default))
    if kind is int:
        default = field.default if isinstance(field.default, int) else 0
        return table.integer(name, default, *_INT_RANGE)
    if kind is float:
        return table.optional_number(name) if optional else table.number(name)
    if kind is str:
        return table.string(name)
    raise TypeError(f"no TOML reading of {kind!r} ({name})")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """``cls``'s resolved annotations: ``typing.get_type_hints`` took a third of a scenario's
    parse, called for each of its tables (a sweep parses every setting)."""
    return typing.get_type_hints(cls)


def check_fields(table: TableReader, cls: type, also: tuple[str, ...] = ()) -> None:
    """Refuse a key of ``table`` that is neither a field of ``cls`` nor one of ``also``."""
    table.check_keys((*keys_of(cls), *also))


def build(cls: type[T], table: TableReader, *, also: tuple[str, ...] = (), **given: Any) -> T:
    """``cls`` from the keys of ``table`` named as its fields (missing ones take their
    defaults; ``given`` are set by the caller); any other key but ``also`` is refused."""
    check_fields(table, cls, also)
    hints = _hints(typing.cast(type, cls))  # a class is hashable; mypy's type[T] is not
    values = dict(given)
    for field in dataclasses.fields(cls):  # type: ignore[arg-type]
        required = field.default is dataclasses.MISSING
        if field.name in given or not (table.has(field.name) or required):
            continue
        values[field.name] = _read(table, field, hints[field.name])
    try:
        return cls(**values)
    except FieldError as e:
        raise table.error(e.field, e.message) from None

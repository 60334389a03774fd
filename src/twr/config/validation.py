"""pydantic's validation errors as one-line :class:`~twr.core.errors.ConfigError`\\ s.

A :class:`pydantic.ValidationError` lists every error with a location such as
``("reference", "segments", 1, "duration")``; the scenario reports the first one, as
``reference.segments[1].duration: must be > 0, got -1.0``: the field as a file names it,
what the field allows (its whole range, or the keys known where an unknown one was
given) and the value given.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from twr.core.errors import ConfigError


def location(loc: tuple[str | int, ...]) -> str:
    """Returns ``a.b[1].c`` for the pydantic location ``("a", "b", 1, "c")``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def within(table: str, exc: ConfigError) -> ConfigError:
    """Returns ``exc`` (naming a field of ``table``) naming it from the table's parent."""
    return ConfigError(f"{table}.{exc.field}" if table else exc.field, message_of(exc))


def message_of(exc: ConfigError) -> str:
    """Returns the message of ``exc`` without the field it names."""
    return str(exc)[len(exc.field) + 2 :]


def shown(text: object) -> str:
    """Returns ``text`` as a message shows it: as it is, or quoted with escapes if it holds
    a character that is not printable (a newline would break the message's one line)."""
    text = str(text)
    return text if text.isprintable() else repr(text)


def keys(model: type[BaseModel]) -> dict[str, FieldInfo]:
    """Returns the fields of ``model`` by their key in a file."""
    return {f.alias or name: f for name, f in model.model_fields.items()}


def table_of(annotation: Any) -> type[BaseModel] | None:
    """Returns the model of a table field, or of the items of a list of tables."""
    while get_origin(annotation) is not None:
        annotation = next((a for a in get_args(annotation) if a is not Ellipsis), None)
    return (
        annotation if isinstance(annotation, type) and issubclass(annotation, BaseModel) else None
    )


def _field_at(model: type[BaseModel], loc: tuple[str | int, ...]) -> FieldInfo | None:
    """Returns the field at the location ``loc`` under ``model`` (None if there is none)."""
    field = None
    for part in loc:
        if isinstance(part, int):
            continue
        table = table_of(field.annotation) if field is not None else model
        field = keys(table).get(part) if table is not None else None
        if field is None:
            return None
    return field


_SYMBOLS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def range_text(limits: Mapping[str, float]) -> str:
    """Returns a range in words from its ``gt``, ``ge``, ``lt``, ``le`` bounds (any present),
    e.g. ``in [0.2, 5]``, ``in (0, 90)``, ``> 0``; '' if there are none."""
    low = next((k for k in ("gt", "ge") if k in limits), None)
    high = next((k for k in ("lt", "le") if k in limits), None)
    if low and high:
        opening = "(" if low == "gt" else "["
        closing = ")" if high == "lt" else "]"
        return f"in {opening}{limits[low]:g}, {limits[high]:g}{closing}"
    if low or high:
        bound = low or high
        return f"{_SYMBOLS[bound]} {limits[bound]:g}"
    return ""


def _limits(field: FieldInfo) -> dict[str, float]:
    """Returns the numeric bounds of ``field`` by their pydantic names (gt, ge, lt, le)."""
    return {k: getattr(m, k) for m in field.metadata for k in ("gt", "ge", "lt", "le")
            if getattr(m, k, None) is not None}  # fmt: skip


_MESSAGES = {
    "finite_number": "must be finite",
    "float_type": "must be a number",
    "int_type": "must be an integer",
    "bool_type": "must be true or false",
    "string_type": "must be a string",
    "model_type": "must be a table",
    "model_attributes_type": "must be a table",
    "tuple_type": "must be a list",
    "too_short": "must not be empty",
    "literal_error": "unknown value; allowed: {expected}",
}

_RANGE_ERRORS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


def config_error(exc: ValidationError, model: type[BaseModel]) -> ConfigError:
    """Returns the ConfigError of the first error of ``exc``, raised validating ``model``."""
    error = exc.errors()[0]
    loc = tuple(error["loc"])
    ctx = error.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, ConfigError):  # raised by a model's own check, relative to the model
        return within(location(loc), cause)
    if isinstance(cause, ValueError):
        return ConfigError(location(loc), str(cause))
    kind = error["type"]
    if kind == "extra_forbidden":
        parent = _field_at(model, loc[:-1])
        table = table_of(parent.annotation) if parent is not None else model
        known = ", ".join(sorted(keys(table))) if table is not None else ""
        return ConfigError(location(loc), f"unknown key; known here: {known}")
    message = _MESSAGES[kind].format(**ctx) if kind in _MESSAGES else error["msg"]
    if kind in _RANGE_ERRORS:  # the field's whole range; an item of a list: its broken bound
        field = _field_at(model, loc) if not isinstance(loc[-1], int) else None
        message = f"must be {range_text(_limits(field) if field is not None else ctx)}"
    if "input" in error and kind != "missing":
        message += f", got {error['input']!r}"
    return ConfigError(location(loc), message)

"""The base of every scenario table: frozen, no unknown keys, errors as ConfigError."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, ValidationError

from twr.config.validation import config_error, keys, table_of, within
from twr.core.errors import ConfigError

_INDEX = re.compile(r"\[(\d+)\]")


class Table(BaseModel):
    """A table of a scenario: frozen, no unknown keys, validated also when built in code.

    A bad value raises :class:`~twr.core.errors.ConfigError` naming the field as a file
    names it (``segments[1].duration``; from the scenario, ``reference.segments[1].duration``).
    A table is changed by making a changed copy, validated again: :meth:`replace` for
    its own fields, :meth:`updated` for fields at any depth.
    """

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, validate_by_name=True
    )

    def __init__(self, **data: Any):
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise config_error(exc, type(self)) from None

    def replace(self, **changes: Any) -> Self:
        """Returns a copy with fields replaced, validated again."""
        kept = {name: getattr(self, name) for name in self.model_fields_set}
        return type(self)(**(kept | changes))

    def updated(self, changes: Mapping[str, Any]) -> Self:
        """Returns a copy with the fields at dotted paths replaced, validated again.

        A path names a field as an error message does: ``duration``, ``controller.kind``,
        ``push[0].force_n`` (or ``push.0.force_n``), ``reference.segments[1].v``,
        ``controller.Q[1]``. Values
        are as in code, not as in a file: SI units, headings in radians. A path that
        names no field, or a value the field refuses, raises ConfigError naming it;
        the table itself is never changed.

        >>> fast = scenario.updated({"controller.kind": "preview", "duration": 5.0})
        """
        own: dict[str, Any] = {}
        deeper: dict[str, dict[str, Any]] = {}
        for path, value in changes.items():
            head, _, rest = _INDEX.sub(r".\1", str(path)).partition(".")
            if rest:
                deeper.setdefault(head, {})[rest] = value
            elif head in own or head in deeper:
                raise ConfigError(head, "given twice")
            else:
                own[head] = value
        for head, sub in deeper.items():
            if head in own:
                raise ConfigError(head, "given both whole and by its fields")
            own[head] = self._updated_field(head, sub)
        # An unknown key is passed on as it is, for validation to name with the known ones.
        return self.replace(**{_attribute(type(self), k) or k: v for k, v in own.items()})

    def _updated_field(self, key: str, changes: dict[str, Any]) -> Any:
        """Returns the value of the field ``key`` with ``changes`` (dotted paths) applied."""
        name = _attribute(type(self), key)
        if name is None:
            known = ", ".join(sorted(keys(type(self))))
            raise ConfigError(key, f"unknown key; known here: {known}")
        value = getattr(self, name)
        if isinstance(value, Table):
            try:
                return value.updated(changes)
            except ConfigError as exc:
                raise within(key, exc) from None
        if not isinstance(value, tuple):
            path = next(iter(changes))
            raise ConfigError(f"{key}.{path}", f"{key} is a value, not a table")
        item_table = table_of(type(self).model_fields[name].annotation)
        items = list(value)
        by_index: dict[int, dict[str, Any]] = {}
        for path, item_value in changes.items():
            index, _, rest = path.partition(".")
            if not index.isdigit():
                raise ConfigError(f"{key}.{path}", f"{key} is a list: name an item, {key}[0]")
            if int(index) >= len(items):
                raise ConfigError(f"{key}[{index}]", f"the list has {len(items)} item(s)")
            if not rest:
                items[int(index)] = item_value
            else:
                by_index.setdefault(int(index), {})[rest] = item_value
        for index, sub in by_index.items():
            if item_table is None:  # a vector: its items are numbers
                raise ConfigError(f"{key}[{index}].{next(iter(sub))}", "is not a field of a number")
            item = items[index]
            if not isinstance(item, Table):  # held as another type, e.g. a reference Segment
                item = item_table.model_validate(item, from_attributes=True)
            try:
                items[index] = item.updated(sub)
            except ConfigError as exc:
                raise within(f"{key}[{index}]", exc) from None
        return tuple(items)


def _attribute(model: type[BaseModel], key: str) -> str | None:
    """Returns the attribute of the field of ``model`` named ``key`` in a file or in code."""
    return next((n for n, f in model.model_fields.items() if key in (n, f.alias)), None)

"""Scenario files: reading TOML, writing TOML, and the file's JSON Schema.

A file is the scenario's document: its tables as TOML tables, units SI except the
headings of start postures, which a file gives in degrees (radians in code).
:func:`from_dict` reads a parsed document and :func:`to_dict` writes one; ``to_dict``
writes a reference as its segments, so ``from_dict(to_dict(s))`` reproduces every number
of ``s`` bit for bit up to the degree round trip of headings, and :func:`to_toml` and
:func:`load` keep them.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import tomli_w

from twr.config.scenario import Scenario
from twr.config.tables import model_file
from twr.config.validation import shown, within
from twr.core.errors import ConfigError

_POSTURES = ("reference", "robot")
"""Tables whose ``start`` is a posture, its heading in degrees in a file."""


def from_dict(data: Mapping[str, Any]) -> Scenario:
    """Returns the scenario described by a parsed TOML document (headings in degrees)."""
    if not isinstance(data, Mapping):
        raise ConfigError("scenario", f"must be a table, got {type(data).__name__}")
    return Scenario(**_with_headings(data, math.radians))


def load(path: str | Path) -> Scenario:
    """Returns the scenario in the TOML file at ``path``.

    The file is UTF-8, with or without a byte-order mark. A file without a key (empty,
    or comments only) is refused: it would run the default scenario, which is more
    likely a mistake than a wish. A relative ``[robot] model`` or ``[reference]
    trajectory`` path is relative to the file (:func:`with_paths`).
    """
    path = Path(path)
    name = shown(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ConfigError("scenario", f"file not found: {name}") from None
    except IsADirectoryError:
        raise ConfigError("scenario", f"is a directory, not a TOML file: {name}") from None
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read {name}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError("scenario", f"{name} is not UTF-8 text (TOML must be)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", f"{name} is not valid TOML: {shown(exc)}") from None
    if not data:
        raise ConfigError(
            "scenario",
            f"{name} has no keys: give the tables and keys that differ from the defaults "
            "(docs/scenario.md), or at least a name",
        )
    return from_dict(with_paths(data, path.resolve().parent))


def with_paths(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """Returns the parsed document ``data`` with its relative file paths (``[robot] model``,
    ``[reference] trajectory``) taken relative to ``folder``, the scenario file's, not to
    the working directory."""
    robot = data.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("model"), str):
        try:
            robot["model"] = str(model_file(robot["model"], folder))
        except ValueError as exc:
            raise ConfigError("robot.model", str(exc)) from None
    reference = data.get("reference")
    if isinstance(reference, dict) and isinstance(reference.get("trajectory"), str):
        reference["trajectory"] = str(folder / reference["trajectory"])
    return data


def with_model(scenario: Scenario, path: str | Path) -> Scenario:
    """Returns ``scenario`` with the robot model ``path`` (``--model``: relative to the
    working directory) or a shipped model's name; a bad one is a ConfigError of robot.model."""
    try:
        robot = scenario.robot.replace(model=str(path))
    except ConfigError as exc:
        raise within("robot", exc) from None
    return scenario.replace(robot=robot)


def to_dict(s: Scenario) -> dict[str, Any]:
    """Returns the TOML document of ``s``: every table, headings in degrees, the
    reference as its segments (those of a named shape or a waypoint path) or its
    trajectory file (:meth:`~twr.config.reference.ReferenceConfig.file_keys`)."""
    doc = s.model_dump(mode="json", by_alias=True, exclude_none=True)
    keep = s.reference.file_keys()
    doc["reference"] = {k: v for k, v in doc["reference"].items() if k in keep}
    return _with_headings(doc, math.degrees)


def _with_headings(doc: Mapping[str, Any], convert: Callable[[float], float]) -> dict[str, Any]:
    """Returns ``doc`` with ``convert`` applied to the heading of each start posture.

    A posture that is not three numbers is left as it is, for validation to name.
    """
    doc = dict(doc)
    for table in _POSTURES:
        section = doc.get(table)
        start = section.get("start") if isinstance(section, Mapping) else None
        if isinstance(start, list | tuple) and len(start) == 3:
            heading = start[2]
            if isinstance(heading, int | float) and not isinstance(heading, bool):
                doc[table] = {**section, "start": [start[0], start[1], convert(heading)]}
    return doc


def to_toml(doc: Mapping[str, Any]) -> str:
    """Returns TOML text of a scenario document (:func:`to_dict`); floats round-trip exactly."""
    return tomli_w.dumps(doc)


def json_schema() -> dict[str, Any]:
    """Returns the JSON Schema of a scenario file (headings in degrees, ``"inf"`` limits)."""
    schema = Scenario.model_json_schema(by_alias=True, mode="validation")
    schema["title"] = "twr scenario file"
    schema["description"] = (Scenario.__doc__ or "").split("\n\n")[0]  # its first paragraph
    _drop_null(schema)
    return schema


def _drop_null(node: Any) -> None:
    """A file cannot say null: an optional key is a key that may be left out."""
    if isinstance(node, dict):
        branches = node.get("anyOf")
        if branches and {"type": "null"} in branches:
            rest = [b for b in branches if b != {"type": "null"}]
            del node["anyOf"]
            if len(rest) == 1:
                node.update(rest[0])
            else:
                node["anyOf"] = rest
            if node.get("default", 0) is None:
                del node["default"]
        for value in node.values():
            _drop_null(value)
    elif isinstance(node, list):
        for value in node:
            _drop_null(value)

"""The names and one-line descriptions of the built-in scenarios, read without the schema.

Each built-in is a TOML file shipped in ``twr/config/scenarios``, the format users write,
whose first line says ``# name: what it is``. Listing them reads those lines alone, so
``twr scenarios`` needs neither pydantic nor numerics; :mod:`twr.config.builtin` loads
the scenarios themselves.
"""

from __future__ import annotations

from importlib import resources
from importlib.abc import Traversable


def scenario_files() -> list[Traversable]:
    """Returns the shipped scenario files, by name."""
    entries = resources.files("twr.config.scenarios").iterdir()
    return sorted((e for e in entries if e.name.endswith(".toml")), key=lambda e: e.name)


def described(entry: Traversable) -> tuple[str, str]:
    """Returns (name, description) of a shipped file from its first line ``# name: what``."""
    first = entry.read_text(encoding="utf-8").splitlines()[0].lstrip("# ")
    name, _, what = first.partition(": ")
    return name, what


def catalog() -> list[tuple[str, str]]:
    """Returns (name, description) of every built-in scenario, by name."""
    return [described(entry) for entry in scenario_files()]

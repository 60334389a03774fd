"""The built-in scenarios: the TOML files shipped in ``twr/config/scenarios``.

They are written in the format users write, each described by its first line (``# name:
what``, :mod:`twr.config.catalog`): the paper's two batches, a figure-eight, and the
references users give (a reversal, stop-and-go, speed steps, a circle).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from twr.config.catalog import described, scenario_files
from twr.config.files import from_dict, load, with_paths
from twr.config.scenario import Scenario
from twr.core.errors import ConfigError


def _shipped() -> dict[str, tuple[str, Scenario]]:
    found = {}
    for entry in scenario_files():
        name, what = described(entry)
        data = tomllib.loads(entry.read_text(encoding="utf-8"))
        # A shipped trajectory file sits beside its scenario, as a user's does.
        scenario = from_dict(with_paths(data, Path(str(entry)).parent))
        if scenario.name != name:
            raise ValueError(f"{entry.name}: its first line names {name!r}, its name is "
                             f"{scenario.name!r}")
        found[name] = (what, scenario)
    return found


BUILTIN: dict[str, tuple[str, Scenario]] = _shipped()
"""Built-in scenarios: name -> (one-line description, scenario)."""


def resolve(name_or_path: str) -> Scenario:
    """Returns the built-in scenario of that name, or the one in that TOML file."""
    if name_or_path in BUILTIN:
        return BUILTIN[name_or_path][1]
    if name_or_path.endswith(".toml") or Path(name_or_path).exists():
        return load(name_or_path)
    raise ConfigError(
        "scenario",
        f"no built-in scenario or file {name_or_path!r}; built-in: {', '.join(BUILTIN)}",
    )

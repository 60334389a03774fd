"""The built-in scenarios: the TOML files shipped in ``twr/config/scenarios``.

They are written in the format users write, each described by its first line (``# name:
what``, :mod:`twr.config.catalog`): the paper's two batches, a figure-eight, and the
references users give (a reversal, stop-and-go, speed steps, a circle).
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterator, Mapping
from pathlib import Path

from twr.config.catalog import described, scenario_files
from twr.config.files import from_dict, load, with_paths
from twr.config.scenario import Scenario
from twr.core.errors import ConfigError


class _Shipped(Mapping[str, tuple[str, Scenario]]):
    """The shipped scenario files by name, each read and validated when first asked for:
    running one built-in neither reads the others nor pays for what they need (a trajectory
    file's spline)."""

    def __init__(self) -> None:
        self._files = {described(entry)[0]: entry for entry in scenario_files()}
        self._loaded: dict[str, tuple[str, Scenario]] = {}

    def __getitem__(self, name: str) -> tuple[str, Scenario]:
        if name not in self._loaded:
            entry = self._files[name]
            _, what = described(entry)
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            # A shipped trajectory file sits beside its scenario, as a user's does.
            scenario = from_dict(with_paths(data, Path(str(entry)).parent))
            if scenario.name != name:
                raise ValueError(f"{entry.name}: its first line names {name!r}, its name is "
                                 f"{scenario.name!r}")
            self._loaded[name] = (what, scenario)
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._files)

    def __len__(self) -> int:
        return len(self._files)


BUILTIN: Mapping[str, tuple[str, Scenario]] = _Shipped()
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

"""The built-in scenarios: the paper's two batches, a figure-eight, and the shipped TOML files."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

from twr.config.files import from_dict, load, with_paths
from twr.config.reference import PAPER_START, PAPER_TURN_RADIUS, ReferenceConfig
from twr.config.scenario import Scenario
from twr.config.tables import ControllerConfig, RobotConfig
from twr.core import reference as ref
from twr.core.errors import ConfigError

_PAPER_W = 1.0 / PAPER_TURN_RADIUS  # rad/s at 1 m/s
# The paper shows a straight run, a left turn of radius 1.27 m and a straight run
# (Fig. 4). A 90-degree turn reproduces the published error amplitudes; its
# 1.995 s is rounded to 2.0 s so that the segment ends fall on the 10 ms grid
# of the outer loop (then the feedforward equilibrium is exact on a sampled loop).
_PAPER_SEGMENTS = (
    ref.Segment(5.0, 1.0, 0.0),
    ref.Segment(2.0, 1.0, _PAPER_W),
    ref.Segment(13.0, 1.0, 0.0),
)


def _paper(name: str, robot_start: tuple[float, float, float]) -> Scenario:
    return Scenario(
        name=name,
        duration=20.0,
        reference=ReferenceConfig(start=PAPER_START, segments=_PAPER_SEGMENTS),
        robot=RobotConfig(start=robot_start, speed=1.0),
        controller=ControllerConfig(kind="paper"),
    )


def _figure8() -> Scenario:
    return Scenario(
        name="figure8",
        duration=30.0,
        reference=ReferenceConfig(start=(0.0, 0.0, 0.0), shape="figure8", v=0.8, radius=1.5),
        robot=RobotConfig(start=(0.0, 0.0, 0.0), speed=0.8),
        controller=ControllerConfig(kind="feedforward"),
    )


BUILTIN: dict[str, tuple[str, Scenario]] = {
    "paper-1": (
        "paper's first batch: both robots start at (1 m, 1 m, 90 deg), 1 m/s, 90 deg turn r=1.27 m",
        _paper("paper-1", PAPER_START),
    ),
    "paper-2": (
        "paper's second batch: same reference, TWR-A starts at (-5 m, 2 m, 90 deg)",
        _paper("paper-2", (-5.0, 2.0, math.pi / 2)),
    ),
    "figure8": (
        "figure-eight of two 1.5 m circles at 0.8 m/s from an identical start, feedforward",
        _figure8(),
    ),
}
"""Built-in scenarios: name -> (one-line description, scenario)."""


def _shipped() -> None:
    """Adds the scenario files shipped in ``twr/config/scenarios`` to :data:`BUILTIN`: the
    same format users write, each described by its first comment line ``# name: what``."""
    folder = resources.files("twr.config.scenarios")
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            text = entry.read_text(encoding="utf-8")
            first = text.splitlines()[0].lstrip("# ")
            scenario = from_dict(with_paths(tomllib.loads(text), Path(str(folder))))
            BUILTIN[scenario.name] = (first.split(": ", 1)[-1], scenario)


_shipped()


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

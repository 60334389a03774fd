"""Field types of the scenario tables: numbers, vectors, postures, limits and speeds.

Each type refuses what no scenario can mean (a bool or a string for a number, a list
of the wrong length, a speed no wheeled robot reaches) before a table's own checks run.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, Field, PlainSerializer, Strict, WithJsonSchema

MIN_TIMESTEP = 1e-5
"""Shortest physics step, s: below it MuJoCo's contacts gain nothing and a run never ends."""

MAX_TIMESTEP = 0.01
"""Longest physics step, s."""

MAX_STEPS = 10_000_000
"""Most physics steps in one run: 2.8 h at 1 ms, a 150 MB log at 100 Hz."""

LONGEST_RUN = MAX_STEPS * MAX_TIMESTEP
"""The longest run any scenario can ask for, s; a time beyond it is never reached."""

MAX_DISTANCE = 1e6
"""Farthest start from the origin along x or y, m (1000 km).

Positions are float64: within it their resolution is under a nanometre, far below the
micrometres that errors are reported in, and it is farther than any robot's test ground.
"""

MAX_SPEED = 343.0
"""The fastest forward speed of any robot a scenario may describe, m/s.

It is the speed of sound in air at 20 degC. No vehicle driven by its wheels has reached
it (the wheel-driven land speed record is about two thirds of it), and twr's robots are
driven by their wheels alone: a speed beyond it is a typing error, not a robot. Speeds
under it but beyond one robot's limits are valid scenarios; the run flags them
(``reference_feasible``).
"""

Number = Annotated[float, Strict()]
"""A finite float or integer; not a bool, not a string."""

NonNegative = Annotated[float, Strict(), Field(ge=0.0)]
"""A finite number >= 0."""

Positive = Annotated[float, Strict(), Field(gt=0.0)]
"""A finite number > 0."""


def vector(count: int, what: str = "") -> BeforeValidator:
    """Returns a check that refuses a list of the wrong length at the list itself (not at
    a missing item); ``what`` names its items in the message."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != count:
            raise ValueError(f"needs a list of {count} numbers{what}, got {list(value)!r}")
        return value

    return BeforeValidator(check)


def _ceiling(limit: float, unit: str, reason: str) -> tuple[AfterValidator, WithJsonSchema]:
    """Returns the check and the schema of a number of magnitude at most ``limit``."""

    def check(value: float) -> float:
        if abs(value) > limit:
            raise ValueError(f"must be in [-{limit:g}, {limit:g}] {unit} ({reason}), got {value!r}")
        return value

    return AfterValidator(check), WithJsonSchema(
        {"type": "number", "minimum": -limit, "maximum": limit}
    )


Coordinate = Annotated[float, Strict(), *_ceiling(MAX_DISTANCE, "m", "1000 km from the origin")]
"""A start position along x or y, m, of magnitude at most :data:`MAX_DISTANCE`."""

Posture = Annotated[tuple[Coordinate, Coordinate, Number], vector(3, " [x m, y m, heading deg]")]
"""``(x m, y m, heading rad)``; a file gives ``[x m, y m, heading deg]``."""


def file_posture(posture: tuple[float, float, float]) -> list[float]:
    """Returns a posture as a file gives it, heading in degrees."""
    return [posture[0], posture[1], math.degrees(posture[2])]


Speed = Annotated[
    float,
    Strict(),
    *_ceiling(MAX_SPEED, "m/s", "no wheel-driven robot reaches the speed of sound"),
]
"""A forward speed, m/s, of magnitude at most :data:`MAX_SPEED`."""


def _inf_in(value: Any) -> Any:
    if isinstance(value, str) and value.strip().lower() in ("inf", "+inf"):
        return math.inf
    return value


def _inf_out(value: float) -> float | str:
    return value if math.isfinite(value) else "inf"


Limit = Annotated[
    float,
    Strict(),
    Field(gt=0.0, allow_inf_nan=True),
    BeforeValidator(_inf_in, json_schema_input_type=Annotated[float, Field(gt=0)] | Literal["inf"]),
    PlainSerializer(_inf_out),
]
"""A positive limit that may be infinite (``"inf"`` in a file: no limit)."""

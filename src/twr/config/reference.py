"""The ``[reference]`` table: TWR-B's start and its trajectory, as segments or a named shape."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal, Self

from pydantic import ConfigDict, Field, PlainSerializer, model_validator

from twr.config.fields import LONGEST_RUN, Number, Posture, Speed, file_posture
from twr.config.table import Table
from twr.core import reference as ref
from twr.core.errors import ConfigError

PAPER_TURN_RADIUS = 1.27
"""Turning radius of the paper's reference, m (section IV)."""

PAPER_START = (1.0, 1.0, math.pi / 2)
"""Start posture of both robots in the paper's first batch, eq. (48): (x m, y m, psi rad)."""

SHAPE_KEYS = ("v", "radius", "direction")
"""Keys of ``[reference]`` that belong to a named shape."""


class _Segment(Table):
    """A piece of constant velocity of the reference (held as a twr.core.reference.Segment)."""

    model_config = ConfigDict(from_attributes=True)

    duration: Number = Field(
        1.0,
        description="How long the segment lasts, s; at most the longest run (the last segment "
        "holds past its end anyway).",
        gt=0.0,
        le=LONGEST_RUN,
    )
    v: Speed = Field(0.0, description="Forward speed, m/s.")
    w: Number = Field(0.0, description="Yaw rate, rad/s (positive turns left).")


def _segments(value: tuple[_Segment, ...]) -> tuple[ref.Segment, ...]:
    return tuple(ref.Segment(s.duration, s.v, s.w) for s in value)


Segments = Annotated[
    tuple[_Segment, ...],
    Field(min_length=1),
    PlainSerializer(lambda segs: [{"duration": s.duration, "v": s.v, "w": s.w} for s in segs]),
]
"""Segments as validated; :class:`ReferenceConfig` holds them as reference ``Segment``."""


class ReferenceConfig(Table):
    """TWR-B: start posture and constant-velocity segments, or a named shape.

    The start heading is radians here (degrees in a file). With ``shape``, the segments
    are built from it (``v``, ``radius``, ``direction``); otherwise ``segments`` are
    given and ``v``, ``radius``, ``direction`` are unused.
    """

    start: Posture = Field(
        PAPER_START,
        description="Start posture of TWR-B: [x m, y m, heading deg], heading CCW from +x.",
        json_schema_extra={"default": file_posture(PAPER_START)},
    )
    segments: Segments = Field(
        (ref.Segment(1.0, 1.0, 0.0),),
        json_schema_extra={"default": [{"duration": 1.0, "v": 1.0, "w": 0.0}]},
        description=(
            "Constant-velocity pieces in order; past the last, the last holds (or, if periodic, "
            "the list repeats). Not with shape."
        ),
    )
    shape: Literal[tuple(ref.SHAPES)] | None = Field(
        None,
        description="A named trajectory instead of segments: line (straight on), circle (one lap, "
        "then around again), figure8 (a left lap then a right lap, touching at the start).",
    )
    v: Speed = Field(1.0, description="Speed along the shape, m/s, non-zero; with shape only.")
    radius: Number = Field(
        PAPER_TURN_RADIUS,
        description=(
            "Circle radius of a circle, and of each lobe of a figure8, m; a line has none and "
            "ignores it. With shape only."
        ),
        gt=0.0,
    )
    direction: Literal["left", "right"] = Field(
        "left",
        description=(
            "Turning direction of a circle (left = CCW); with shape only, others ignore it."
        ),
    )
    periodic: bool = Field(
        False,
        description=(
            "Repeat the segments rather than hold the last one. Default true for figure8 (a "
            "periodic line or circle retraces the same path)."
        ),
        strict=True,
    )

    @model_validator(mode="before")
    @classmethod
    def _one_source(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            if "shape" in data and "segments" in data:
                raise ConfigError("shape", "give either segments or shape, not both")
            if data.get("shape") is None and (given := [k for k in SHAPE_KEYS if k in data]):
                raise ConfigError(given[0], "is a key of a named shape; give shape too")
        return data

    @model_validator(mode="after")
    def _build(self) -> Self:
        if self.shape is None:
            segments = _segments(self.segments)
            periodic = self.periodic
        else:
            if self.v == 0.0:
                raise ConfigError("v", "must be non-zero for a shape")
            kwargs: dict[str, Any] = {"v": self.v}
            if self.shape in ("circle", "figure8"):
                kwargs["radius"] = self.radius
            if self.shape == "circle":
                kwargs["direction"] = self.direction
            segments = ref.SHAPES[self.shape](**kwargs)
            lap = sum(s.duration for s in segments)
            if lap > LONGEST_RUN:
                raise ConfigError(
                    "v",
                    f"must be at least {abs(self.v) * lap / LONGEST_RUN:.3g} m/s for a radius of "
                    f"{self.radius:g} m, or a lap outlasts the longest run ({LONGEST_RUN:g} s); "
                    f"got {self.v!r}",
                )
            periodic = self.periodic or (
                "periodic" not in self.model_fields_set and self.shape in ref.PERIODIC_SHAPES
            )
        # Derived values of a frozen model, set once while it is being validated.
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "periodic", periodic)
        return self

    def build(self) -> ref.Reference:
        """Returns the reference trajectory."""
        return ref.Reference(self.start, self.segments, periodic=self.periodic)

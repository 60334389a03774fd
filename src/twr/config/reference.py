"""The ``[reference]`` table: TWR-B's start and trajectory, in one of four kinds.

Segments (constant yaw rate, the speed constant or ramping), a named shape, a waypoint
path, or a trajectory file (:mod:`twr.config.trajectory`); docs/reference.md describes
each. Whatever the kind, the table builds a :class:`twr.control.observation.ReferenceView`
(:meth:`ReferenceConfig.build`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Self

from pydantic import ConfigDict, Field, PlainSerializer, PrivateAttr, Strict, model_validator

from twr.config.fields import (
    LONGEST_RUN,
    MAX_SPEED,
    Coordinate,
    NonNegative,
    Number,
    Positive,
    Posture,
    Speed,
    file_posture,
    vector,
)
from twr.config.table import Table
from twr.config.trajectory import Samples, jump_violation, read_samples
from twr.config.validation import shown
from twr.core import reference as ref
from twr.core.errors import ConfigError

PAPER_TURN_RADIUS = 1.27
"""Turning radius of the paper's reference, m (section IV)."""

PAPER_START = (1.0, 1.0, math.pi / 2)
"""Start posture of both robots in the paper's first batch, eq. (48): (x m, y m, psi rad)."""

SHAPE_KEYS = ("v", "radius", "direction")
"""Keys of ``[reference]`` that belong to a named shape."""

WAYPOINT_KEYS = ("speed", "corner_radius", "accel", "turn_rate", "wait")
"""Keys of ``[reference]`` that belong to a waypoint path."""

TRAJECTORY_KEYS = ("smoothing",)
"""Keys of ``[reference]`` that belong to a trajectory file."""

SOURCES = {"segments": (), "shape": SHAPE_KEYS, "waypoints": WAYPOINT_KEYS,
           "trajectory": TRAJECTORY_KEYS}  # fmt: skip
"""The kinds of reference, each by the key that gives it, and the keys that belong to it."""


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
    v: Speed = Field(0.0, description="Forward speed, m/s (at the start, with v_end).")
    w: Number = Field(0.0, description="Yaw rate, rad/s (positive turns left).")
    v_end: Speed | None = Field(
        None,
        description="Speed at the end, m/s: the speed ramps linearly from v to it over the "
        "segment (a constant acceleration); left out, the speed stays v.",
    )


def _segments(value: tuple[_Segment, ...]) -> tuple[ref.Segment, ...]:
    return tuple(ref.Segment(s.duration, s.v, s.w, s.v_end) for s in value)


def _segment_doc(s: ref.Segment) -> dict[str, float]:
    doc = {"duration": s.duration, "v": s.v, "w": s.w}
    return doc if s.v_end is None else doc | {"v_end": s.v_end}


Segments = Annotated[
    tuple[_Segment, ...],
    Field(min_length=1),
    PlainSerializer(lambda segs: [_segment_doc(s) for s in segs]),
]
"""Segments as validated; :class:`ReferenceConfig` holds them as reference ``Segment``."""


@functools.lru_cache(maxsize=8)
def _sampled(samples: Samples, smoothing: float) -> ref.SampledTrajectory:
    """Returns the splines through a file's samples (fitted once per file and smoothing)."""
    return ref.SampledTrajectory(samples.t, samples.x, samples.y, samples.psi, smoothing=smoothing)


class ReferenceConfig(Table):
    """TWR-B: its start and its trajectory, from segments, a named shape, waypoints or a
    trajectory file (one of them; segments by default).

    The start heading is radians here (degrees in a file). A waypoint path and a trajectory
    file give their own start (the first waypoint, heading along the first leg; the first
    sample); after validation :attr:`start` holds it, and for a waypoint path
    :attr:`segments` hold its pieces, as for a shape.
    """

    start: Posture = Field(
        PAPER_START,
        description="Start posture of TWR-B: [x m, y m, heading deg], heading CCW from +x. Not "
        "with waypoints or trajectory, which give their own.",
        json_schema_extra={"default": file_posture(PAPER_START)},
    )
    segments: Segments = Field(
        (ref.Segment(1.0, 1.0, 0.0),),
        json_schema_extra={"default": [{"duration": 1.0, "v": 1.0, "w": 0.0}]},
        description=(
            "Pieces of constant yaw rate in order, the speed constant or ramping to v_end; past "
            "the last, its end speed and yaw rate hold (or, if periodic, the list repeats)."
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
    waypoints: (
        Annotated[
            tuple[Annotated[tuple[Coordinate, Coordinate], vector(2, " [x m, y m]")], ...],
            Field(min_length=2),
        ]
        | None
    ) = Field(
        None,
        description="A path instead of segments: [[x m, y m], ...], at least 2, driven in "
        "straight lines from rest to rest, its corners rounded (corner_radius) or turned on the "
        "spot.",
    )
    speed: Annotated[float, Strict(), Field(gt=0.0, le=MAX_SPEED)] = Field(
        0.5,
        description="Cruise speed along the waypoints, m/s (lower where a leg is too short to "
        "reach it); with waypoints only.",
    )
    corner_radius: NonNegative = Field(
        0.0,
        description="Radius of the arc each corner is rounded to, m, driven at the cruise speed; 0 "
        "stops at each corner and turns on the spot. With waypoints only.",
    )
    accel: Positive = Field(
        0.5,
        description="Acceleration of the waypoint path's speed ramps, m/s^2; with waypoints "
        "only. Above the robot's lean-limited acceleration the run flags the reference "
        "infeasible.",
    )
    turn_rate: Positive = Field(
        1.0,
        description="Yaw rate of a turn on the spot, rad/s (corner_radius 0); with waypoints only.",
    )
    wait: Annotated[NonNegative, Field(le=LONGEST_RUN)] = Field(
        0.0,
        description="Time TWR-B stands at the first waypoint before it drives, s: a balancing "
        "robot leans before it accelerates, and cannot lean ahead of a start at 0. With "
        "waypoints only.",
    )
    trajectory: str | None = Field(
        None,
        description="A CSV file instead of segments, relative to the scenario file: a header "
        "row naming the columns t, x, y and optionally psi, then one sample a row, in s, m, m, "
        "rad (docs/reference.md). TWR-B follows smoothing splines through the samples.",
        strict=True,
    )
    smoothing: NonNegative = Field(
        0.0,
        description="RMS distance the trajectory's splines may keep from its samples, m (rad "
        "for psi); 0 passes through them. With trajectory only.",
    )

    _samples: Samples | None = PrivateAttr(None)

    @model_validator(mode="before")
    @classmethod
    def _one_source(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            given = [k for k in SOURCES if data.get(k) is not None]
            if len(given) > 1:
                raise ConfigError(given[1], f"give one of {', '.join(SOURCES)}, not "
                                  f"{given[0]} and {given[1]}")  # fmt: skip
            source = given[0] if given else "segments"
            for other, owned in SOURCES.items():
                if other != source and (stray := [k for k in owned if k in data]):
                    raise ConfigError(stray[0], f"is a key of {other}; give {other} too")
            if source in ("waypoints", "trajectory"):
                for key in ("start", "periodic"):
                    if key in data:
                        raise ConfigError(key, f"is given by the {source}: leave it out")
        return data

    @model_validator(mode="after")
    def _build(self) -> Self:
        periodic = self.periodic
        start = self.start
        samples = None
        if self.shape is not None:
            segments = self._shape_segments()
            periodic = self.periodic or (
                "periodic" not in self.model_fields_set and self.shape in ref.PERIODIC_SHAPES
            )
        elif self.waypoints is not None:
            try:
                start, segments = ref.waypoint_segments(
                    self.waypoints, speed=self.speed, corner_radius=self.corner_radius,
                    accel=self.accel, turn_rate=self.turn_rate, wait=self.wait,
                )  # fmt: skip
            except ValueError as exc:
                raise ConfigError("waypoints", str(exc)) from None
            if sum(s.duration for s in segments) > LONGEST_RUN:
                raise ConfigError("speed", f"drives the path in more than the longest run "
                                  f"({LONGEST_RUN:g} s); got {self.speed!r}")  # fmt: skip
        elif self.trajectory is not None:
            samples = read_samples(self.trajectory)
            segments = ()
            start = _sampled(samples, self.smoothing).start_posture
        else:
            segments = _segments(self.segments)
        # Derived values of a frozen model, set once while it is being validated.
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "periodic", periodic)
        object.__setattr__(self, "start", tuple(float(p) for p in start))
        self._samples = samples
        return self

    def _shape_segments(self) -> tuple[ref.Segment, ...]:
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
        return segments

    @property
    def kind(self) -> str:
        """Returns the kind of reference: segments, shape, waypoints or trajectory."""
        given = [k for k in SOURCES if k != "segments" and getattr(self, k) is not None]
        return given[0] if given else "segments"

    def file_keys(self) -> set[str]:
        """Returns the keys a file needs to give this reference again: a trajectory file
        and its smoothing, or the segments (those of a shape or a waypoint path too)."""
        if self.kind == "trajectory":
            return {"trajectory", "smoothing"}
        return {"start", "segments"} | ({"periodic"} if self.periodic else set())

    def speed_violation(self, v_max: float) -> str | None:
        """Returns the first jump between a trajectory file's samples faster than ``v_max``
        m/s, as a message naming its row and columns; None if none (or no file)."""
        if self._samples is None:
            return None
        return jump_violation(self._samples, shown(Path(self.trajectory).name), v_max)

    def build(self) -> ref.Reference | ref.SampledTrajectory:
        """Returns the reference trajectory."""
        if self._samples is not None:
            return _sampled(self._samples, self.smoothing)
        return ref.Reference(self.start, self.segments, periodic=self.periodic)

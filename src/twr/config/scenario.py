"""Scenarios: typed, validated run descriptions, from TOML files or built in.

Every table of a scenario file is a pydantic model here; docs/scenario.md lists every
key with its unit, default and allowed range (generated from these models by
``scripts/scenario_docs.py``), and :func:`json_schema` gives the file's JSON Schema.
Every key has a default and unknown keys are errors. Bad input, whether read from a
file or built in code (``Scenario(duration=-1.0)``), raises
:class:`twr.core.errors.ConfigError` naming the field, e.g. ``reference.segments[1].duration``.

Units are SI, with one exception: headings (the third element of a start posture) are
degrees in files and radians in the models. :func:`from_dict` reads a parsed file,
:func:`to_dict` writes one; ``to_dict`` writes a reference as its segments, so
``from_dict(to_dict(s))`` reproduces every number of ``s`` bit for bit up to the
degree round trip of headings, and :func:`to_toml` and :func:`load` keep them.

.. code-block:: toml

    name = "my-run"
    duration = 20.0                # s
    [reference]                    # TWR-B
    start = [1.0, 1.0, 90.0]       # x m, y m, heading deg
    segments = [{ duration = 3.0, v = 1.0, w = 0.0 }]   # s, m/s, rad/s
    # or: shape = "line" | "circle" | "figure8", v = m/s, radius = m, direction = "left"
    [robot]                        # TWR-A
    start = [-5.0, 2.0, 90.0]
    speed = 1.0                    # m/s
    [controller]
    kind = "paper"                 # paper | feedforward | scheduled | kanayama | preview
    v_max = 2.0                    # m/s, "inf" allowed
    [[push]]                       # any number of pushes on the chassis
    force_n = 20.0                 # N
    start_s = 8.0                  # s
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, Self, get_args, get_origin

import tomli_w
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PlainSerializer,
    Strict,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.fields import FieldInfo

from twr.control.laws import KANAYAMA_GAINS, KINDS, PAPER_Q, PAPER_R
from twr.core import reference as ref
from twr.core.errors import ConfigError

PLANTS = ("mujoco", "kinematic")
"""Names of the plants: the balancing robot in MuJoCo, and the ideal unicycle."""

PUSH_FRAMES = ("robot", "world")
"""Frames of a push direction: relative to the robot's heading at the push's start, or to +x."""

ESTIMATORS = ("true", "complementary", "kalman")
"""Sources of the inner loop's state: the simulator's true state, or an estimator on sensors."""

MAX_SLOPE_DEG = 45.0
"""Steepest ground slope accepted, degrees (beyond it no wheel friction holds a robot)."""

PAPER_TURN_RADIUS = 1.27
"""Turning radius of the paper's reference, m (section IV)."""

SHIPPED_MODELS = ("twr", "mini")
"""Robot models shipped in ``models/`` that ``[robot] model`` may name without a path."""

_MIN_TIMESTEP = 1e-5  # s: below it MuJoCo's contacts gain nothing and a run never ends
_MAX_TIMESTEP = 0.01  # s
_MAX_STEPS = 1e7  # physics steps in one run: 2.8 h at 1 ms, a 150 MB log at 100 Hz
_MIN_ENCODER_COUNTS = 8  # counts per revolution: fewer cannot resolve a balancing wheel
_MAX_LATENCY_PERIODS = 1000

# --- field types ----------------------------------------------------------------------------

Number = Annotated[float, Strict()]
"""A finite float or integer; not a bool, not a string."""


def _vector(count: int, what: str = "") -> BeforeValidator:
    """Refuses a list of the wrong length at the list itself (not at a missing item)."""

    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != count:
            raise ValueError(f"needs a list of {count} numbers{what}, got {list(value)!r}")
        return value

    return BeforeValidator(check)


Posture = Annotated[
    tuple[Number, Number, Number],
    _vector(3, " [x m, y m, heading deg]"),
]
"""``(x m, y m, heading rad)``; a file gives ``[x m, y m, heading deg]`` (:func:`from_dict`)."""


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


# --- models ---------------------------------------------------------------------------------


class _Config(BaseModel):
    """A table of a scenario: frozen, no unknown keys, validated also when built in code."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, allow_inf_nan=False, validate_by_name=True
    )

    def __init__(self, **data: Any):
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise _config_error(exc, type(self)) from None

    def replace(self, **changes: Any) -> Self:
        """Returns a copy with fields replaced, validated again."""
        kept = {name: getattr(self, name) for name in self.model_fields_set}
        return type(self)(**(kept | changes))


class _Segment(_Config):
    """A piece of constant velocity of the reference (held as a twr.core.reference.Segment)."""

    model_config = ConfigDict(from_attributes=True)

    duration: Number = Field(1.0, description="How long the segment lasts, s.", gt=0.0)
    v: Number = Field(0.0, description="Forward speed, m/s.")
    w: Number = Field(0.0, description="Yaw rate, rad/s (positive turns left).")


def _segments(value: tuple[_Segment, ...]) -> tuple[ref.Segment, ...]:
    return tuple(ref.Segment(s.duration, s.v, s.w) for s in value)


Segments = Annotated[
    tuple[_Segment, ...],
    Field(min_length=1),
    PlainSerializer(lambda segs: [{"duration": s.duration, "v": s.v, "w": s.w} for s in segs]),
]
"""Segments as validated; :class:`ReferenceConfig` holds them as reference ``Segment``."""

_PAPER_START = (1.0, 1.0, math.pi / 2)  # eq. (48)


def _file_posture(posture: tuple[float, float, float]) -> list[float]:
    """Returns a posture as a file gives it, heading in degrees."""
    return [posture[0], posture[1], math.degrees(posture[2])]


_SHAPE_KEYS = ("v", "radius", "direction")


class ReferenceConfig(_Config):
    """TWR-B: start posture and constant-velocity segments, or a named shape.

    The start heading is radians here (degrees in a file). With ``shape``, the segments
    are built from it (``v``, ``radius``, ``direction``); otherwise ``segments`` are
    given and ``v``, ``radius``, ``direction`` are unused.
    """

    start: Posture = Field(
        _PAPER_START,
        description="Start posture of TWR-B: [x m, y m, heading deg], heading CCW from +x.",
        json_schema_extra={"default": _file_posture(_PAPER_START)},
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
    v: Number = Field(1.0, description="Speed along the shape, m/s, non-zero; with shape only.")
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
            if data.get("shape") is None and (given := [k for k in _SHAPE_KEYS if k in data]):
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


class RobotConfig(_Config):
    """TWR-A: start posture (heading in radians here, degrees in a file) and initial speed."""

    start: Posture = Field(
        _PAPER_START,
        description="Start posture of TWR-A: [x m, y m, heading deg].",
        json_schema_extra={"default": _file_posture(_PAPER_START)},
    )
    speed: Number = Field(1.0, description="Initial forward speed, m/s.")
    torque_limit: Number | None = Field(
        None,
        description="Torque limit of each wheel motor, N m; absent: the model's actuator limit.",
        gt=0.0,
    )
    model: str | None = Field(
        None,
        description="MJCF file of the robot alone, which twr places on its own floor "
        "(models/README.md: the model contract), or the name of a shipped model: "
        f"{', '.join(SHIPPED_MODELS)}. A relative path is relative to the scenario file; the "
        "absolute path is kept. Absent: twr (TWR-A).",
        strict=True,
    )

    @field_validator("model")
    @classmethod
    def _model_file(cls, value: str | None) -> str | None:
        return None if value is None else str(model_file(value))


NonNegative = Annotated[float, Strict(), Field(ge=0.0)]
Positive = Annotated[float, Strict(), Field(gt=0.0)]


class ControllerConfig(_Config):
    """The tracking controller (outer loop) and its limits."""

    kind: Literal[KINDS] = Field(
        "paper",
        description="Tracking law: paper (the paper's LQR), feedforward (LQR plus the reference's "
        "velocities), scheduled (LQR redesigned along the reference), kanayama (Kanayama's "
        "nonlinear law), preview (feedforward of the reference's future, planned for the "
        "robot's delay and acceleration).",
    )
    Q: Annotated[tuple[NonNegative, NonNegative, NonNegative], _vector(3)] = Field(
        PAPER_Q,
        description=(
            "Diagonal of the LQR state weight on the errors [x_e 1/m^2, y_e 1/m^2, psi_e 1/rad^2]."
        ),
    )
    R: Annotated[tuple[Positive, Positive], _vector(2)] = Field(
        PAPER_R,
        description="Diagonal of the LQR input weight [v s^2/m^2, w s^2/rad^2]; positive definite.",
    )
    gains: Annotated[tuple[Positive, Positive, Positive], _vector(3)] = Field(
        KANAYAMA_GAINS,
        description="Kanayama's gains [K_x 1/s, K_y 1/m^2, K_theta 1/m]; kanayama only.",
    )
    v_max: Limit = Field(2.0, description='Forward speed command limit, m/s; "inf": none.')
    w_max: Limit = Field(3.0, description='Yaw rate command limit, rad/s; "inf": none.')
    rate_hz: Number = Field(
        100.0,
        description="Outer loop rate, Hz; its period is a whole number of physics steps.",
        gt=0.0,
    )
    preview_s: Number | None = Field(
        None,
        description="preview only: the window over which the law spreads a speed change, s "
        "(a step of dv becomes a ramp of dv / preview_s); default: v_max over the robot's "
        "lean-limited acceleration. None on the kinematic plant, which has no such limit.",
        gt=0.0,
        le=60.0,
    )


class SimulationConfig(_Config):
    """Rates and limits of the simulation."""

    timestep: Number = Field(
        0.001, description="Physics step, s.", ge=_MIN_TIMESTEP, le=_MAX_TIMESTEP
    )
    inner_rate_hz: Number = Field(
        500.0,
        description=(
            "Balance controller (inner loop) rate, Hz; its period is a whole number of physics "
            "steps."
        ),
        gt=0.0,
    )
    pitch_limit_deg: Number = Field(
        45.0, description="Pitch beyond which the robot has fallen, deg.", gt=0.0, lt=90.0
    )


class PushConfig(_Config):
    """A constant force on the chassis centre of mass, horizontal, for a while."""

    force_n: Number = Field(0.0, description="Force, N.", ge=0.0)
    start_s: Number = Field(0.0, description="Time the push starts, s.", ge=0.0)
    duration_s: Number = Field(0.1, description="How long it lasts, s.", gt=0.0)
    direction_deg: Number = Field(
        0.0, description="Direction, deg, CCW; 0 in the robot frame pushes forward (from behind)."
    )
    frame: Literal[PUSH_FRAMES] = Field(
        "robot",
        description="robot: direction relative to the heading at start_s; world: relative to +x.",
    )

    @property
    def impulse(self) -> float:
        """Returns the impulse of the push, N s."""
        return self.force_n * self.duration_s


class SensorsConfig(_Config):
    """Sensor imperfections: white noise per sample, encoder quantization, latency."""

    gyro_noise: Number = Field(
        0.0, description="Gyro white noise, rad/s, std per sample and axis.", ge=0.0
    )
    accel_noise: Number = Field(
        0.0, description="Accelerometer white noise, m/s^2, std per sample and axis.", ge=0.0
    )
    encoder_counts: Annotated[int, Strict()] = Field(
        0,
        description=(
            f"Encoder counts per wheel revolution; 0 = ideal angle, else >= {_MIN_ENCODER_COUNTS}."
        ),
        ge=0,
    )
    latency_ms: Number = Field(
        0.0,
        description=f"Delay of IMU and encoders, ms; a whole number (<= {_MAX_LATENCY_PERIODS}) of "
        "inner-loop periods.",
        ge=0.0,
    )
    pose_noise_m: Number = Field(
        0.0, description="White noise on the x and y the tracking law sees, m, std.", ge=0.0
    )
    pose_noise_deg: Number = Field(
        0.0, description="White noise on the heading the tracking law sees, deg, std.", ge=0.0
    )

    @field_validator("encoder_counts")
    @classmethod
    def _resolvable(cls, counts: int) -> int:
        if 0 < counts < _MIN_ENCODER_COUNTS:
            raise ValueError(
                f"must be 0 (ideal) or >= {_MIN_ENCODER_COUNTS} counts per revolution, got {counts}"
            )
        return counts

    @property
    def imu_or_encoders_imperfect(self) -> bool:
        """Returns True if any inner-loop sensor (IMU, encoders) is not ideal."""
        return bool(self.gyro_noise or self.accel_noise or self.encoder_counts or self.latency_ms)

    @property
    def pose_noisy(self) -> bool:
        """Returns True if the posture seen by the tracking law is noisy."""
        return bool(self.pose_noise_m or self.pose_noise_deg)


class EstimatorConfig(_Config):
    """Where the inner loop's state comes from: the simulator, or an estimator on sensors."""

    kind: Literal[ESTIMATORS] = Field(
        "true",
        description="true: the simulator's state (ideal sensors only); complementary or kalman: "
        "an estimator on the [sensors].",
    )
    tau_s: Number = Field(
        0.1, description="Crossover time constant of the complementary filter (pitch), s.", gt=0.0
    )


class MismatchConfig(_Config):
    """Scale factors of the simulated robot against the nominal design model."""

    chassis_mass_scale: Number = Field(
        1.0, description="Chassis mass of the simulated robot over the nominal one.", ge=0.2, le=5.0
    )
    com_height_scale: Number = Field(
        1.0, description="Chassis centre-of-mass height over the nominal one.", ge=0.2, le=5.0
    )
    wheel_radius_scale: Number = Field(
        1.0, description="Wheel radius over the nominal one.", ge=0.5, le=2.0
    )

    @property
    def nominal(self) -> bool:
        """Returns True if the simulated robot is the nominal one."""
        return (self.chassis_mass_scale, self.com_height_scale, self.wheel_radius_scale) == (
            1.0,
            1.0,
            1.0,
        )


class GroundConfig(_Config):
    """The floor: a slope (by tilting gravity) and the friction of every contact."""

    slope_deg: Number = Field(
        0.0,
        description="Slope, deg, uphill positive along slope_direction_deg.",
        ge=-MAX_SLOPE_DEG,
        le=MAX_SLOPE_DEG,
    )
    slope_direction_deg: Number = Field(
        0.0, description="World direction that climbs, deg, CCW from +x."
    )
    friction: Number | None = Field(
        None,
        description="Sliding friction coefficient of every contact; absent: the model's.",
        gt=0.0,
    )

    @property
    def flat(self) -> bool:
        """Returns True if the ground is the model's own (level, model friction)."""
        return self.slope_deg == 0.0 and self.friction is None


class BalanceConfig(_Config):
    """The inner loop's integral action on the forward speed (twr.control.balance, LQI)."""

    integral_weight: Number = Field(
        10.0,
        description=(
            "LQR weight on the integral of the speed error (LQI), 1/m^2; 0 = the proportional LQR"
            " alone."
        ),
        ge=0.0,
    )


def _push_tables(value: Any) -> Any:
    return [value] if isinstance(value, Mapping) else value  # a single [push] table


class Scenario(_Config):
    """A complete run description."""

    name: str = Field("scenario", description="Name of the run (in outputs and logs).", strict=True)
    duration: Number = Field(
        20.0, description=f"Simulated time, s; at most {_MAX_STEPS:.0e} physics steps.", gt=0.0
    )
    seed: Annotated[int, Strict()] = Field(
        0, description="Seed of every random draw of the run (noise).", ge=0
    )
    reference: ReferenceConfig = Field(
        default_factory=ReferenceConfig, description="TWR-B, the reference robot."
    )
    robot: RobotConfig = Field(
        default_factory=RobotConfig, description="TWR-A, the balancing robot."
    )
    controller: ControllerConfig = Field(
        default_factory=ControllerConfig, description="The tracking controller."
    )
    simulation: SimulationConfig = Field(
        default_factory=SimulationConfig, description="Rates and limits."
    )
    pushes: Annotated[tuple[PushConfig, ...], BeforeValidator(_push_tables)] = Field(
        (), description="Pushes on the chassis centre of mass ([[push]] tables).", alias="push"
    )
    sensors: SensorsConfig = Field(
        default_factory=SensorsConfig, description="What the inner loop measures."
    )
    estimator: EstimatorConfig = Field(
        default_factory=EstimatorConfig, description="The inner loop's state source."
    )
    mismatch: MismatchConfig = Field(
        default_factory=MismatchConfig,
        description="The simulated robot against the nominal one the controllers use.",
    )
    ground: GroundConfig = Field(default_factory=GroundConfig, description="The floor.")
    balance: BalanceConfig = Field(default_factory=BalanceConfig, description="Inner loop options.")

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        """Checks the relations between fields that a single field cannot."""
        sim = self.simulation
        if self.duration / sim.timestep > _MAX_STEPS:
            raise ConfigError(
                "duration",
                f"{self.duration:g} s is more than {_MAX_STEPS:.0e} physics steps of "
                f"{sim.timestep:g} s",
            )
        for name, rate in (
            ("controller.rate_hz", self.controller.rate_hz),
            ("simulation.inner_rate_hz", sim.inner_rate_hz),
        ):
            steps = 1.0 / (rate * sim.timestep)
            if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
                raise ConfigError(
                    name,
                    f"period must be a whole number of physics steps of {sim.timestep:g} s, "
                    f"got {rate:g} Hz",
                )
        sen = self.sensors
        inner_ms = 1000.0 / sim.inner_rate_hz
        periods = sen.latency_ms / inner_ms
        if abs(periods - round(periods)) > 1e-6 or periods > _MAX_LATENCY_PERIODS:
            raise ConfigError(
                "sensors.latency_ms",
                f"must be a whole number (<= {_MAX_LATENCY_PERIODS}) of inner-loop periods of "
                f"{inner_ms:g} ms, got {sen.latency_ms:g}",
            )
        if self.estimator.kind == "true" and sen.imu_or_encoders_imperfect:
            raise ConfigError(
                "estimator.kind",
                "is 'true' (the simulator's state), which ignores the [sensors] noise, encoder "
                "counts and latency given; choose complementary or kalman",
            )
        return self

    def with_controller(self, **changes: Any) -> Scenario:
        """Returns a copy with controller fields replaced, validated again."""
        try:
            controller = self.controller.replace(**changes)
        except ConfigError as exc:
            raise _within("controller", exc) from None
        return self.replace(controller=controller)


# --- errors ---------------------------------------------------------------------------------


def _location(loc: tuple[str | int, ...]) -> str:
    """Returns ``a.b[1].c`` for the pydantic location ``("a", "b", 1, "c")``."""
    text = ""
    for part in loc:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _within(table: str, exc: ConfigError) -> ConfigError:
    """Returns ``exc`` (naming a field of ``table``) naming it from the top of the scenario."""
    message = str(exc)[len(exc.field) + 2 :]
    return ConfigError(f"{table}.{exc.field}" if table else exc.field, message)


def _keys(model: type[BaseModel]) -> dict[str, FieldInfo]:
    """Returns the fields of ``model`` by their key in a file."""
    return {f.alias or name: f for name, f in model.model_fields.items()}


def _table(annotation: Any) -> type[BaseModel] | None:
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
        table = _table(field.annotation) if field is not None else model
        field = _keys(table).get(part) if table is not None else None
        if field is None:
            return None
    return field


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


_SYMBOLS = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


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


def _config_error(exc: ValidationError, model: type[BaseModel]) -> ConfigError:
    """Returns the ConfigError of the first error of ``exc``, raised validating ``model``."""
    error = exc.errors()[0]
    loc = tuple(error["loc"])
    ctx = error.get("ctx") or {}
    cause = ctx.get("error")
    if isinstance(cause, ConfigError):  # raised by a model's own check, relative to the model
        return _within(_location(loc), cause)
    if isinstance(cause, ValueError):
        return ConfigError(_location(loc), str(cause))
    kind = error["type"]
    if kind == "extra_forbidden":
        parent = _field_at(model, loc[:-1])
        table = _table(parent.annotation) if parent is not None else model
        known = ", ".join(sorted(_keys(table))) if table is not None else ""
        return ConfigError(_location(loc), f"unknown key; known here: {known}")
    message = _MESSAGES[kind].format(**ctx) if kind in _MESSAGES else error["msg"]
    if kind in _RANGE_ERRORS:  # the field's whole range; an item of a list: its broken bound
        field = _field_at(model, loc) if not isinstance(loc[-1], int) else None
        message = f"must be {range_text(_limits(field) if field is not None else ctx)}"
    if "input" in error and kind != "missing":
        message += f", got {error['input']!r}"
    return ConfigError(_location(loc), message)


_RANGE_ERRORS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")


# --- reading and writing --------------------------------------------------------------------


def model_file(value: str | Path, base: str | Path | None = None) -> Path:
    """Returns the absolute path of a ``[robot] model`` value: a shipped model's name
    (:data:`SHIPPED_MODELS`), or a file path, relative to ``base`` (default: the working
    directory). Raises ValueError if there is no such file."""
    text = str(value)
    if text in SHIPPED_MODELS:
        from twr.model.files import model_path

        return model_path(f"{text}.xml")
    path = Path(text).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    path = path.resolve()
    if not path.is_file():
        raise ValueError(f"no model file {path} (nor a shipped model: {', '.join(SHIPPED_MODELS)})")
    return path


def with_model(scenario: Scenario, path: str | Path) -> Scenario:
    """Returns ``scenario`` with the robot model ``path`` (``--model``: relative to the
    working directory) or a shipped model's name; a bad one is a ConfigError of robot.model."""
    try:
        robot = scenario.robot.replace(model=str(path))
    except ConfigError as exc:
        raise _within("robot", exc) from None
    return scenario.replace(robot=robot)


def from_dict(data: Mapping[str, Any]) -> Scenario:
    """Returns the scenario described by a parsed TOML document."""
    if not isinstance(data, Mapping):
        raise ConfigError("scenario", f"must be a table, got {type(data).__name__}")
    return Scenario(**_with_headings(data, math.radians))


def load(path: str | Path) -> Scenario:
    """Returns the scenario in the TOML file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("scenario", f"file not found: {path}") from None
    except IsADirectoryError:
        raise ConfigError("scenario", f"is a directory, not a TOML file: {path}") from None
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError("scenario", f"{path} is not UTF-8 text (TOML must be)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", f"{path} is not valid TOML: {exc}") from None
    robot = data.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("model"), str):
        try:  # relative to the file, not to the working directory
            robot["model"] = str(model_file(robot["model"], path.resolve().parent))
        except ValueError as exc:
            raise ConfigError("robot.model", str(exc)) from None
    return from_dict(data)


def to_dict(s: Scenario) -> dict[str, Any]:
    """Returns the TOML document of ``s``: every table, headings in degrees, the
    reference as its segments (the keys of a named shape left out)."""
    doc = s.model_dump(
        mode="json",
        by_alias=True,
        exclude_none=True,
        exclude={"reference": {"shape", *_SHAPE_KEYS}},
    )
    if not s.reference.periodic:
        del doc["reference"]["periodic"]
    return _with_headings(doc, math.degrees)


_POSTURES = ("reference", "robot")
"""Tables whose ``start`` is a posture, its heading in degrees in a file."""


def _with_headings(doc: Mapping[str, Any], convert: Any) -> dict[str, Any]:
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


# --- built-in scenarios ---------------------------------------------------------------------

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
        reference=ReferenceConfig(start=_PAPER_START, segments=_PAPER_SEGMENTS),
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
        _paper("paper-1", _PAPER_START),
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
    """Adds the scenario files shipped in ``twr/scenarios`` to :data:`BUILTIN`: the same
    format users write, each described by its first comment line ``# name: what``."""
    from importlib import resources

    for entry in sorted(resources.files("twr.config.scenarios").iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            text = entry.read_text(encoding="utf-8")
            first = text.splitlines()[0].lstrip("# ")
            scenario = from_dict(tomllib.loads(text))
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

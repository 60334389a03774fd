"""The tables of a scenario besides the reference: robot, controller, simulation, push,
sensors, estimator, mismatch, ground and balance."""

from __future__ import annotations

from typing import Annotated, Literal, Self

from pydantic import Field, Strict, WithJsonSchema, field_validator, model_validator

from twr.config.fields import (
    MAX_TIMESTEP,
    MIN_TIMESTEP,
    Limit,
    Number,
    Positive,
    Posture,
    Speed,
    file_posture,
    vector,
)
from twr.config.reference import PAPER_START
from twr.config.table import Table
from twr.config.validation import message_of
from twr.control.laws import KANAYAMA_GAINS, KINDS, PAPER_Q, PAPER_R, check_weights
from twr.core.errors import ConfigError
from twr.model.files import SHIPPED_MODELS, model_file

PUSH_FRAMES = ("robot", "world")
"""Frames of a push direction: relative to the robot's heading at the push's start, or to +x."""

ESTIMATORS = ("true", "complementary", "kalman")
"""Sources of the inner loop's state: the simulator's true state, or an estimator on sensors."""

MAX_SLOPE_DEG = 45.0
"""Steepest ground slope accepted, degrees (beyond it no wheel friction holds a robot)."""

MIN_ENCODER_COUNTS = 8
"""Fewest encoder counts per wheel revolution: fewer cannot resolve a balancing wheel."""

MAX_LATENCY_PERIODS = 1000
"""Longest sensor latency, in inner-loop periods."""


class RobotConfig(Table):
    """TWR-A: start posture (heading in radians here, degrees in a file) and initial speed."""

    start: Posture = Field(
        PAPER_START,
        description="Start posture of TWR-A: [x m, y m, heading deg].",
        json_schema_extra={"default": file_posture(PAPER_START)},
    )
    speed: Speed = Field(1.0, description="Initial forward speed, m/s; within controller.v_max.")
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


# The LQR weights' ranges, for the schema: twr.control.laws.check_weights checks them.
_QWeight = Annotated[float, Strict(), WithJsonSchema({"minimum": 0.0, "type": "number"})]
_RWeight = Annotated[float, Strict(), WithJsonSchema({"exclusiveMinimum": 0.0, "type": "number"})]


class ControllerConfig(Table):
    """The tracking controller (outer loop) and its limits."""

    kind: Literal[KINDS] = Field(
        "paper",
        description="Tracking law: paper (the paper's LQR), feedforward (LQR plus the reference's "
        "velocities), scheduled (LQR redesigned along the reference), kanayama (Kanayama's "
        "nonlinear law), preview (feedforward of the reference's future, planned for the "
        "robot's delay and acceleration), lean (feedforward of the reference planned at the "
        "robot's lean limit, its lean started ahead of each acceleration).",
    )
    Q: Annotated[tuple[_QWeight, _QWeight, _QWeight], vector(3)] = Field(
        PAPER_Q,
        description=(
            "Diagonal of the LQR state weight on the errors [x_e 1/m^2, y_e 1/m^2, psi_e 1/rad^2]."
        ),
    )
    R: Annotated[tuple[_RWeight, _RWeight], vector(2)] = Field(
        PAPER_R,
        description="Diagonal of the LQR input weight [v s^2/m^2, w s^2/rad^2]; positive definite.",
    )
    gains: Annotated[tuple[Positive, Positive, Positive], vector(3)] = Field(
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

    @model_validator(mode="after")
    def _weights(self) -> Self:
        try:
            check_weights(self.Q, self.R)
        except ConfigError as exc:  # the law names controller.Q; a table names its own Q
            raise ConfigError(exc.field.removeprefix("controller."), message_of(exc)) from None
        return self


class SimulationConfig(Table):
    """Rates and limits of the simulation."""

    timestep: Number = Field(
        0.001, description="Physics step, s.", ge=MIN_TIMESTEP, le=MAX_TIMESTEP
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


class PushConfig(Table):
    """A constant force on the chassis centre of mass, horizontal, for a while."""

    force_n: Number = Field(0.0, description="Force, N.", ge=0.0)
    start_s: Number = Field(
        0.0, description="Time the push starts, s; before the run ends (duration).", ge=0.0
    )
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


class SensorsConfig(Table):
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
            f"Encoder counts per wheel revolution; 0 = ideal angle, else >= {MIN_ENCODER_COUNTS}."
        ),
        ge=0,
    )
    latency_ms: Number = Field(
        0.0,
        description=f"Delay of IMU and encoders, ms; a whole number (<= {MAX_LATENCY_PERIODS}) of "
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
        if 0 < counts < MIN_ENCODER_COUNTS:
            raise ValueError(
                f"must be 0 (ideal) or >= {MIN_ENCODER_COUNTS} counts per revolution, got {counts}"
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


class EstimatorConfig(Table):
    """Where the inner loop's state comes from: the simulator, or an estimator on sensors."""

    kind: Literal[ESTIMATORS] = Field(
        "true",
        description="true: the simulator's state (ideal sensors only); complementary or kalman: "
        "an estimator on the [sensors].",
    )
    tau_s: Number = Field(
        0.1, description="Crossover time constant of the complementary filter (pitch), s.", gt=0.0
    )


class MismatchConfig(Table):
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


class GroundConfig(Table):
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


class BalanceConfig(Table):
    """The inner loop's integral action on the forward speed (twr.control.balance, LQI)."""

    integral_weight: Number = Field(
        10.0,
        description=(
            "LQR weight on the integral of the speed error (LQI), 1/m^2; 0 = the proportional LQR"
            " alone."
        ),
        ge=0.0,
    )

"""The scenario: every table of a run, and the checks between fields of different tables."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Self

from pydantic import BeforeValidator, Field, Strict, model_validator

from twr.config.fields import MAX_STEPS, Number
from twr.config.reference import ReferenceConfig
from twr.config.table import Table
from twr.config.tables import (
    MAX_LATENCY_PERIODS,
    BalanceConfig,
    ControllerConfig,
    EstimatorConfig,
    GroundConfig,
    MismatchConfig,
    PushConfig,
    RobotConfig,
    SensorsConfig,
    SimulationConfig,
)
from twr.core.errors import ConfigError
from twr.core.timing import nearest_steps, rate_steps, run_steps, steps_in

PLANTS = ("mujoco", "kinematic")
"""Names of the plants: the balancing robot in MuJoCo, and the ideal unicycle."""

FAULT_TABLES = ("ground", "mismatch", "sensors", "estimator", "balance")
"""Scenario tables of the balancing robot's world and inner loop (``[[push]]`` too), which
the kinematic plant does not apply."""


def _push_tables(value: Any) -> Any:
    return [value] if isinstance(value, Mapping) else value  # a single [push] table


class Scenario(Table):
    """A complete run description: one field per table of a scenario file.

    Frozen: change one with :meth:`updated` (fields at dotted paths), :meth:`replace`
    (whole fields) or :meth:`with_controller`, each validated again. Besides each
    table's own ranges, a scenario holds these between tables:

    - ``duration`` is at least one physics step and at most 1e7 of them;
    - ``controller.rate_hz`` and ``simulation.inner_rate_hz`` have periods of whole physics
      steps, ``sensors.latency_ms`` is whole inner-loop periods;
    - ``estimator.kind = "true"`` only with ideal IMU and encoders;
    - ``robot.speed`` is within ``controller.v_max``;
    - every ``[[push]]`` starts before the run ends (a later one would never act).
    """

    name: str = Field("scenario", description="Name of the run (in outputs and logs).", strict=True)
    duration: Number = Field(
        20.0,
        description=f"Simulated time, s; from one physics step to {MAX_STEPS:.0e} of them.",
        gt=0.0,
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
        self._check_time()
        sen = self.sensors
        if self.estimator.kind == "true" and sen.imu_or_encoders_imperfect:
            raise ConfigError(
                "estimator.kind",
                "is 'true' (the simulator's state), which ignores the [sensors] noise, encoder "
                "counts and latency given; choose complementary or kalman",
            )
        speed, v_max = self.robot.speed, self.controller.v_max
        if jump := self.reference.speed_violation(v_max):
            raise ConfigError("reference.trajectory", jump)
        if abs(speed) > v_max:
            raise ConfigError(
                "robot.speed",
                f"must be within controller.v_max = {v_max:g} m/s (the robot never drives "
                f"faster), got {speed!r}",
            )
        return self

    def _check_time(self) -> None:
        """Checks the duration, the rates, the latency and the pushes on the physics grid."""
        dt = self.simulation.timestep
        if self.duration < dt:
            raise ConfigError(
                "duration",
                f"must be at least one physics step of {dt:g} s (simulation.timestep), "
                f"got {self.duration!r}",
            )
        steps = run_steps(self.duration, dt)
        if steps > MAX_STEPS:
            raise ConfigError(
                "duration",
                f"{self.duration:g} s is more than {MAX_STEPS:.0e} physics steps of {dt:g} s",
            )
        rate_steps(self.controller.rate_hz, dt, "controller.rate_hz")
        inner = rate_steps(self.simulation.inner_rate_hz, dt, "simulation.inner_rate_hz")
        latency_ms = self.sensors.latency_ms
        if latency_ms:
            try:
                periods, rest = divmod(steps_in(latency_ms * 1e-3, dt), inner)
            except ConfigError:
                periods, rest = 0, 1
            if rest or periods > MAX_LATENCY_PERIODS:
                raise ConfigError(
                    "sensors.latency_ms",
                    f"must be a whole number (<= {MAX_LATENCY_PERIODS}) of inner-loop periods "
                    f"of {1000.0 * inner * dt:g} ms, got {latency_ms:g}",
                )
        for i, push in enumerate(self.pushes):
            if nearest_steps(push.start_s, dt) >= steps:
                raise ConfigError(
                    f"push[{i}].start_s",
                    f"must be before the end of the run at {self.duration:g} s (duration), or "
                    f"the push never acts; got {push.start_s!r}",
                )

    def with_controller(self, **changes: Any) -> Scenario:
        """Returns a copy with controller fields replaced, validated again."""
        return self.updated({f"controller.{key}": value for key, value in changes.items()})


def ignored_tables(scenario: Scenario) -> list[str]:
    """Returns the scenario's tables that the kinematic plant does not apply (not defaults)."""
    names = ["[[push]]"] if scenario.pushes else []
    for name in FAULT_TABLES:
        table = getattr(scenario, name)
        if table != type(table)():
            names.append(f"[{name}]")
    return names

"""Scenarios: typed, validated run descriptions, from TOML files or built in.

The file format is the one of DESIGN.md. Every key has a default, unknown keys
are errors, and every error names its field (:class:`twr.errors.ConfigError`).
Headings are degrees in files and radians here.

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
    torque_limit = 3.0             # N m per wheel (optional: default is the model's)
    [controller]
    kind = "paper"                 # paper | feedforward | scheduled | kanayama
    Q = [300.0, 500.0, 100.0]
    R = [10.0, 1.0]
    gains = [10.0, 25.0, 10.0]     # kanayama only: K_x 1/s, K_y 1/m^2, K_theta 1/m
    v_max = 2.0                    # m/s, "inf" allowed on the kinematic plant
    w_max = 3.0                    # rad/s
    rate_hz = 100.0                # outer loop
    [simulation]
    timestep = 0.001               # s, physics step
    inner_rate_hz = 500.0          # balance controller
    pitch_limit_deg = 45.0         # beyond it the robot has fallen

Robustness tables (issue 5), all optional; leaving them out gives the ideal robot:

.. code-block:: toml

    seed = 0                       # integer >= 0: every random draw of the run comes from it
    [[push]]                       # any number of pushes on the chassis COM
    force_n = 20.0                 # N, >= 0
    start_s = 8.0                  # s, >= 0
    duration_s = 0.1               # s, > 0
    direction_deg = 0.0            # deg, CCW from the robot's heading at start_s (0 = from behind)
    frame = "robot"                # "robot": direction relative to the heading; "world": to +x
    [sensors]                      # what the inner loop measures (used by an estimator)
    gyro_noise = 0.0               # rad/s, white, std per sample and axis
    accel_noise = 0.0              # m/s^2, white, std per sample and axis
    encoder_counts = 0             # counts per wheel revolution, 0 = ideal angle
    latency_ms = 0.0               # ms, whole inner-loop periods; delays IMU and encoders
    pose_noise_m = 0.0             # m, white, std of the posture x and y the tracking law sees
    pose_noise_deg = 0.0           # deg, white, std of the heading the tracking law sees
    [estimator]
    kind = "true"                  # true | complementary | kalman
    tau_s = 0.1                    # s, complementary filter crossover (pitch)
    [mismatch]                     # simulated robot vs. the nominal one the controllers use
    chassis_mass_scale = 1.0       # in [0.2, 5]
    com_height_scale = 1.0         # in [0.2, 5]
    wheel_radius_scale = 1.0       # in [0.5, 2]
    [ground]
    slope_deg = 0.0                # deg in [-45, 45], uphill positive along slope_direction_deg
    slope_direction_deg = 0.0      # deg, world direction that climbs, CCW from +x
    friction = 1.0                 # sliding friction coefficient of every contact, > 0
    [balance]                      # inner loop options
    integral_weight = 10.0         # 1/m^2, LQR weight on the integral of the speed error (LQI);
                                   # 0 = the proportional LQR alone
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twr import reference as ref
from twr.errors import ConfigError
from twr.tracking import KANAYAMA_GAINS, KINDS, PAPER_Q, PAPER_R

Posture = tuple[float, float, float]

PLANTS = ("mujoco", "kinematic")
"""Names of the plants: the balancing robot in MuJoCo, and the ideal unicycle."""


@dataclass(frozen=True)
class ReferenceConfig:
    """TWR-B: start posture (m, m, rad) and constant-velocity segments."""

    start: Posture = (1.0, 1.0, math.pi / 2)
    segments: tuple[ref.Segment, ...] = (ref.Segment(1.0, 1.0, 0.0),)
    shape: str | None = None  # the shape the segments came from, if any
    periodic: bool = False  # repeat the segments rather than hold the last

    def build(self) -> ref.Reference:
        """Returns the reference trajectory."""
        return ref.Reference(self.start, self.segments, periodic=self.periodic)


@dataclass(frozen=True)
class RobotConfig:
    """TWR-A: start posture (m, m, rad) and initial forward speed (m/s)."""

    start: Posture = (1.0, 1.0, math.pi / 2)
    speed: float = 1.0
    torque_limit: float | None = None  # N m per wheel; None keeps the model's actuator limit


@dataclass(frozen=True)
class ControllerConfig:
    """The tracking controller (outer loop) and its limits."""

    kind: str = "paper"
    Q: tuple[float, float, float] = PAPER_Q
    R: tuple[float, float] = PAPER_R
    gains: tuple[float, float, float] = KANAYAMA_GAINS
    v_max: float = 2.0  # m/s
    w_max: float = 3.0  # rad/s
    rate_hz: float = 100.0


@dataclass(frozen=True)
class SimulationConfig:
    """Rates and limits of the simulation."""

    timestep: float = 0.001  # s
    inner_rate_hz: float = 500.0
    pitch_limit_deg: float = 45.0


PUSH_FRAMES = ("robot", "world")
"""Frames of a push direction: relative to the robot's heading at the push's start, or to +x."""

ESTIMATORS = ("true", "complementary", "kalman")
"""Sources of the inner loop's state: the simulator's true state, or an estimator on sensors."""

MAX_SLOPE_DEG = 45.0
"""Steepest ground slope accepted, degrees (beyond it no wheel friction holds a robot)."""

_MASS_SCALE = (0.2, 5.0)
_WHEEL_SCALE = (0.5, 2.0)


@dataclass(frozen=True)
class PushConfig:
    """A constant force on the chassis centre of mass, horizontal, for a while."""

    force_n: float = 0.0  # N
    start_s: float = 0.0  # s
    duration_s: float = 0.1  # s
    direction_deg: float = 0.0  # deg, CCW; 0 pushes forward (from behind) in the robot frame
    frame: str = "robot"  # robot | world

    @property
    def impulse(self) -> float:
        """Returns the impulse of the push, N s."""
        return self.force_n * self.duration_s


@dataclass(frozen=True)
class SensorsConfig:
    """Sensor imperfections: white noise per sample, encoder quantization, latency."""

    gyro_noise: float = 0.0  # rad/s
    accel_noise: float = 0.0  # m/s^2
    encoder_counts: int = 0  # counts per revolution, 0 = ideal
    latency_ms: float = 0.0  # ms
    pose_noise_m: float = 0.0  # m
    pose_noise_deg: float = 0.0  # deg

    @property
    def imu_or_encoders_imperfect(self) -> bool:
        """Returns True if any inner-loop sensor (IMU, encoders) is not ideal."""
        return bool(self.gyro_noise or self.accel_noise or self.encoder_counts or self.latency_ms)

    @property
    def pose_noisy(self) -> bool:
        """Returns True if the posture seen by the tracking law is noisy."""
        return bool(self.pose_noise_m or self.pose_noise_deg)


@dataclass(frozen=True)
class EstimatorConfig:
    """Where the inner loop's state comes from (:data:`ESTIMATORS`)."""

    kind: str = "true"
    tau_s: float = 0.1  # s, complementary filter time constant (best of 0.1-2 s measured)


@dataclass(frozen=True)
class MismatchConfig:
    """Scale factors of the simulated robot against the nominal design model."""

    chassis_mass_scale: float = 1.0
    com_height_scale: float = 1.0
    wheel_radius_scale: float = 1.0

    @property
    def nominal(self) -> bool:
        """Returns True if the simulated robot is the nominal one."""
        return (self.chassis_mass_scale, self.com_height_scale, self.wheel_radius_scale) == (
            1.0,
            1.0,
            1.0,
        )


@dataclass(frozen=True)
class GroundConfig:
    """The floor: a slope (by tilting gravity) and the friction of every contact."""

    slope_deg: float = 0.0  # deg, uphill positive along slope_direction_deg
    slope_direction_deg: float = 0.0  # deg, CCW from +x
    friction: float | None = None  # sliding friction; None keeps the model's

    @property
    def flat(self) -> bool:
        """Returns True if the ground is the model's own (level, model friction)."""
        return self.slope_deg == 0.0 and self.friction is None


@dataclass(frozen=True)
class BalanceConfig:
    """The inner loop's integral action on the forward speed (twr.balance, LQI)."""

    integral_weight: float = 10.0  # 1/m^2; 0 = the proportional LQR alone


@dataclass(frozen=True)
class Scenario:
    """A complete run description."""

    name: str = "scenario"
    duration: float = 20.0  # s
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)
    seed: int = 0
    pushes: tuple[PushConfig, ...] = ()
    sensors: SensorsConfig = field(default_factory=SensorsConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)
    ground: GroundConfig = field(default_factory=GroundConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)

    def replace(self, **changes: Any) -> Scenario:
        """Returns a copy with top-level fields replaced, validated again."""
        new = dataclasses.replace(self, **changes)
        validate(new)
        return new

    def with_controller(self, **changes: Any) -> Scenario:
        """Returns a copy with controller fields replaced, validated again."""
        return self.replace(controller=dataclasses.replace(self.controller, **changes))


# --- reading TOML ---------------------------------------------------------------------------


class _Table:
    """A TOML table being read: typed getters that name the field, and unknown-key checks."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, Mapping):
            raise ConfigError(path, f"must be a table, got {type(data).__name__}")
        self.data = dict(data)
        self.path = path
        self._used: set[str] = set()

    def name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = None) -> Any:
        self._used.add(key)
        return self.data.get(key, default)

    def number(
        self,
        key: str,
        default: float,
        *,
        positive: bool = False,
        nonnegative: bool = False,
        allow_inf: bool = False,
        unit: str = "",
    ) -> float:
        return _number(
            self.raw(key, default),
            self.name(key),
            positive=positive,
            nonnegative=nonnegative,
            allow_inf=allow_inf,
            unit=unit,
        )

    def numbers(self, key: str, default: tuple, count: int, unit: str = "") -> tuple[float, ...]:
        value = self.raw(key, default)
        if not isinstance(value, list | tuple) or len(value) != count:
            raise ConfigError(
                self.name(key), f"needs a list of {count} numbers{unit}, got {value!r}"
            )
        return tuple(_number(x, f"{self.name(key)}[{i}]") for i, x in enumerate(value))

    def string(self, key: str, default: str, allowed: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise ConfigError(self.name(key), f"must be a string, got {value!r}")
        if allowed is not None and value not in allowed:
            raise ConfigError(self.name(key), f"unknown {value!r}; allowed: {', '.join(allowed)}")
        return value

    def integer(self, key: str, default: int, *, nonnegative: bool = False, unit: str = "") -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(self.name(key), f"must be an integer{unit}, got {value!r}")
        if nonnegative and value < 0:
            raise ConfigError(self.name(key), f"must be >= 0{unit}, got {value}")
        return value

    def table(self, key: str) -> _Table:
        return _Table(self.raw(key, {}), self.name(key))

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            known = ", ".join(sorted(self._used))
            raise ConfigError(self.name(unknown[0]), f"unknown key; known here: {known}")


def _number(
    value: Any,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_inf: bool = False,
    unit: str = "",
) -> float:
    if isinstance(value, str) and allow_inf and value.strip().lower() in ("inf", "+inf"):
        value = math.inf
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(name, f"must be a number{unit}, got {value!r}")
    value = float(value)
    if math.isnan(value):
        raise ConfigError(name, "must be a number, got NaN")
    if math.isinf(value) and not allow_inf:
        raise ConfigError(name, f"must be finite, got {value}")
    if positive and value <= 0.0:
        raise ConfigError(name, f"must be > 0{unit}, got {value:g}")
    if nonnegative and value < 0.0:
        raise ConfigError(name, f"must be >= 0{unit}, got {value:g}")
    return value


def _posture(table: _Table, key: str, default: Posture) -> Posture:
    default_deg = (default[0], default[1], math.degrees(default[2]))
    x, y, heading_deg = table.numbers(key, default_deg, 3, " [x m, y m, heading deg]")
    return (x, y, math.radians(heading_deg))


def _reference(table: _Table) -> ReferenceConfig:
    default = ReferenceConfig()
    start = _posture(table, "start", default.start)
    if table.has("segments") and table.has("shape"):
        raise ConfigError(table.name("shape"), "give either segments or shape, not both")
    if table.has("shape"):
        shape = table.string("shape", "line", tuple(ref.SHAPES))
        v = table.number("v", 1.0, unit=" m/s")
        if v == 0.0:
            raise ConfigError(table.name("v"), "must be non-zero for a shape")
        kwargs: dict[str, Any] = {"v": v}
        if shape in ("circle", "figure8"):
            kwargs["radius"] = table.number("radius", 1.27, positive=True, unit=" m")
        if shape == "circle":
            kwargs["direction"] = table.string("direction", "left", ("left", "right"))
        segments = ref.SHAPES[shape](**kwargs)
        periodic = shape in ref.PERIODIC_SHAPES
        return ReferenceConfig(start=start, segments=segments, shape=shape, periodic=periodic)
    raw = table.raw("segments", None)
    periodic = table.raw("periodic", False)
    if not isinstance(periodic, bool):
        raise ConfigError(table.name("periodic"), f"must be true or false, got {periodic!r}")
    if raw is None:
        if periodic:
            raise ConfigError(table.name("periodic"), "needs segments to repeat")
        return ReferenceConfig(start=start)
    if not isinstance(raw, list) or not raw:
        raise ConfigError(table.name("segments"), "needs a non-empty list of {duration, v, w}")
    segments = []
    for i, item in enumerate(raw):
        seg = _Table(item, f"{table.name('segments')}[{i}]")
        segments.append(
            ref.Segment(
                duration=seg.number("duration", 1.0, positive=True, unit=" s"),
                v=seg.number("v", 0.0, unit=" m/s"),
                w=seg.number("w", 0.0, unit=" rad/s"),
            )
        )
        seg.finish()
    return ReferenceConfig(start=start, segments=tuple(segments), periodic=periodic)


def from_dict(data: Mapping[str, Any]) -> Scenario:
    """Returns the scenario described by a parsed TOML document."""
    top = _Table(data, "")
    name = top.string("name", "scenario")
    duration = top.number("duration", 20.0, positive=True, unit=" s")

    t = top.table("reference")
    reference = _reference(t)
    t.finish()

    t = top.table("robot")
    d = RobotConfig()
    robot = RobotConfig(
        start=_posture(t, "start", d.start),
        speed=t.number("speed", d.speed, unit=" m/s"),
        torque_limit=(
            t.number("torque_limit", 1.0, positive=True, unit=" N m")
            if t.has("torque_limit")
            else None
        ),
    )
    t.finish()

    t = top.table("controller")
    d = ControllerConfig()
    controller = ControllerConfig(
        kind=t.string("kind", d.kind, KINDS),
        Q=t.numbers("Q", d.Q, 3),
        R=t.numbers("R", d.R, 2),
        gains=t.numbers("gains", d.gains, 3),
        v_max=t.number("v_max", d.v_max, positive=True, allow_inf=True, unit=" m/s"),
        w_max=t.number("w_max", d.w_max, positive=True, allow_inf=True, unit=" rad/s"),
        rate_hz=t.number("rate_hz", d.rate_hz, positive=True, unit=" Hz"),
    )
    t.finish()

    t = top.table("simulation")
    d = SimulationConfig()
    simulation = SimulationConfig(
        timestep=t.number("timestep", d.timestep, positive=True, unit=" s"),
        inner_rate_hz=t.number("inner_rate_hz", d.inner_rate_hz, positive=True, unit=" Hz"),
        pitch_limit_deg=t.number("pitch_limit_deg", d.pitch_limit_deg, positive=True),
    )
    t.finish()

    seed = top.integer("seed", 0, nonnegative=True)
    robustness = _robustness(top)
    top.finish()

    scenario = Scenario(name, duration, reference, robot, controller, simulation, seed, *robustness)
    validate(scenario)
    return scenario


def _robustness(top: _Table) -> tuple:
    """Returns (pushes, sensors, estimator, mismatch, ground, balance) from their tables."""
    raw = top.raw("push", [])
    if isinstance(raw, Mapping):  # a single [push] table rather than [[push]]
        raw = [raw]
    if not isinstance(raw, list):
        raise ConfigError("push", "must be a list of tables ([[push]])")
    pushes = []
    d = PushConfig()
    for i, item in enumerate(raw):
        t = _Table(item, f"push[{i}]")
        pushes.append(
            PushConfig(
                force_n=t.number("force_n", d.force_n, nonnegative=True, unit=" N"),
                start_s=t.number("start_s", d.start_s, nonnegative=True, unit=" s"),
                duration_s=t.number("duration_s", d.duration_s, positive=True, unit=" s"),
                direction_deg=t.number("direction_deg", d.direction_deg, unit=" deg"),
                frame=t.string("frame", d.frame, PUSH_FRAMES),
            )
        )
        t.finish()

    t = top.table("sensors")
    d = SensorsConfig()
    sensors = SensorsConfig(
        gyro_noise=t.number("gyro_noise", d.gyro_noise, nonnegative=True, unit=" rad/s"),
        accel_noise=t.number("accel_noise", d.accel_noise, nonnegative=True, unit=" m/s^2"),
        encoder_counts=t.integer("encoder_counts", d.encoder_counts, nonnegative=True),
        latency_ms=t.number("latency_ms", d.latency_ms, nonnegative=True, unit=" ms"),
        pose_noise_m=t.number("pose_noise_m", d.pose_noise_m, nonnegative=True, unit=" m"),
        pose_noise_deg=t.number("pose_noise_deg", d.pose_noise_deg, nonnegative=True, unit=" deg"),
    )
    t.finish()

    t = top.table("estimator")
    d = EstimatorConfig()
    estimator = EstimatorConfig(
        kind=t.string("kind", d.kind, ESTIMATORS),
        tau_s=t.number("tau_s", d.tau_s, positive=True, unit=" s"),
    )
    t.finish()

    t = top.table("mismatch")
    mismatch = MismatchConfig(
        **{
            key: t.number(key, 1.0, positive=True)
            for key in ("chassis_mass_scale", "com_height_scale", "wheel_radius_scale")
        }
    )
    t.finish()

    t = top.table("ground")
    ground = GroundConfig(
        slope_deg=t.number("slope_deg", 0.0, unit=" deg"),
        slope_direction_deg=t.number("slope_direction_deg", 0.0, unit=" deg"),
        friction=t.number("friction", 1.0, positive=True) if t.has("friction") else None,
    )
    t.finish()

    t = top.table("balance")
    d = BalanceConfig()
    balance = BalanceConfig(
        integral_weight=t.number(
            "integral_weight", d.integral_weight, nonnegative=True, unit=" 1/m^2"
        ),
    )
    t.finish()
    return tuple(pushes), sensors, estimator, mismatch, ground, balance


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
    return from_dict(data)


_MIN_TIMESTEP = 1e-5  # s: below it MuJoCo's contacts gain nothing and a run never ends
_MAX_STEPS = 1e7  # physics steps in one run: 2.8 h at 1 ms, a 150 MB log at 100 Hz


def validate(s: Scenario) -> None:
    """Checks the relations between fields that a single field cannot (raises ConfigError)."""
    if not (isinstance(s.duration, int | float) and math.isfinite(s.duration) and s.duration > 0):
        raise ConfigError("duration", f"must be a finite number > 0 s, got {s.duration!r}")
    for name, posture in (("reference.start", s.reference.start), ("robot.start", s.robot.start)):
        if not all(math.isfinite(x) for x in posture):
            raise ConfigError(name, f"must be finite, got {list(posture)}")
    if not math.isfinite(s.robot.speed):
        raise ConfigError("robot.speed", f"must be finite, got {s.robot.speed}")
    c = s.controller
    if c.kind not in KINDS:
        raise ConfigError("controller.kind", f"unknown {c.kind!r}; allowed: {', '.join(KINDS)}")
    if any(not math.isfinite(q) or q < 0 for q in c.Q):
        raise ConfigError("controller.Q", f"needs 3 finite values >= 0, got {list(c.Q)}")
    if any(not math.isfinite(r) or r <= 0 for r in c.R):
        raise ConfigError(
            "controller.R", f"must be positive definite: 2 finite values > 0, got {list(c.R)}"
        )
    if any(not math.isfinite(g) or g <= 0 for g in c.gains):
        raise ConfigError("controller.gains", f"needs 3 finite values > 0, got {list(c.gains)}")
    for name in ("v_max", "w_max"):
        value = getattr(c, name)
        if math.isnan(value) or value <= 0:
            raise ConfigError(f"controller.{name}", f"must be > 0 (inf allowed), got {value}")
    sim = s.simulation
    if not (_MIN_TIMESTEP <= sim.timestep <= 0.01):
        raise ConfigError(
            "simulation.timestep", f"must be in [{_MIN_TIMESTEP:g}, 0.01] s, got {sim.timestep}"
        )
    if s.duration / sim.timestep > _MAX_STEPS:
        raise ConfigError(
            "duration",
            f"{s.duration:g} s is more than {_MAX_STEPS:.0e} physics steps of {sim.timestep:g} s",
        )
    for name, rate in (
        ("controller.rate_hz", c.rate_hz),
        ("simulation.inner_rate_hz", sim.inner_rate_hz),
    ):
        steps = 1.0 / (rate * sim.timestep)
        if steps < 1.0 - 1e-9 or abs(steps - round(steps)) > 1e-6:
            raise ConfigError(
                name,
                f"period must be a whole number of physics steps of {sim.timestep:g} s, "
                f"got {rate:g} Hz",
            )
    if not 0 < sim.pitch_limit_deg < 90:
        raise ConfigError(
            "simulation.pitch_limit_deg", f"must be in (0, 90), got {sim.pitch_limit_deg}"
        )
    _validate_robustness(s)


def _finite(name: str, value: Any, *, low: float = -math.inf, high: float = math.inf) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not (ok and low <= value <= high):
        raise ConfigError(name, f"must be a finite number in [{low:g}, {high:g}], got {value!r}")


def _validate_robustness(s: Scenario) -> None:
    """Checks the issue-5 tables (also when a scenario is built in code or by a sweep)."""
    if isinstance(s.seed, bool) or not isinstance(s.seed, int) or s.seed < 0:
        raise ConfigError("seed", f"must be an integer >= 0, got {s.seed!r}")
    for i, push in enumerate(s.pushes):
        _finite(f"push[{i}].force_n", push.force_n, low=0.0)
        _finite(f"push[{i}].start_s", push.start_s, low=0.0)
        _finite(f"push[{i}].direction_deg", push.direction_deg)
        _finite(f"push[{i}].duration_s", push.duration_s, low=0.0)
        if push.duration_s <= 0.0:
            raise ConfigError(f"push[{i}].duration_s", f"must be > 0 s, got {push.duration_s}")
        if push.frame not in PUSH_FRAMES:
            raise ConfigError(
                f"push[{i}].frame", f"unknown {push.frame!r}; allowed: {', '.join(PUSH_FRAMES)}"
            )
    sen = s.sensors
    for key in ("gyro_noise", "accel_noise", "latency_ms", "pose_noise_m", "pose_noise_deg"):
        _finite(f"sensors.{key}", getattr(sen, key), low=0.0)
    if isinstance(sen.encoder_counts, bool) or not isinstance(sen.encoder_counts, int):
        raise ConfigError(
            "sensors.encoder_counts", f"must be an integer, got {sen.encoder_counts!r}"
        )
    if sen.encoder_counts < 0 or 0 < sen.encoder_counts < 8:
        raise ConfigError(
            "sensors.encoder_counts",
            f"must be 0 (ideal) or >= 8 counts per revolution, got {sen.encoder_counts}",
        )
    inner_ms = 1000.0 / s.simulation.inner_rate_hz
    periods = sen.latency_ms / inner_ms
    if abs(periods - round(periods)) > 1e-6 or periods > 1000:
        raise ConfigError(
            "sensors.latency_ms",
            f"must be a whole number (<= 1000) of inner-loop periods of {inner_ms:g} ms, "
            f"got {sen.latency_ms:g}",
        )
    est = s.estimator
    if est.kind not in ESTIMATORS:
        raise ConfigError(
            "estimator.kind", f"unknown {est.kind!r}; allowed: {', '.join(ESTIMATORS)}"
        )
    _finite("estimator.tau_s", est.tau_s, low=0.0)
    if est.tau_s <= 0.0:
        raise ConfigError("estimator.tau_s", f"must be > 0 s, got {est.tau_s}")
    if est.kind == "true" and sen.imu_or_encoders_imperfect:
        raise ConfigError(
            "estimator.kind",
            "is 'true' (the simulator's state), which ignores the [sensors] noise, encoder "
            "counts and latency given; choose complementary or kalman",
        )
    m = s.mismatch
    _finite(
        "mismatch.chassis_mass_scale", m.chassis_mass_scale, low=_MASS_SCALE[0], high=_MASS_SCALE[1]
    )
    _finite(
        "mismatch.com_height_scale", m.com_height_scale, low=_MASS_SCALE[0], high=_MASS_SCALE[1]
    )
    _finite(
        "mismatch.wheel_radius_scale",
        m.wheel_radius_scale,
        low=_WHEEL_SCALE[0],
        high=_WHEEL_SCALE[1],
    )
    g = s.ground
    _finite("ground.slope_deg", g.slope_deg, low=-MAX_SLOPE_DEG, high=MAX_SLOPE_DEG)
    _finite("ground.slope_direction_deg", g.slope_direction_deg)
    if g.friction is not None:
        _finite("ground.friction", g.friction, low=0.0)
        if g.friction <= 0.0:
            raise ConfigError("ground.friction", f"must be > 0, got {g.friction}")
    b = s.balance
    _finite("balance.integral_weight", b.integral_weight, low=0.0)


# --- built-in scenarios ---------------------------------------------------------------------

PAPER_TURN_RADIUS = 1.27
"""Turning radius of the paper's reference, m (section IV)."""

_PAPER_START = (1.0, 1.0, math.pi / 2)  # eq. (48)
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


def _paper(name: str, robot_start: Posture, kind: str = "paper") -> Scenario:
    return Scenario(
        name=name,
        duration=20.0,
        reference=ReferenceConfig(start=_PAPER_START, segments=_PAPER_SEGMENTS),
        robot=RobotConfig(start=robot_start, speed=1.0),
        controller=ControllerConfig(kind=kind),
    )


def _figure8() -> Scenario:
    return Scenario(
        name="figure8",
        duration=30.0,
        reference=ReferenceConfig(
            start=(0.0, 0.0, 0.0),
            segments=ref.figure8_segments(v=0.8, radius=1.5),
            shape="figure8",
            periodic=True,
        ),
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


# --- writing TOML ---------------------------------------------------------------------------


def to_dict(s: Scenario) -> dict[str, Any]:
    """Returns the TOML document of ``s`` (every table, headings in degrees).

    ``from_dict(to_dict(s))`` is ``s`` up to the degree round trip of headings; a
    scenario built from the returned dictionary is reproduced bit for bit by
    :func:`to_toml` and :func:`load`, which is what sweeps rely on.
    """

    def posture(p: Posture) -> list[float]:
        return [p[0], p[1], math.degrees(p[2])]

    ref_table: dict[str, Any] = {
        "start": posture(s.reference.start),
        "segments": [
            {"duration": seg.duration, "v": seg.v, "w": seg.w} for seg in s.reference.segments
        ],
    }
    if s.reference.periodic:
        ref_table["periodic"] = True
    robot: dict[str, Any] = {"start": posture(s.robot.start), "speed": s.robot.speed}
    if s.robot.torque_limit is not None:
        robot["torque_limit"] = s.robot.torque_limit
    c = s.controller
    ground: dict[str, Any] = {
        "slope_deg": s.ground.slope_deg,
        "slope_direction_deg": s.ground.slope_direction_deg,
    }
    if s.ground.friction is not None:
        ground["friction"] = s.ground.friction
    return {
        "name": s.name,
        "duration": s.duration,
        "seed": s.seed,
        "reference": ref_table,
        "robot": robot,
        "controller": {
            "kind": c.kind,
            "Q": list(c.Q),
            "R": list(c.R),
            "gains": list(c.gains),
            "v_max": c.v_max if math.isfinite(c.v_max) else "inf",
            "w_max": c.w_max if math.isfinite(c.w_max) else "inf",
            "rate_hz": c.rate_hz,
        },
        "simulation": dataclasses.asdict(s.simulation),
        "push": [dataclasses.asdict(p) for p in s.pushes],
        "sensors": dataclasses.asdict(s.sensors),
        "estimator": dataclasses.asdict(s.estimator),
        "mismatch": dataclasses.asdict(s.mismatch),
        "ground": ground,
        "balance": dataclasses.asdict(s.balance),
    }


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return '"inf"' if value > 0 else '"-inf"'
        return repr(value)  # shortest text that parses back to the same double
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def to_toml(doc: Mapping[str, Any]) -> str:
    """Returns TOML text of a scenario document (:func:`to_dict`); floats round-trip exactly."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, Mapping | list)]
    for key, value in doc.items():
        if isinstance(value, Mapping):
            lines.append(f"\n[{key}]")
            for k, v in value.items():
                if k == "segments":
                    lines.append("segments = [")
                    lines.extend(f"  {_toml_value(seg)}," for seg in v)
                    lines.append("]")
                else:
                    lines.append(f"{k} = {_toml_value(v)}")
        elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
            for item in value:
                lines.append(f"\n[[{key}]]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in item.items())
    return "\n".join(lines) + "\n"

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


@dataclass(frozen=True)
class Scenario:
    """A complete run description."""

    name: str = "scenario"
    duration: float = 20.0  # s
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    simulation: SimulationConfig = field(default_factory=SimulationConfig)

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
    if raw is None:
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
    return ReferenceConfig(start=start, segments=tuple(segments))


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
    top.finish()

    scenario = Scenario(name, duration, reference, robot, controller, simulation)
    validate(scenario)
    return scenario


def load(path: str | Path) -> Scenario:
    """Returns the scenario in the TOML file at ``path``."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("scenario", f"file not found: {path}") from None
    except OSError as exc:
        raise ConfigError("scenario", f"cannot read {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("scenario", f"{path} is not valid TOML: {exc}") from None
    return from_dict(data)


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
    if not (0 < sim.timestep <= 0.01):
        raise ConfigError("simulation.timestep", f"must be in (0, 0.01] s, got {sim.timestep}")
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

"""The plant interface: everything the outer loop, the renderer and the environment use.

A plant is TWR-A as the tracking loop sees it: it is reset to a posture and speed,
advanced some physics steps with a velocity command held, and read. Two plants ship:
the ideal unicycle (:class:`twr.sim.kinematic.KinematicPlant`) and the balancing robot
in MuJoCo (:class:`twr.sim.balancing.BalancingPlant`). A plant of one's own subclasses
:class:`Plant` and implements its abstract members.
"""

from __future__ import annotations

import abc
import math
from typing import TYPE_CHECKING, Any, Protocol

from twr.control.limits import CommandLimits
from twr.core.kinematics import Array

if TYPE_CHECKING:
    from twr.control.laws import LeanModel
    from twr.model.robot import Robot


class CompiledStretch(Protocol):
    """Runs a loop's updates, from its current one, in one compiled call."""

    def run(self, k_end: int) -> None:
        """Runs the updates to ``k_end`` (exclusive), or to the end of the run or a fall."""
        ...

READINGS = ("v_a", "w_a", "pitch", "torque_left", "torque_right")
"""What :meth:`Plant.readings` returns, in order: m/s, rad/s, rad, N m, N m."""


class Plant(abc.ABC):
    """TWR-A driven by ``(v_a m/s, w_a rad/s)`` commands, stepped on the physics grid.

    Attributes set by every plant: :attr:`name` (``"mujoco"``, ``"kinematic"``, ...),
    :attr:`engine` (what runs its inner loop: ``"jit"``, ``"python"`` or ``"none"``),
    :attr:`fell`, :attr:`fall_time` (s or None) and :attr:`fall_reason` (text).
    """

    name: str = "plant"
    engine: str = "none"

    def __init__(self) -> None:
        self.fell = False
        self.fall_time: float | None = None
        self.fall_reason = ""

    # -- what the plant is ---------------------------------------------------------------

    @property
    @abc.abstractmethod
    def timestep(self) -> float:
        """Returns the physics step, s: :meth:`advance` counts in these."""

    @property
    @abc.abstractmethod
    def limits(self) -> CommandLimits:
        """Returns what the robot can follow: speed, yaw rate, accelerations, rollover."""

    def response_delays(self) -> tuple[float, float] | None:
        """Returns the mean delays (s) of the robot's speed and yaw-rate responses to a
        command step, or None for a plant that executes its commands exactly."""
        return None

    def ignores(self, scenario: Any) -> list[str]:
        """Returns the scenario's tables (``"[ground]"``, ...) this plant does not apply."""
        return []

    def lean_model(self) -> LeanModel | None:
        """Returns how the robot's inner loop follows a planned acceleration
        (:func:`twr.control.laws.lean_model`), or None for a plant that does not lean."""
        return None

    @property
    def robot(self) -> Robot | None:
        """Returns the simulated MuJoCo robot, for rendering (None: a plant without a scene)."""
        return None

    # -- running -------------------------------------------------------------------------

    @abc.abstractmethod
    def reset(self, posture: Array, speed: float) -> None:
        """Places TWR-A at ``posture`` ``(x m, y m, psi rad)`` moving forward at ``speed`` m/s."""

    @abc.abstractmethod
    def advance(self, v: float, w: float, steps: int, accel: float = 0.0) -> None:
        """Runs ``steps`` physics steps with the command ``(v m/s, w rad/s)`` held and the
        acceleration ``accel`` (m/s^2) fed forward; stops early, setting :attr:`fell`, if
        the robot falls."""

    def compiled_run(self, loop: Any, law: object) -> CompiledStretch | None:
        """Returns a runner of ``loop``'s updates (a :class:`twr.sim.outer.OuterLoop`) in
        compiled stretches with ``law``
        (:class:`twr.sim.compiled.CompiledRun`), or None where the plant or the law cannot
        run so; the loop then calls the law from Python."""
        return None

    def limit_command(self, v: float, w: float) -> tuple[float, float]:
        """Returns the command clipped to :attr:`limits`' ``v_max`` and ``w_max``."""
        lim = self.limits
        return min(max(v, -lim.v_max), lim.v_max), min(max(w, -lim.w_max), lim.w_max)

    # -- reading -------------------------------------------------------------------------

    @abc.abstractmethod
    def posture(self) -> Array:
        """Returns TWR-A's true posture ``(x m, y m, psi rad)``, heading wrapped."""

    @property
    def pose_noisy(self) -> bool:
        """Returns whether :meth:`measured_posture` adds noise to the true posture."""
        return False

    def measured_posture(self, true: Array) -> Array:
        """Returns the posture the tracking law sees, given the ``true`` one just read."""
        return true

    @abc.abstractmethod
    def readings(self) -> tuple[float, float, float, float, float]:
        """Returns :data:`READINGS`: (v_a m/s, w_a rad/s, pitch rad, left, right torque N m)."""

    def pitch_rate(self) -> float:
        """Returns the chassis pitch rate, rad/s (0 for a plant that does not pitch)."""
        return 0.0

    def saturation_fraction(self) -> float:
        """Returns the share of inner updates in which a wheel hit its torque limit."""
        return 0.0

    @property
    def peak_pitch(self) -> float:
        """Returns the largest |pitch| seen between log rows, rad."""
        return 0.0

    @property
    def peak_torque(self) -> float:
        """Returns the largest |wheel torque| commanded between log rows, N m."""
        return 0.0


def ideal_limits(v_max: float, w_max: float) -> CommandLimits:
    """Returns the limits of a plant that executes any command within ``v_max`` and ``w_max``."""
    inf = math.inf
    return CommandLimits(v_max, w_max, inf, inf, inf, inf)

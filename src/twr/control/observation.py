"""What a tracking law sees, and the interfaces of a law and of a command shaper.

A tracking law maps an :class:`Observation` to a velocity command ``(v_a m/s, w_a
rad/s)`` for TWR-A. The observation carries the time and the whole reference, so a law
can look ahead along it (``obs.reference.state(obs.t + 1.0)``). A command shaper sits
between the two loops of the balancing robot and turns the held command into the inner
loop's reference, one inner update at a time.

Neither knows about MuJoCo or about scenario files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from twr.core.kinematics import Posture, body_error


class ReferenceView(Protocol):
    """TWR-B's trajectory at any time, past or future (:class:`twr.core.reference.Reference`)."""

    def state(self, t: float) -> tuple[float, float, float, float, float]:
        """Returns ``(x m, y m, psi rad, v_b m/s, w_b rad/s)`` at time ``t`` s."""
        ...

    def velocity(self, t: float) -> tuple[float, float]:
        """Returns ``(v_b m/s, w_b rad/s)`` at time ``t`` s."""
        ...

    def distance(self, t: float) -> tuple[float, float]:
        """Returns the signed distance travelled by ``t`` (m) and its integral from 0 (m s)."""
        ...

    def acceleration(self, t: float) -> float:
        """Returns the forward acceleration at time ``t`` s, m/s^2 (0 at a speed step)."""
        ...

    def speed_steps(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """Returns the steps of the speed in ``[t0, t1)`` s: (time s, change m/s), in order."""
        ...

    def largest_speed_step(self) -> float:
        """Returns the largest |change| of :meth:`speed_steps` at any time, m/s."""
        ...

    def acceleration_steps(self, t0: float, t1: float) -> tuple[Any, Any]:
        """Returns the steps of the acceleration in ``[t0, t1)`` s: arrays of times (s) and
        changes (m/s^2), in order."""
        ...


@dataclass(frozen=True, slots=True)
class Observation:
    """One outer update as the tracking law sees it.

    Attributes
    ----------
    t
        Time of the update, s (on the physics step grid).
    posture_a
        TWR-A's posture ``(x m, y m, psi rad)``, as measured (with the scenario's pose
        noise, if any).
    posture_b
        TWR-B's posture at ``t``.
    v_b, w_b
        TWR-B's forward speed (m/s) and yaw rate (rad/s) at ``t``.
    reference
        TWR-B's whole trajectory: ``reference.state(t2)`` for any time ``t2``.
    a_b
        TWR-B's forward acceleration at ``t``, m/s^2 (0 at a speed step).
    """

    t: float
    posture_a: Posture
    posture_b: Posture
    v_b: float
    w_b: float
    reference: ReferenceView
    a_b: float = 0.0

    def body_error(self) -> Posture:
        """Returns the posture error B - A in TWR-A's body frame, z of eqs. (9)-(11)."""
        return body_error(self.posture_a, self.posture_b)


@runtime_checkable
class Controller(Protocol):
    """A tracking law: an :class:`Observation` in, ``(v_a m/s, w_a rad/s)`` out, or
    ``(v_a, w_a, a_a)``: the command and the acceleration (m/s^2) it asks the robot to
    lean for, which a balancing plant feeds forward to its inner loop.

    Optional attributes, read once per run: ``reset()``, called before it; ``rate_hz``
    (Hz), the rate to call it at, which the loop honours or refuses (a period that is
    not a whole number of physics steps is a ``ConfigError``), instead of the scenario's
    ``controller.rate_hz``. The command is held between calls; the plant limits it.
    """

    def command(self, obs: Observation) -> tuple[float, float]: ...


@runtime_checkable
class Shaper(Protocol):
    """Turns the held outer command into the inner loop's reference, per inner update.

    ``accel`` is the acceleration reference (m/s^2) of the last :meth:`step`; 0 for a
    shaper that passes none. :class:`twr.control.shaping.CommandShaper` is the stock one.
    """

    accel: float

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Starts the reference at ``(v m/s, w rad/s)``."""
        ...

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """Returns the next ``(v_ref m/s, w_ref rad/s)`` toward the held command."""
        ...

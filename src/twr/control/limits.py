"""What the balancing robot can follow: its command limits, from its geometry and gravity.

The shaper (:mod:`twr.control.shaping`) holds the commands to these limits, the tracking
laws plan their braking with them and the feasibility check
(:mod:`twr.control.feasibility`) judges a reference by them. No MuJoCo: the robot is
anything with a track width, a centre-of-mass height and a gravity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True)
class CommandLimits:
    """What the robot can follow: |v| <= v_max, |v w| <= a_lat, |dv/dt| <= a_max, |dw/dt|."""

    v_max: float  # m/s
    w_max: float  # rad/s
    accel_max: float  # m/s^2
    braking_accel: float  # m/s^2, what the tracking law may count on to stop
    lateral_accel_max: float  # m/s^2
    yaw_accel_max: float  # rad/s^2


UNLIMITED = CommandLimits(*(math.inf,) * 6)
"""The limits of a command that is followed as it is given."""

_ACCEL_LEAN = math.radians(8.0)
"""Angle whose tangent sets the sustained acceleration limit, g tan(8 deg), rad.

A point-mass pendulum accelerating at a leans by atan(a / g). A wheeled robot leans
more for the same acceleration (its wheels' inertia and the axle below the centre of
mass add to it: :func:`twr.control.pendulum.acceleration_trim`), so a point-mass lean of
8 deg leaves pitch and torque headroom for balance."""

_ROLLOVER_MARGIN = 0.5
"""Fraction of the static rollover acceleration g (track / 2) / h allowed in turns."""

_YAW_ACCEL = 200.0
"""Slew limit on the yaw-rate reference, rad/s^2. It only clips torque spikes, well
under the inner yaw loop's own rise: a slew limit inside the heading loop adds lag that
grows with amplitude, and a tighter one makes the paper's heading gain chatter between
+-w_max while it turns toward its reference."""

_BRAKING_SHARE = 0.5
"""Share of the slew-limited acceleration that the tracking law may plan to brake with.

The speed loop lags its reference (``twr balance``), so a robot planned to stop with
the whole slew limit overshoots; with half it does not."""


def lean_accel(gravity: float) -> float:
    """Returns the sustained forward acceleration the lean allows, g tan(8 deg), m/s^2."""
    return gravity * math.tan(_ACCEL_LEAN)


class _Robot(Protocol):
    track_width: float
    gravity: float

    def com_height(self) -> float: ...


def robot_limits(robot: _Robot, v_max: float, w_max: float) -> CommandLimits:
    """Returns the command limits of ``robot``, within the scenario's ``v_max`` and ``w_max``.

    ``robot`` is a :class:`twr.model.robot.Robot` (duck-typed): its track width (m), the
    height of its centre of mass (m) and the magnitude of its model's gravity (m/s^2).
    """
    g = robot.gravity
    accel = lean_accel(g)
    return CommandLimits(
        v_max=v_max,
        w_max=w_max,
        accel_max=accel,
        braking_accel=_BRAKING_SHARE * accel,
        lateral_accel_max=_ROLLOVER_MARGIN * g * 0.5 * robot.track_width / robot.com_height(),
        yaw_accel_max=_YAW_ACCEL,
    )

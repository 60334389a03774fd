"""The balancing plant's inner-loop update, compiled: fall checks, shaping, LQI, torques.

:func:`inner_update` is what runs at every inner update of
:class:`twr.sim.balancing.BalancingPlant`, between its ``mujoco.mj_step`` calls: it reads
the true state from MuJoCo's arrays, checks for a fall, shapes the held command
(:func:`twr.control.shaping.shape_command`), runs the law
(:func:`twr.control.balance.lqi_torques`) and writes the motor controls. It is one
function on plain arrays and floats (:func:`twr.core.jit.njit`), so that a caller in
numba can run it too. :class:`InnerIO` is the array it shares with the plant.
"""

from __future__ import annotations

import math

import numpy as np

from twr.control.balance import LQI_SATURATED, lqi_torques
from twr.control.shaping import SHAPER_ACCEL, shape_command
from twr.core.jit import njit
from twr.model.robot import balance_state_of

OK, FELL_NONFINITE, FELL_PITCH, FELL_WARNING, FELL_ESTIMATE = range(5)
"""Status of :func:`inner_update`: running, or why the robot is taken to have fallen."""

# Layout of the io array of inner_update: constants, the estimate, the statistics.
_CTRL_LEFT, _CTRL_RIGHT, _GEAR_LEFT, _GEAR_RIGHT, _PITCH_LIMIT, _USE_MEASURED, _SHAPED = range(7)
_MEASURED = 7  # 4 entries: the estimated reduced state
_PEAK_PITCH, _PEAK_TORQUE, _UPDATES, _SATURATED, _LEFT, _RIGHT, _FALL_PITCH = range(11, 18)
_N_IO = 18
TORQUE_LEFT, TORQUE_RIGHT = _LEFT, _RIGHT
"""Where in :class:`InnerIO`'s array the last update's (left, right) torques are, N m."""


@njit
def inner_update(
    xmat, qvel, warnings, ctrl, io, shaper, shaper_state, gains, model, params, state, v, w, a
):
    """One inner-loop update: checks for a fall, shapes the command, sets the LQR torques.

    Reads the true state (:func:`twr.model.robot.balance_state_of` of the chassis
    ``xmat`` and the free joint's ``qvel``); the LQR sees it, or the estimate in ``io``
    when ``io`` says so. ``(v, w)`` is the held outer command, shaped here by
    :func:`twr.control.shaping.shape_command` (``shaper``, ``shaper_state``) into the
    references (v, w, a), ``a`` (m/s^2) the shaper's acceleration reference plus the
    ``a`` given (the law's feedforward); or ``(v, w, a)`` are already shaped when ``io``
    says so (a shaper called in Python; the shaper arrays are then not read).
    ``gains`` to ``state`` are the LQI's (:attr:`twr.control.balance.BalanceController.
    kernel_inputs`). ``warnings`` are MuJoCo's warning counters, ``ctrl`` its controls.
    Returns :data:`OK` or the reason of a fall, with the fallen pitch in ``io``; ``io``
    also collects the peaks, the saturation count and the torques set.
    """
    for n in warnings:
        if n > 0:
            return FELL_WARNING
    s0, s1, s2, s3 = balance_state_of(xmat, qvel)
    # One float sum is non-finite if any term is.
    if not math.isfinite(s0 + s1 + s2 + s3):
        return FELL_NONFINITE
    if abs(s0) > io[_PITCH_LIMIT]:
        io[_FALL_PITCH] = s0
        return FELL_PITCH
    io[_PEAK_PITCH] = max(io[_PEAK_PITCH], abs(s0))
    if io[_USE_MEASURED] != 0.0:
        s0, s1, s2, s3 = io[_MEASURED], io[_MEASURED + 1], io[_MEASURED + 2], io[_MEASURED + 3]
        if not math.isfinite(s0 + s1 + s2 + s3):
            return FELL_ESTIMATE
    if io[_SHAPED] == 0.0:
        v, w = shape_command(shaper, shaper_state, v, w, a)
        a = shaper_state[SHAPER_ACCEL] + a  # the shaper's ramp and the law's feedforward
    left, right = lqi_torques(gains, model, params, state, s0, s1, s2, s3, v, w, a)
    io[_PEAK_TORQUE] = max(io[_PEAK_TORQUE], abs(left), abs(right))
    io[_UPDATES] += 1.0
    io[_SATURATED] += state[LQI_SATURATED]
    io[_LEFT], io[_RIGHT] = left, right
    ctrl[int(io[_CTRL_LEFT])] = left / io[_GEAR_LEFT]
    ctrl[int(io[_CTRL_RIGHT])] = right / io[_GEAR_RIGHT]
    return OK


def fall_reason(status: int, pitch: float = math.nan, warnings: tuple[str, ...] = ()) -> str:
    """Returns the message of a fall status of :func:`inner_update`."""
    if status == FELL_NONFINITE:
        return "non-finite state"
    if status == FELL_ESTIMATE:
        return "non-finite state estimate"
    if status == FELL_PITCH:
        return f"pitch {math.degrees(pitch):.1f} deg beyond the limit"
    if status == FELL_WARNING:
        return "MuJoCo warning: " + ", ".join(warnings)
    return f"status {status}"


class InnerIO:
    """The array :func:`inner_update` shares with its caller (:attr:`array`).

    The caller writes the constants of a run (:meth:`reset`), whether the command comes
    shaped (:attr:`shaped`) and the state estimate (:meth:`set_estimate`); the update
    writes the torques it set and what a run reports: the peak pitch and torque, the
    share of saturated updates, the pitch of a fall.
    """

    def __init__(self) -> None:
        self.array = np.zeros(_N_IO)

    def reset(
        self,
        motor_controls: tuple[tuple[int, float], tuple[int, float]],
        pitch_limit: float,
        *,
        estimated: bool,
    ) -> None:
        """Zeroes the statistics and writes the constants of a run: the motors' ((ctrl
        index, gear), ...) (:attr:`twr.model.robot.Robot.motor_controls`), the fall pitch
        (rad) and whether the law sees the estimate instead of the true state."""
        io = self.array
        io[:] = 0.0
        (ctrl_left, gear_left), (ctrl_right, gear_right) = motor_controls
        io[: _USE_MEASURED + 1] = (
            ctrl_left, ctrl_right, gear_left, gear_right, pitch_limit, float(estimated),
        )  # fmt: skip

    @property
    def shaped(self) -> bool:
        """Returns whether the update takes its references as given (shaped in Python)."""
        return bool(self.array[_SHAPED])

    @shaped.setter
    def shaped(self, value: bool) -> None:
        self.array[_SHAPED] = float(value)

    def set_estimate(self, s: np.ndarray) -> None:
        """Writes the estimated reduced state the law sees at the next update."""
        self.array[_MEASURED : _MEASURED + 4] = s

    @property
    def torques(self) -> tuple[float, float]:
        """Returns the (left, right) wheel torques of the last update, N m."""
        return float(self.array[_LEFT]), float(self.array[_RIGHT])

    @property
    def peak_pitch(self) -> float:
        """Returns the largest |pitch| seen by the updates, rad."""
        return float(self.array[_PEAK_PITCH])

    @property
    def peak_torque(self) -> float:
        """Returns the largest |wheel torque| set, N m."""
        return float(self.array[_PEAK_TORQUE])

    @property
    def fall_pitch(self) -> float:
        """Returns the pitch of a :data:`FELL_PITCH`, rad."""
        return float(self.array[_FALL_PITCH])

    def saturation_fraction(self) -> float:
        """Returns the share of updates in which a wheel hit its torque limit."""
        updates = self.array[_UPDATES]
        return float(self.array[_SATURATED] / updates) if updates else 0.0

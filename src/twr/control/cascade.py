r"""Analysis of the linearized cascade: the robot's pitch pole, the along-track mode's
damping and the delays of the robot's command responses.

Each function takes a designed loop (:class:`twr.control.lqi.BalanceDesign`, or anything
with its ``A``, ``B``, ``command_gain`` and ``dt``) and, where the command passes through
the shaper's lead (:class:`twr.control.shaping.CommandShaper`), the lead's zero and ratio;
the lead is discretised by :func:`twr.control.shaping.lead_coefficients`, as the shaper
does. Slew, speed and rollover limits are left out: these are the small-signal loops.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from twr.control.pendulum import VELOCITY, YAW_RATE
from twr.control.shaping import LEAD_RATIO, lead_coefficients
from twr.core.errors import ConfigError

_MIN_PITCH_POLE = 1e-3  # rad/s


class _Loop(Protocol):
    A: np.ndarray
    B: np.ndarray
    command_gain: np.ndarray
    dt: float


def unstable_pole(a_discrete: np.ndarray, dt: float) -> float:
    """Returns the fastest unstable open-loop pole, rad/s, of a discrete model sampled at ``dt``.

    For the reduced model of the balancing robot this is its falling pitch mode,
    about sqrt(g / l) for a pendulum whose centre of mass is ``l`` above the axle.

    Raises
    ------
    ConfigError
        On ``model``: the model has no unstable pole (it is not an inverted pendulum).
    """
    poles = np.log(np.linalg.eigvals(a_discrete).astype(complex)) / dt
    fastest = float(np.max(poles.real))
    # Rounding leaves the cyclic modes of a hanging (stable) pendulum near +1e-8 rad/s;
    # a real pitch pole is sqrt(g / l), above 1 rad/s for any l under 10 m.
    if fastest <= _MIN_PITCH_POLE:
        raise ConfigError("model", "the reduced model has no unstable pitch pole: is it inverted?")
    return fastest


def along_track_damping(
    loop: _Loop,
    gain: float,
    *,
    lead_zero: float = math.inf,
    lead_ratio: float = LEAD_RATIO,
) -> float:
    """Returns the smallest damping ratio of the linearized along-track cascade.

    The loop: the tracking law's speed correction ``v_ref = gain z_1`` (1/s), through
    the shaper's lead (if ``lead_zero`` is finite), into the inner closed loop on the
    reduced model, whose speed closes ``z_1' = -v``. With integral action the command
    response is the reference model's (the integrator stays at zero on the nominal
    model), so its gain is the one used (``command_gain``).
    """
    a, b, k, dt = loop.A, loop.B, loop.command_gain, loop.dt
    closed = a - b @ k
    drive = (b @ k)[:, VELOCITY]  # response of the state to v_ref (s_ref = (0, 0, v_ref, 0))
    decay, g = lead_coefficients(lead_zero, lead_ratio, dt)
    n = closed.shape[0]
    m = np.zeros((n + 2, n + 2))  # state: (reduced state, z_1, lead state q)
    m[:n, :n] = closed
    m[:n, n] = drive * gain * g  # v_ref = q + (u - q) g with u = gain z_1
    m[:n, n + 1] = drive * (1.0 - g)
    m[n, VELOCITY] = -dt
    m[n, n] = 1.0
    m[n + 1, n] = (1.0 - decay) * gain
    m[n + 1, n + 1] = decay
    eig = np.linalg.eigvals(m)
    eig = eig[np.abs(eig) > 1e-12]  # without a lead its state is a pole at z = 0
    poles = np.log(eig.astype(complex)) / dt
    poles = poles[np.abs(poles) > 1e-9]  # the integrators of the cyclic states
    return float(np.min(-poles.real / np.abs(poles)))


def response_delays(
    loop: _Loop,
    *,
    lead_zero: float = math.inf,
    lead_ratio: float = LEAD_RATIO,
    horizon_s: float = 10.0,
) -> tuple[float, float]:
    r"""Returns the mean delays (s) of the robot's speed and yaw-rate responses to a step.

    The linearized cascade of :func:`along_track_damping` without the outer loop: a
    unit step of the command through the shaper's lead (speed only; none for an infinite
    ``lead_zero``) into the inner closed loop. The mean delay of a response y to a unit
    step is the area between them over ``horizon_s``, :math:`\int_0^T (1 - y)\,dt`: the
    time shift of the best matching delayed step (an undershoot, the balancing robot
    rolling back first, counts as delay).
    """
    a, b, k, dt = loop.A, loop.B, loop.command_gain, loop.dt
    closed, drive = a - b @ k, b @ k
    decay, gain = lead_coefficients(lead_zero, lead_ratio, dt)
    n, steps = closed.shape[0], round(horizon_s / dt)
    delays = []
    for channel, lead in ((VELOCITY, True), (YAW_RATE, False)):
        # The step through the lead, q' = decay q + (1 - decay), r = gain + (1 - gain) q',
        # and the loop, x' = closed x + drive r, as one linear system z' = M z + u from
        # rest; the sum of its first ``steps`` states in closed form.
        d, g = (decay, gain) if lead else (0.0, 1.0)
        col = drive[:, channel]
        m = np.zeros((n + 1, n + 1))
        m[:n, :n] = closed
        m[:n, n] = col * (1.0 - g) * d
        m[n, n] = d
        u = np.append(col * (g + (1.0 - g) * (1.0 - d)), 1.0 - d)
        inverse = np.linalg.inv(np.eye(n + 1) - m)
        tail = m @ inverse @ (np.eye(n + 1) - np.linalg.matrix_power(m, steps)) @ u
        total = inverse @ (steps * u - tail)  # z_1 + ... + z_steps
        delays.append(float((steps - total[channel]) * dt))
    return delays[0], delays[1]

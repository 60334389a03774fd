"""The wheeled inverted pendulum the balance loop controls: its reduced state, its analytic
linear model and the trim of a steady acceleration.

The balance loop is designed on MuJoCo's own linearization of the robot
(:meth:`twr.model.robot.Robot.linearize`); the analytic model here is the closed form
that linearization is checked against, and the trim is solved on whichever discrete
model the design uses.
"""

from __future__ import annotations

import numpy as np

from twr.core.errors import DesignError

N_STATE = 4
"""Length of the reduced state: (pitch rad, pitch rate rad/s, forward velocity m/s, yaw rate
rad/s), the order of :data:`twr.model.robot.BALANCE_STATE`."""

N_INPUT = 2
"""Length of the input: the (left, right) wheel torques, N m."""

PITCH, PITCH_RATE, VELOCITY, YAW_RATE = range(N_STATE)
"""Indices of the reduced state (:data:`N_STATE`)."""


def wip_model(
    *,
    body_mass: float,
    body_com_height: float,
    body_pitch_inertia: float,
    body_yaw_inertia: float,
    wheel_mass: float,
    wheel_radius: float,
    wheel_spin_inertia: float,
    wheel_yaw_inertia: float,
    track_width: float,
    gravity: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Returns the continuous linear wheeled-inverted-pendulum model (A_c, B_c).

    Planar Lagrangian model (Grasser et al. 2002 "JOE"; Kim & Kwon 2015) with rigid
    rolling wheels, linearized upright, on the reduced state (:data:`N_STATE`) and per
    N m of (left, right) wheel torque. With ``h`` the body COM height above the axle,
    ``x`` the axle travel, ``theta`` the pitch and ``tau = tau_l + tau_r`` (torque on
    the wheels, reaction on the body):

    .. math::

        \\begin{bmatrix} M + 2 m_w + 2 I_w / r^2 & M h \\\\ M h & I_b + M h^2 \\end{bmatrix}
        \\begin{bmatrix} \\ddot x \\\\ \\ddot\\theta \\end{bmatrix}
        = \\begin{bmatrix} \\tau / r \\\\ M g h \\theta - \\tau \\end{bmatrix},
        \\qquad
        J \\ddot\\psi = \\frac{b}{2 r} (\\tau_r - \\tau_l),

    with :math:`J = I_{b,z} + 2 (I_{w,z} + m_w b^2 / 4) + 2 I_w b^2 / (4 r^2)`.

    Parameters are SI: masses kg, lengths m (``body_com_height`` above the axle),
    inertias kg m^2 about the respective centres of mass, ``gravity`` m/s^2 (the
    model's).
    """
    M, h, r, b = body_mass, body_com_height, wheel_radius, track_width
    mass = np.array(
        [
            [M + 2 * wheel_mass + 2 * wheel_spin_inertia / r**2, M * h],
            [M * h, body_pitch_inertia + M * h**2],
        ]
    )
    inv = np.linalg.inv(mass)
    gravity_col = inv @ np.array([0.0, M * gravity * h])  # d(xdd, thdd) / d theta
    torque_col = inv @ np.array([1.0 / r, -1.0])  # d(xdd, thdd) / d tau
    J = (
        body_yaw_inertia
        + 2 * (wheel_yaw_inertia + wheel_mass * b**2 / 4)
        + 2 * wheel_spin_inertia * b**2 / (4 * r**2)
    )
    yaw_gain = b / (2 * r * J)
    A = np.zeros((N_STATE, N_STATE))
    A[PITCH, PITCH_RATE] = 1.0
    A[PITCH_RATE, PITCH] = gravity_col[1]
    A[VELOCITY, PITCH] = gravity_col[0]
    B = np.zeros((N_STATE, N_INPUT))
    B[PITCH_RATE, :] = torque_col[1]
    B[VELOCITY, :] = torque_col[0]
    B[YAW_RATE, :] = (-yaw_gain, yaw_gain)
    return A, B


def acceleration_trim(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[float, float]:
    """Returns the trim (pitch rad, torque N m per wheel) per m/s^2 of steady acceleration.

    On the discrete model ``s+ = A s + B tau`` with equal wheel torques: the state
    whose pitch and pitch rate hold while the speed grows by ``a dt`` per step,
    :math:`(A - I)\\,s + B\\,(\\tau, \\tau)^T = (0, 0, \\Delta t, \\cdot)^T` per unit of
    ``a``, solved for (pitch, pitch rate, tau) at zero speed and yaw rate. For the
    planar wheeled inverted pendulum of :func:`wip_model` it is
    :math:`\\theta = a\\,(M h + r M_w) / (M g h)` with
    :math:`M_w = M + 2 m_w + 2 I_w / r^2` (the wheels' torque is :math:`r M_w a`).

    Raises
    ------
    DesignError
        The model has no steady acceleration (it is not a wheeled pendulum).
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).sum(axis=1)
    step = a - np.eye(a.shape[0])
    rows = [PITCH, PITCH_RATE, VELOCITY]
    lhs = np.column_stack([step[rows, PITCH], step[rows, PITCH_RATE], b[rows]])
    try:
        pitch, _, torque = np.linalg.solve(lhs, np.array([0.0, 0.0, dt]))
    except np.linalg.LinAlgError:
        message = "the model has no steady acceleration: is it a wheeled pendulum?"
        raise DesignError(message) from None
    return float(pitch), float(torque)

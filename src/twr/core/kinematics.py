"""Planar kinematics of the two robots and their posture error (paper section II).

A *posture* is ``(x, y, psi)``: position in metres in the inertial frame and
heading in radians, counter-clockwise from the inertial x axis, eq. (1).
Errors are TWR-B minus TWR-A, as in eqs. (6)-(7).

The posture functions work on one robot, given as any sequence of three floats,
and return tuples of floats: the loop calls them at every outer update, and compiled
kernels call the same source (:func:`twr.core.jit.kernel_ready`). The
error dynamics and their Jacobians, used to design the tracking LQR, work on
arrays and broadcast over a batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from twr.core.jit import kernel_ready

Array = NDArray[np.float64]
Posture = tuple[float, float, float]

X, Y, PSI = 0, 1, 2
"""Indices of a posture ``(x, y, psi)``: metres, metres, radians (eq. 1)."""

V, W = 0, 1
"""Indices of a velocity command ``(v, w)``: m/s forward, rad/s yaw rate (eq. 18)."""


@kernel_ready
def wrap_angle(angle):
    """Returns ``angle`` (a float or an array, rad) wrapped to the interval (-pi, pi]."""
    # Operators only, so one expression serves floats and numpy arrays alike.
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def unicycle_rates(posture: ArrayLike, v: ArrayLike, w: ArrayLike) -> Array:
    """Returns the posture rates of a unicycle, eqs. (2)-(3).

    .. math:: \\dot x = v \\cos\\psi,\\quad \\dot y = v \\sin\\psi,\\quad \\dot\\psi = w
    """
    posture = np.asarray(posture, dtype=float)
    v = np.asarray(v, dtype=float)
    psi = posture[..., PSI]
    return np.stack(np.broadcast_arrays(v * np.cos(psi), v * np.sin(psi), w), axis=-1)


def unicycle_advance(posture: Sequence[float], v: float, w: float, dt: float) -> Posture:
    """Returns the posture after ``dt`` seconds at constant ``(v, w)``, integrated exactly.

    The path is a circular arc of radius ``v / w`` (a straight line when ``w = 0``):

    .. math::
        x_1 = x_0 + v\\,\\mathrm{sinc}(w\\,dt/2)\\,dt\\,\\cos(\\psi_0 + w\\,dt/2)

    and the same with ``sin`` for ``y``; ``psi_1 = psi_0 + w dt`` (not wrapped).
    """
    x, y, psi = posture
    half = 0.5 * w * dt
    chord = v * dt * (math.sin(half) / half if half != 0.0 else 1.0)
    mid = psi + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), psi + w * dt


@kernel_ready
def posture_error(posture_a: Sequence[float], posture_b: Sequence[float]) -> Posture:
    """Returns the inertial posture error B - A, eqs. (6)-(8), heading error wrapped.

    Each posture is ``(x, y, psi)``: floats, or three arrays for many at once.
    """
    return (
        posture_b[0] - posture_a[0],
        posture_b[1] - posture_a[1],
        wrap_angle(posture_b[2] - posture_a[2]),
    )


@kernel_ready
def body_error(posture_a: Sequence[float], posture_b: Sequence[float]) -> Posture:
    """Returns the posture error in TWR-A's body frame, z = R_AI (xi_b - xi_a), eqs. (9)-(11)."""
    ex, ey, epsi = posture_error(posture_a, posture_b)
    c, s = math.cos(posture_a[2]), math.sin(posture_a[2])
    return c * ex + s * ey, -s * ex + c * ey, epsi


def rotation_ai(psi_a: float) -> Array:
    """Returns R_AI, the rotation from the inertial frame to TWR-A's body frame, eq. (10)."""
    c, s = math.cos(psi_a), math.sin(psi_a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def error_dynamics(z: ArrayLike, u: ArrayLike, v_b: ArrayLike, w_b: ArrayLike) -> Array:
    """Returns dz/dt of the body-frame posture error, eqs. (15) and (19).

    .. math::
        f(z, u) = \\begin{bmatrix} u_2 z_2 + v_b \\cos z_3 - u_1 \\\\
                                   -u_2 z_1 + v_b \\sin z_3 \\\\
                                   w_b - u_2 \\end{bmatrix}

    with ``z = (x_A, y_A, psi_A)`` the error (17) and ``u = (v_a, w_a)`` the
    command of TWR-A (18).
    """
    z = np.asarray(z, dtype=float)
    u = np.asarray(u, dtype=float)
    v_b = np.asarray(v_b, dtype=float)
    u1, u2 = u[..., V], u[..., W]
    z1, z2, z3 = z[..., 0], z[..., 1], z[..., 2]
    return np.stack(
        np.broadcast_arrays(
            u2 * z2 + v_b * np.cos(z3) - u1,
            -u2 * z1 + v_b * np.sin(z3),
            w_b - u2,
        ),
        axis=-1,
    )


def error_jacobians(z_q: ArrayLike, u_q: ArrayLike, v_b: ArrayLike) -> tuple[Array, Array]:
    """Returns the Jacobians A = df/dz and B = df/du of eq. (19) at (z_q, u_q), eqs. (27)-(28).

    .. math::
        A = \\begin{bmatrix} 0 & u_{2q} & -v_b \\sin z_{3q} \\\\
                             -u_{2q} & 0 & v_b \\cos z_{3q} \\\\
                             0 & 0 & 0 \\end{bmatrix},\\qquad
        B = \\begin{bmatrix} -1 & z_{2q} \\\\ 0 & -z_{1q} \\\\ 0 & -1 \\end{bmatrix}

    At the paper's design point z_q = 0, u_q = (1, 0), v_b = 1 these are the
    matrices printed under eq. (52). Batched inputs give ``(N, 3, 3)`` and ``(N, 3, 2)``.
    """
    z_q = np.asarray(z_q, dtype=float)
    u_q = np.asarray(u_q, dtype=float)
    v_b = np.asarray(v_b, dtype=float)
    shape = np.broadcast_shapes(z_q.shape[:-1], u_q.shape[:-1], v_b.shape)
    z1, z2, z3 = (np.broadcast_to(z_q[..., i], shape) for i in range(3))
    u2 = np.broadcast_to(u_q[..., W], shape)
    v_b = np.broadcast_to(v_b, shape)

    a = np.zeros((*shape, 3, 3))
    a[..., 0, 1] = u2
    a[..., 0, 2] = -v_b * np.sin(z3)
    a[..., 1, 0] = -u2
    a[..., 1, 2] = v_b * np.cos(z3)

    b = np.zeros((*shape, 3, 2))
    b[..., 0, 0] = -1.0
    b[..., 0, 1] = z2
    b[..., 1, 1] = -z1
    b[..., 2, 1] = -1.0
    return a, b

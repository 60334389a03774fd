"""Planar kinematics of the two robots and their posture error (paper section II).

A *posture* is ``(x, y, psi)``: position in metres in the inertial frame and
heading in radians, counter-clockwise from the inertial x axis, eq. (1).
Every function accepts one posture of shape ``(3,)`` or a batch of shape
``(N, 3)`` (velocities then of shape ``()`` or ``(N,)``) and broadcasts with
the same code, so the tracking controllers run on many robots at once.

Errors are TWR-B minus TWR-A, as in eqs. (6)-(7).

The simulation loop works on one robot, thousands of times per run, where
numpy's per-call overhead on ``(3,)`` arrays dominates. So the functions it
calls take a float fast path for one posture, and the ``..._floats`` functions
are the same formulas on plain floats; the results agree with the array code
to the last bit or so (issue 6).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

X, Y, PSI = 0, 1, 2
"""Indices of a posture ``(x, y, psi)``: metres, metres, radians (eq. 1)."""

V, W = 0, 1
"""Indices of a velocity command ``(v, w)``: m/s forward, rad/s yaw rate (eq. 18)."""


def wrap_angle(angle: ArrayLike) -> Array:
    """Returns ``angle`` wrapped to the interval (-pi, pi], in radians."""
    angle = np.asarray(angle, dtype=float)
    wrapped = np.pi - np.mod(np.pi - angle, 2.0 * np.pi)
    return wrapped


def wrap_angle_float(angle: float) -> float:
    """Returns ``angle`` wrapped to (-pi, pi], rad: :func:`wrap_angle` for one float."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def single_posture(posture: ArrayLike) -> tuple[float, float, float] | None:
    """Returns ``posture`` as three floats if it is one posture array of shape (3,), else None."""
    if type(posture) is np.ndarray and posture.shape == (3,):
        x, y, psi = posture.tolist()
        return x, y, psi
    return None


def unicycle_rates(posture: ArrayLike, v: ArrayLike, w: ArrayLike) -> Array:
    """Returns the posture rates of a unicycle, eqs. (2)-(3).

    .. math:: \\dot x = v \\cos\\psi,\\quad \\dot y = v \\sin\\psi,\\quad \\dot\\psi = w
    """
    posture = np.asarray(posture, dtype=float)
    v = np.asarray(v, dtype=float)
    psi = posture[..., PSI]
    return np.stack(np.broadcast_arrays(v * np.cos(psi), v * np.sin(psi), w), axis=-1)


def unicycle_advance(posture: ArrayLike, v: ArrayLike, w: ArrayLike, dt: float) -> Array:
    """Returns the posture after ``dt`` seconds at constant ``(v, w)``, integrated exactly.

    The path is a circular arc of radius ``v / w`` (a straight line when ``w = 0``):

    .. math::
        x_1 = x_0 + v\\,\\mathrm{sinc}(w\\,dt/2)\\,dt\\,\\cos(\\psi_0 + w\\,dt/2)

    and the same with ``sin`` for ``y``; ``psi_1 = psi_0 + w dt``. The ``sinc``
    form has no division by ``w`` and so no special case at ``w = 0``.
    """
    one = single_posture(posture)
    if one is not None and isinstance(v, float | int) and isinstance(w, float | int):
        return np.array(unicycle_advance_floats(*one, float(v), float(w), float(dt)))
    posture = np.asarray(posture, dtype=float)
    v = np.asarray(v, dtype=float)
    w = np.asarray(w, dtype=float)
    half = 0.5 * w * dt
    chord = v * dt * np.sinc(half / np.pi)  # numpy's sinc is sin(pi x) / (pi x)
    mid = posture[..., PSI] + half
    return np.stack(
        np.broadcast_arrays(
            posture[..., X] + chord * np.cos(mid),
            posture[..., Y] + chord * np.sin(mid),
            posture[..., PSI] + w * dt,
        ),
        axis=-1,
    )


def unicycle_advance_floats(
    x: float, y: float, psi: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Returns :func:`unicycle_advance` of one posture ``(x m, y m, psi rad)``, as floats."""
    half = 0.5 * w * dt
    # numpy's sinc(u) = sin(pi u) / (pi u), with u = 0 replaced by 1e-20: the same here.
    u = half / math.pi
    arg = math.pi * (u if u != 0.0 else 1.0e-20)
    chord = v * dt * (math.sin(arg) / arg)
    mid = psi + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid), psi + w * dt


def posture_error(posture_a: ArrayLike, posture_b: ArrayLike) -> Array:
    """Returns the inertial posture error B - A, eqs. (6)-(8), heading error wrapped."""
    diff = np.asarray(posture_b, dtype=float) - np.asarray(posture_a, dtype=float)
    diff[..., PSI] = wrap_angle(diff[..., PSI])
    return diff


def posture_error_floats(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Returns :func:`posture_error` B - A of one pair of postures, as floats."""
    return b[0] - a[0], b[1] - a[1], wrap_angle_float(b[2] - a[2])


def rotation_ai(psi_a: ArrayLike) -> Array:
    """Returns R_AI, the rotation from the inertial frame to TWR-A's body frame, eq. (10)."""
    psi_a = np.asarray(psi_a, dtype=float)
    c, s = np.cos(psi_a), np.sin(psi_a)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack(
        [
            np.stack([c, s, zero], axis=-1),
            np.stack([-s, c, zero], axis=-1),
            np.stack([zero, zero, one], axis=-1),
        ],
        axis=-2,
    )


def body_error(posture_a: ArrayLike, posture_b: ArrayLike) -> Array:
    """Returns the posture error in TWR-A's body frame, z = R_AI (xi_b - xi_a), eqs. (9)-(11).

    Written out rather than as a matrix product so that it costs nothing per step.
    """
    posture_a = np.asarray(posture_a, dtype=float)
    err = posture_error(posture_a, posture_b)
    c, s = np.cos(posture_a[..., PSI]), np.sin(posture_a[..., PSI])
    return np.stack(
        [
            c * err[..., X] + s * err[..., Y],
            -s * err[..., X] + c * err[..., Y],
            err[..., PSI],
        ],
        axis=-1,
    )


def body_error_floats(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Returns :func:`body_error` z = R_AI (xi_b - xi_a) of one pair of postures, as floats."""
    ex, ey, epsi = posture_error_floats(a, b)
    c, s = math.cos(a[2]), math.sin(a[2])
    return c * ex + s * ey, -s * ex + c * ey, epsi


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

"""The robot's linear models: MuJoCo's tangent model over a torque hold, and its reduction.

The inner loop is designed on the reduced model (:data:`~twr.model.state.BALANCE_STATE`),
taken from MuJoCo's own finite-difference linearization of the robot, upright at the
soft contact's rest (:mod:`twr.model.contact`).
"""

from __future__ import annotations

from typing import Protocol

import mujoco
import numpy as np

from twr.model.elements import Elements

_FD_EPS = 1e-6  # finite-difference step of mjd_transitionFD (tangent units)

Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class Linearizable(Protocol):
    """What the linearization reads of a robot (:class:`twr.model.robot.Robot`)."""

    @property
    def model(self) -> mujoco.MjModel: ...
    @property
    def data(self) -> mujoco.MjData: ...
    @property
    def elements(self) -> Elements: ...
    @property
    def rolling_radius(self) -> float: ...
    def steps_per(self, dt: float) -> int: ...
    def reset(self, *, speed: float) -> None: ...
    def tangent_model(self, dt: float, speed: float) -> Matrices: ...


def tangent_model(robot: Linearizable, dt: float, speed: float = 0.0) -> Matrices:
    """Returns the full tangent-space model over a torque hold and the reduction maps.

    With :math:`x_{k+1} = A x_k + B u_k` the one-physics-step transition from
    ``mjd_transitionFD`` (tangent space, ``2 nv`` states; ``u`` in N m), a zero-order
    hold of ``n = dt / timestep`` steps gives

    .. math::

        A_n = A^n, \\qquad B_n = \\sum_{k=0}^{n-1} A^k B .

    Returns ``(A_n, B_n, P, L)`` with ``P, L`` of :func:`reduction_maps`. Linearized
    upright at the soft-contact equilibrium, heading 0, driving at ``speed`` m/s; the
    robot's state is restored afterwards.
    """
    n = robot.steps_per(dt)
    m, d, e = robot.model, robot.data, robot.elements
    saved = (d.time, d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy())
    robot.reset(speed=speed)
    d.ctrl[:] = 0.0
    nx = 2 * m.nv + m.na
    a1 = np.zeros((nx, nx))
    b1 = np.zeros((nx, m.nu))
    mujoco.mjd_transitionFD(m, d, _FD_EPS, True, a1, b1, None, None)
    d.time, d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = saved
    mujoco.mj_forward(m, d)
    b1 = b1[:, e.actuators] / e.gear  # per N m of wheel torque
    an = np.eye(nx)
    bn = np.zeros_like(b1)
    for _ in range(n):
        bn = bn + an @ b1
        an = a1 @ an
    p, lift = reduction_maps(m.nv, nx, e, robot.rolling_radius)
    return an, bn, p, lift


def reduction_maps(
    nv: int, nx: int, elements: Elements, rolling_radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (P, L) between the tangent state (``nx`` long) and the reduced state.

    ``P`` (4 x nx) maps a tangent state to :data:`~twr.model.state.BALANCE_STATE` at
    heading 0; ``L`` (nx x 4) lifts a reduced state to a rolling-without-slip tangent
    state (chassis velocity equal to the rolling speed), with ``P L = I``.
    """
    e = elements
    r, b = rolling_radius, e.track_width
    rot = e.root_dofadr + 3  # tangent rotation of the free joint, chassis frame
    wy = nv + e.root_dofadr + 4  # chassis pitch rate (chassis frame)
    wz = nv + e.root_dofadr + 5
    vx = nv + e.root_dofadr  # axle velocity along +x (world)
    left, right = nv + e.wheel_dofadr
    p = np.zeros((4, nx))
    p[0, rot + 1] = 1.0
    p[1, wy] = 1.0
    p[2, vx] = 1.0
    p[3, wz] = 1.0
    lift = np.zeros((nx, 4))
    lift[rot + 1, 0] = 1.0
    lift[[wy, left, right], 1] = (1.0, -1.0, -1.0)  # pitching about the axle, no rolling
    lift[[vx, left, right], 2] = (1.0, 1.0 / r, 1.0 / r)
    lift[[wz, left, right], 3] = (1.0, -b / (2 * r), b / (2 * r))
    return p, lift


def reduced_model(
    robot: Linearizable, dt: float, speed: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Returns the discrete reduced model (A, B) over a torque hold of ``dt`` s.

    .. math:: s_{k+1} = A s_k + B \\tau_k, \\qquad A = P A_n L, \\quad B = P B_n,

    with ``s`` in :data:`~twr.model.state.BALANCE_STATE` order, ``tau`` = (left, right)
    wheel torques in N m, and ``A_n, B_n, P, L`` from the robot's
    :meth:`~twr.model.robot.Robot.tangent_model`. The reduced state leaves out the
    cyclic coordinates (x, y, heading, wheel angles: their unit-circle modes make the
    discrete Riccati equation unsolvable) and the fast, stable modes (tyre slip,
    vertical bounce, roll), which the lift ``L`` sets to their rolling-without-slip
    values.
    """
    an, bn, p, lift = robot.tangent_model(dt, speed)
    return p @ an @ lift, p @ bn

"""The robot's state conventions: the chassis's Euler angles and the balance loop's state.

Conventions (SI units, radians): x forward, y left, z up. Heading is measured
counter-clockwise from the inertial +x axis; pitch is positive when the chassis leans
forward (a positive rotation about the axle, which is the chassis +y axis).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twr.core.jit import njit

BALANCE_STATE = ("pitch", "pitch_rate", "forward_velocity", "yaw_rate")
"""Order of the reduced state ``s`` of the inner (balance) loop, SI units.

- ``pitch``: chassis pitch, rad, positive leaning forward (ZYX Euler angle).
- ``pitch_rate``: its time derivative, rad/s.
- ``forward_velocity``: velocity of the axle midpoint along the heading, m/s.
- ``yaw_rate``: time derivative of the heading, rad/s, positive CCW seen from
  above (turning left).

Both velocities are those of the chassis in the heading frame, not the wheels'
rolling speeds. With MuJoCo's soft contacts a torque first spins the wheel up
against the floor (tyre slip) and moves the chassis only through the contact
force; a state of wheel rolling speeds (:meth:`twr.model.robot.Robot.wheel_state`)
would carry that fast slip transient into the 4-state model, whose lift assumes no
slip, and the full model's slow closed-loop poles would then stray further from the
reduced model's (``tests/test_robot.py`` compares the two choices).
"""


@njit
def chassis_euler(xmat: np.ndarray) -> tuple[float, float, float]:
    """Returns (roll, pitch, heading), rad, ZYX Euler angles of a row-major rotation (9,)."""
    heading = math.atan2(xmat[3], xmat[0])
    pitch = math.atan2(-xmat[6], math.sqrt(xmat[7] * xmat[7] + xmat[8] * xmat[8]))
    roll = math.atan2(xmat[7], xmat[8])
    return roll, pitch, heading


@njit
def balance_state_of(xmat: np.ndarray, qvel: np.ndarray) -> tuple[float, float, float, float]:
    """Returns :data:`BALANCE_STATE` from the chassis rotation and the free joint's velocity.

    ``xmat`` is the chassis rotation, row-major (9,); ``qvel`` the free joint's six
    velocities (world linear, chassis-frame angular). Euler rates of ZYX angles from
    the chassis-frame angular velocity w:
    pitch' = cos(roll) w_y - sin(roll) w_z and
    heading' = (sin(roll) w_y + cos(roll) w_z) / cos(pitch).
    """
    roll, pitch, heading = chassis_euler(xmat)
    c, s = math.cos(roll), math.sin(roll)
    wy, wz = qvel[4], qvel[5]
    return (
        pitch,
        c * wy - s * wz,
        math.cos(heading) * qvel[0] + math.sin(heading) * qvel[1],
        (s * wy + c * wz) / math.cos(pitch),
    )


def quat_from_heading_pitch(heading: float, pitch: float) -> np.ndarray:
    """Returns the chassis quaternion Rz(heading) Ry(pitch), MuJoCo (w, x, y, z) order."""
    qz = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
    qy = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qz, qy)
    return out


def euler_of_quat(quat: np.ndarray) -> tuple[float, float, float]:
    """Returns (roll, pitch, heading), rad, of a quaternion (w, x, y, z), normalized first."""
    q = np.asarray(quat, dtype=float)
    xmat = np.zeros(9)
    mujoco.mju_quat2Mat(xmat, q / np.linalg.norm(q))
    return chassis_euler(xmat)

"""The robot standing on the floor: the soft contact's rest, the rolling radius, the pose.

MuJoCo's contacts are soft: a wheel at rest sinks into the floor until the contact force
carries the robot's weight. :func:`ground_sink` finds that depth, where the robot is
placed (:func:`set_pose`) so that it does not bounce, and where the linearization is
taken; MuJoCo puts the contact point midway through the penetration, so a wheel rolls
without slip at :func:`rolling_radius`, not at the sphere radius.
"""

from __future__ import annotations

import mujoco
import numpy as np

from twr.model.elements import Elements
from twr.model.state import quat_from_heading_pitch

_SINK_RANGE = (-0.02, 0.0)  # m: 2 cm is far beyond any sane soft contact
_BISECTIONS = 50  # halvings: 2 cm / 2^50 is below a double's resolution at the axle height


def set_pose(
    qpos: np.ndarray,
    elements: Elements,
    x: float,
    y: float,
    heading: float,
    pitch: float,
    *,
    sink: float,
) -> None:
    """Writes into ``qpos`` the robot on the floor: axle midpoint at (x, y), m, with the
    wheels ``sink`` m deep, heading and pitch in rad, wheel angles 0."""
    a = elements.root_qposadr
    qpos[a : a + 3] = (x, y, elements.wheel_radius - sink)  # spheres: axle height is pitch-free
    qpos[a + 3 : a + 7] = quat_from_heading_pitch(heading, pitch)
    qpos[elements.wheel_qposadr] = 0.0


def ground_sink(model: mujoco.MjModel, data: mujoco.MjData, elements: Elements) -> float:
    """Returns how far the axle sits below the wheel radius at rest (soft contact), m.

    Bisects the chassis height, upright and at rest, until the vertical acceleration
    vanishes: the static equilibrium. Overwrites ``data``'s positions and velocities.
    """
    lo, hi = _SINK_RANGE
    z_dof = elements.root_dofadr + 2
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        set_pose(data.qpos, elements, 0.0, 0.0, 0.0, 0.0, sink=-mid)
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        if data.qacc[z_dof] > 0.0:  # pushed up: too deep
            lo = mid
        else:
            hi = mid
    return -0.5 * (lo + hi)


def rolling_radius(wheel_radius: float, sink: float) -> float:
    """Returns the effective rolling radius, m: the sphere radius less half the sink."""
    return wheel_radius - 0.5 * sink


def com_height(model: mujoco.MjModel, elements: Elements, sink: float) -> float:
    """Returns the height of the robot's centre of mass above the floor, upright at rest, m.

    Computed on a scratch MjData of ``model``.
    """
    scratch = mujoco.MjData(model)
    scratch.qpos[:] = model.qpos0
    a = elements.root_qposadr
    scratch.qpos[a : a + 3] = (0.0, 0.0, elements.wheel_radius - sink)
    scratch.qpos[a + 3 : a + 7] = quat_from_heading_pitch(0.0, 0.0)
    mujoco.mj_kinematics(model, scratch)
    mujoco.mj_comPos(model, scratch)
    return float(scratch.subtree_com[elements.chassis][2])

"""The model contract, checked: the named elements of a compiled robot, bound by name.

models/README.md ("Model contract") says what each element must be; the names come from
:mod:`twr.model.contract`. :func:`bind_elements` finds them in a compiled model and
checks their kinds, places and parameters; the first element missing or wrong raises
:class:`ModelError` with one line naming it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from twr.core.errors import ModelError
from twr.model.contract import (
    CHASSIS_BODY,
    HOME_KEY,
    IMU_SITE,
    MOTORS,
    ROOT_JOINT,
    SENSORS,
    WHEEL_BODIES,
    WHEEL_GEOMS,
    WHEEL_JOINTS,
)
from twr.model.state import euler_of_quat

_OBJ, _SENS = mujoco.mjtObj, mujoco.mjtSensor
_SENSOR_KINDS = (  # type and target of each of contract.SENSORS, in its order
    (_SENS.mjSENS_GYRO, _OBJ.mjOBJ_SITE, IMU_SITE),
    (_SENS.mjSENS_ACCELEROMETER, _OBJ.mjOBJ_SITE, IMU_SITE),
    (_SENS.mjSENS_JOINTPOS, _OBJ.mjOBJ_JOINT, WHEEL_JOINTS[0]),
    (_SENS.mjSENS_JOINTPOS, _OBJ.mjOBJ_JOINT, WHEEL_JOINTS[1]),
)
_PLACE_TOL = 1e-9  # m: an offset the contract says is 0 is 0 up to the parse of "0"
# A keyframe is written, not measured: 1e-6 (m, rad, m/s, rad/s) admits the round-off of
# a value printed to six significant digits and nothing a reader would call moved.
_KEY_TOL = 1e-6


@dataclass(frozen=True)
class Elements:
    """The model contract's elements of one compiled model: ids, addresses, geometry."""

    chassis: int
    """Body id of the chassis."""
    root_qposadr: int
    """Index of the free joint's first position (x) in ``qpos``."""
    root_dofadr: int
    """Index of the free joint's first velocity in ``qvel``."""
    wheel_bodies: tuple[int, int]
    """Body ids of the (left, right) wheels."""
    wheel_qposadr: np.ndarray
    """``qpos`` indices of the (left, right) wheel angles, shape (2,)."""
    wheel_dofadr: np.ndarray
    """``qvel`` indices of the (left, right) wheel velocities, shape (2,)."""
    actuators: np.ndarray
    """Actuator ids of the (left, right) motors, shape (2,)."""
    gear: np.ndarray
    """Gears of the (left, right) motors, shape (2,): torque = ctrl * gear, N m."""
    imu_site: int
    """Site id of the IMU."""
    home_key: int
    """Keyframe id of ``home``."""
    wheel_radius: float
    """Radius of the wheels' collision spheres, m."""
    track_width: float
    """Distance between the wheel centres, m."""


def element_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, kind: str) -> int:
    """Returns the id of the ``kind`` named ``name``; ModelError if the model has none."""
    index = mujoco.mj_name2id(model, obj, name)
    if index < 0:
        raise ModelError(f"model has no {kind} named '{name}'")
    return index


def bind_elements(model: mujoco.MjModel) -> Elements:
    """Returns the contract's elements of ``model``, checked in the README's order.

    Raises
    ------
    ModelError
        The first element missing or of the wrong kind, in one line naming it.
    """
    m = model
    chassis = element_id(m, _OBJ.mjOBJ_BODY, CHASSIS_BODY, "body")
    if m.body_parentid[chassis] != 0:
        raise ModelError(f"body '{CHASSIS_BODY}' must be a child of the world body")
    root = element_id(m, _OBJ.mjOBJ_JOINT, ROOT_JOINT, "joint")
    if m.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
        raise ModelError(f"joint '{ROOT_JOINT}' must be a free joint")
    if m.jnt_bodyid[root] != chassis:
        raise ModelError(f"joint '{ROOT_JOINT}' must be the joint of body '{CHASSIS_BODY}'")
    bodies = tuple(element_id(m, _OBJ.mjOBJ_BODY, n, "body") for n in WHEEL_BODIES)
    _check_wheel_bodies(m, chassis, bodies)
    wheels = [element_id(m, _OBJ.mjOBJ_JOINT, n, "joint") for n in WHEEL_JOINTS]
    _check_wheel_joints(m, wheels, bodies)
    actuators = np.array([element_id(m, _OBJ.mjOBJ_ACTUATOR, n, "actuator") for n in MOTORS])
    _check_motors(m, actuators, wheels)
    wheel_radius = _checked_wheel_radius(m, bodies)
    offsets = m.body_pos[list(bodies)]
    track_width = float(offsets[0, 1] - offsets[1, 1])
    if track_width <= 0:
        raise ModelError("the left wheel must sit at +y of the right wheel (track width > 0)")
    if not np.isclose(offsets[0, 1], -offsets[1, 1], atol=_PLACE_TOL):
        raise ModelError(
            f"bodies '{WHEEL_BODIES[0]}' and '{WHEEL_BODIES[1]}' must sit at +-y alike "
            f"(the chassis frame origin is the axle midpoint), got y = {offsets[0, 1]:g} "
            f"and {offsets[1, 1]:g} m"
        )
    imu = element_id(m, _OBJ.mjOBJ_SITE, IMU_SITE, "site")
    if m.site_bodyid[imu] != chassis:
        raise ModelError(f"site '{IMU_SITE}' must be on body '{CHASSIS_BODY}'")
    _check_sensors(m)
    key = element_id(m, _OBJ.mjOBJ_KEY, HOME_KEY, "keyframe")
    _check_home_key(m, key, int(m.jnt_qposadr[root]))
    return Elements(
        chassis=chassis,
        root_qposadr=int(m.jnt_qposadr[root]),
        root_dofadr=int(m.jnt_dofadr[root]),
        wheel_bodies=bodies,
        wheel_qposadr=np.array([m.jnt_qposadr[j] for j in wheels]),
        wheel_dofadr=np.array([m.jnt_dofadr[j] for j in wheels]),
        actuators=actuators,
        gear=m.actuator_gear[actuators, 0].copy(),
        imu_site=imu,
        home_key=key,
        wheel_radius=wheel_radius,
        track_width=track_width,
    )


def _check_wheel_bodies(m: mujoco.MjModel, chassis: int, bodies: tuple[int, int]) -> None:
    for body, name in zip(bodies, WHEEL_BODIES, strict=True):
        if m.body_parentid[body] != chassis:
            raise ModelError(f"body '{name}' must be a child of body '{CHASSIS_BODY}'")
        x, _, z = m.body_pos[body]
        if not (np.isclose(x, 0.0, atol=_PLACE_TOL) and np.isclose(z, 0.0, atol=_PLACE_TOL)):
            raise ModelError(
                f"body '{name}' must sit on the chassis y axis (pos 0 y 0: the chassis "
                f"frame origin is the axle midpoint), got x = {x:g} m, z = {z:g} m"
            )


def _check_wheel_joints(m: mujoco.MjModel, wheels: list[int], bodies: tuple[int, int]) -> None:
    for j, name, body, body_name in zip(wheels, WHEEL_JOINTS, bodies, WHEEL_BODIES, strict=True):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ModelError(f"joint '{name}' must be a hinge")
        if not np.allclose(m.jnt_axis[j], [0.0, 1.0, 0.0]):
            raise ModelError(f"joint '{name}' must turn about the chassis +y axis (0 1 0)")
        if m.jnt_bodyid[j] != body:
            raise ModelError(f"joint '{name}' must be the joint of body '{body_name}'")
        if not np.allclose(m.jnt_pos[j], 0.0, atol=_PLACE_TOL):
            raise ModelError(f"joint '{name}' must sit at its body's origin (pos 0 0 0)")


def _check_motors(m: mujoco.MjModel, actuators: np.ndarray, wheels: list[int]) -> None:
    for a, j, name, joint in zip(actuators, wheels, MOTORS, WHEEL_JOINTS, strict=True):
        if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a, 0] != j:
            raise ModelError(f"actuator '{name}' must drive joint '{joint}'")
        if (
            m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
            or m.actuator_gainprm[a, 0] != 1.0
            or m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE
            or m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE
        ):
            raise ModelError(
                f"actuator '{name}' must be a torque motor (<motor>: fixed gain 1, no bias, "
                "no dynamics; position, velocity and other servos are not)"
            )
        if m.actuator_gear[a, 0] == 0.0:
            raise ModelError(f"actuator '{name}' must have a non-zero gear")
        if not m.actuator_ctrllimited[a]:
            raise ModelError(f"actuator '{name}' must be ctrllimited (torque limit in N m)")
        lo, hi = m.actuator_ctrlrange[a]
        if not np.isclose(lo, -hi) or hi <= 0:
            raise ModelError(f"actuator '{name}' ctrlrange must be symmetric, got [{lo}, {hi}]")


def _checked_wheel_radius(m: mujoco.MjModel, bodies: tuple[int, int]) -> float:
    geoms = [element_id(m, _OBJ.mjOBJ_GEOM, n, "geom") for n in WHEEL_GEOMS]
    for g, name, body, body_name in zip(geoms, WHEEL_GEOMS, bodies, WHEEL_BODIES, strict=True):
        if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE:
            raise ModelError(f"geom '{name}' must be a sphere (a cylinder scrubs in turns)")
        if m.geom_bodyid[g] != body or not np.allclose(m.geom_pos[g], 0.0, atol=_PLACE_TOL):
            raise ModelError(f"geom '{name}' must be centred on body '{body_name}'")
    radii = m.geom_size[geoms, 0]
    if not np.isclose(radii[0], radii[1]):
        raise ModelError(f"wheel radii differ: {radii[0]} m and {radii[1]} m")
    return float(radii[0])


def _check_sensors(m: mujoco.MjModel) -> None:
    for name, (kind, obj, target) in zip(SENSORS, _SENSOR_KINDS, strict=True):
        i = element_id(m, _OBJ.mjOBJ_SENSOR, name, "sensor")
        if m.sensor_type[i] != kind or m.sensor_objid[i] != mujoco.mj_name2id(m, obj, target):
            raise ModelError(
                f"sensor '{name}' must be a {kind.name[len('mjSENS_') :].lower()} of "
                f"{'site' if obj == _OBJ.mjOBJ_SITE else 'joint'} '{target}'"
            )


def _check_home_key(m: mujoco.MjModel, key: int, root_qposadr: int) -> None:
    """Checks that keyframe ``home`` stands upright and at rest at the origin, heading +x.

    Its height is free: twr's own model edits (``[mismatch] wheel_radius_scale``) change
    the wheel radius under it; so are the wheel angles.
    """
    qpos, qvel, a = m.key_qpos[key], m.key_qvel[key], root_qposadr
    x, y = qpos[a : a + 2].tolist()
    off = [f"{n} = {v:g} m" for n, v in (("x", x), ("y", y)) if not abs(v) <= _KEY_TOL]
    angles = zip(("roll", "pitch", "heading"), euler_of_quat(qpos[a + 3 : a + 7]), strict=True)
    off += [f"{n} {math.degrees(v):.3g} deg" for n, v in angles if not abs(v) <= _KEY_TOL]
    off += [f"qvel[{i}] = {v:g}" for i, v in enumerate(qvel.tolist()) if not abs(v) <= _KEY_TOL]
    if off:
        raise ModelError(
            f"keyframe '{HOME_KEY}' must stand upright and at rest at the origin, heading +x; "
            f"it has {', '.join(off)}"
        )

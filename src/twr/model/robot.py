"""MuJoCo wrapper of the balancing robot TWR-A.

This is the only module that indexes ``qpos`` / ``qvel``. Everything is read from
the model by name (see the private ``_..._NAME`` constants), so an edited model
(other masses, wheel size, torque limits) changes the derived quantities and the
linearization, and a model that lacks a named element fails at construction with
:class:`~twr.core.errors.ModelError`.

Conventions (SI units, radians): x forward, y left, z up. Heading is measured
counter-clockwise from the inertial +x axis; pitch is positive when the chassis
leans forward (a positive rotation about the axle, which is the chassis +y axis);
a positive wheel velocity rolls that wheel forward relative to the chassis.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from pathlib import Path

import mujoco
import numpy as np

from twr.core.errors import ModelError
from twr.core.jit import njit
from twr.core.kinematics import wrap_angle
from twr.model.files import model_path

DEFAULT_SCENE = model_path("scene.xml")
"""The scene the package ships: robot, floor, light and the ``track`` camera."""

STAGE = model_path("stage.xml")
"""twr's stage without a robot: floor, light, sky and offscreen buffer (:func:`scene_spec`)."""

_STAGE_PREFIX = "stage_"  # names of the stage's elements in a scene built by scene_spec

_default_timer: int | None = None  # the bindings' mjcb_time, kept to restore it
_timer_setting_read = False


def mujoco_timers(enabled: bool) -> None:
    """Turns MuJoCo's per-stage profiling timers (``MjData.timer``) on or off, process-wide.

    MuJoCo's C library times nothing by default; its Python bindings install a clock
    callback (``mjcb_time``) at import, so that ``data.timer`` fills. On this small
    model the clock calls cost a noticeable share of every physics step, and twr reads
    no timer. The physics is the same either way (``tests/test_robot.py``);
    off, ``data.timer`` stays 0. ``enabled=True`` puts the bindings' callback back.

    The first :class:`Robot` of a process turns them off if the environment has
    ``TWR_MUJOCO_TIMERS=0`` (and leaves them on if the library cannot be reached),
    which twr's programs set for themselves and their child processes
    (:func:`twr.cli.program_environment`; ``TWR_MUJOCO_TIMERS=1 twr ...`` keeps
    them); as a library twr leaves them alone unless asked.

    Raises
    ------
    OSError
        The ``libmujoco`` shared library of the bindings was not found.
    """
    global _default_timer
    callback = ctypes.c_void_p.in_dll(ctypes.CDLL(mujoco_library_path()), "mjcb_time")
    if _default_timer is None:
        _default_timer = callback.value or 0
    callback.value = (_default_timer or None) if enabled else None


def mujoco_library_path() -> str:
    """Returns the path of the ``libmujoco`` that the ``mujoco`` wheel loads."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    if not found:
        raise OSError(f"no libmujoco.so in {here}")
    return found[0]


def _read_timer_setting() -> None:
    """Applies ``TWR_MUJOCO_TIMERS=0`` from the environment, once per process."""
    global _timer_setting_read
    if not _timer_setting_read:
        _timer_setting_read = True
        if os.environ.get("TWR_MUJOCO_TIMERS", "").strip() == "0":
            try:
                mujoco_timers(False)
            except (OSError, ValueError):  # no libmujoco.so to reach: timers stay on, no harm
                pass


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
force; a state of wheel rolling speeds would carry that fast slip transient into
the 4-state model, whose lift assumes no slip. Measured on ``models/scene.xml``
at 500 Hz with the default weights, the two slow closed-loop poles (-2.4 and
-9.4 rad/s) of the full 16-state tangent model under the reduced gain agree with
the reduced model's to 0.7 % with chassis velocities, but only to 25 % and 1 %
with wheel rolling speeds (:meth:`Robot.wheel_state`).
``tests/test_robot.py`` keeps that check.
"""

_ROOT_JOINT = "root"
_WHEEL_JOINTS = ("left_wheel", "right_wheel")
_MOTORS = ("left_motor", "right_motor")
_CHASSIS_BODY = "chassis"
_WHEEL_BODIES = ("left_wheel_body", "right_wheel_body")
_WHEEL_GEOMS = ("left_wheel_collision", "right_wheel_collision")
_IMU_SITE = "imu"
_SENS, _SITE, _JOINT = mujoco.mjtSensor, mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_JOINT
_SENSORS = (  # name, type, what it measures (the estimator's inputs, twr.control.estimator)
    ("imu_gyro", _SENS.mjSENS_GYRO, _SITE, _IMU_SITE),
    ("imu_accel", _SENS.mjSENS_ACCELEROMETER, _SITE, _IMU_SITE),
    ("left_wheel_pos", _SENS.mjSENS_JOINTPOS, _JOINT, _WHEEL_JOINTS[0]),
    ("right_wheel_pos", _SENS.mjSENS_JOINTPOS, _JOINT, _WHEEL_JOINTS[1]),
)
_HOME_KEY = "home"
_FD_EPS = 1e-6  # finite-difference step of mjd_transitionFD (tangent units)


def warning_counts(data: mujoco.MjData) -> dict[str, int]:
    """Returns the non-zero MuJoCo warning counters of ``data`` by name."""
    counts = data.warning.number.tolist()
    return {mujoco.mjtWarning(i).name: n for i, n in enumerate(counts) if n > 0}


def _load_spec(path: Path) -> mujoco.MjSpec:
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # mujoco reports XML errors this way
        raise ModelError(f"{path}: cannot load: {_first_line(exc)}") from None


def _first_line(exc: Exception) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "?"


def scene_spec(robot_file: str | Path | None = None) -> mujoco.MjSpec:
    """Returns the MJCF spec of a scene: a robot file on twr's stage (:data:`STAGE`).

    ``robot_file`` is an MJCF of the robot alone (models/README.md, "Model contract"):
    its options, defaults, assets (relative to its own folder), keyframes and names are
    kept; the stage's floor, light and textures are attached to its world body (their
    names prefixed ``stage_``) and the stage's visual settings replace the robot's.
    None gives the shipped scene, :data:`DEFAULT_SCENE` (``twr.xml`` on the same stage).

    Raises
    ------
    ModelError
        Missing or unreadable file, or a robot file that brings its own floor.
    """
    if robot_file is None:
        return _load_spec(DEFAULT_SCENE)
    path = Path(robot_file)
    spec = _load_spec(path)
    for geom in spec.worldbody.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            name = f"'{geom.name}'" if geom.name else "without a name"
            raise ModelError(
                f"{path}: the robot file has its own floor (plane geom {name}); twr adds the floor"
            )
    stage = _load_spec(STAGE)
    spec.attach(stage, prefix=_STAGE_PREFIX, frame=spec.worldbody.add_frame())
    for group in ("global_", "headlight", "rgba"):
        src, dst = getattr(stage.visual, group), getattr(spec.visual, group)
        for attr in dir(src):
            if not attr.startswith("_"):
                setattr(dst, attr, getattr(src, attr))
    return spec


def compile_spec(spec: mujoco.MjSpec, what: str = "model") -> mujoco.MjModel:
    """Returns the compiled ``spec``; a compile error is a one-line :class:`ModelError`
    that starts with ``what`` (the file)."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"{what}: cannot compile: {_first_line(exc)}") from None


def load_scene(robot_file: str | Path | None = None) -> mujoco.MjModel:
    """Returns the compiled :func:`scene_spec` of ``robot_file`` (None: :data:`DEFAULT_SCENE`)."""
    return compile_spec(scene_spec(robot_file), str(robot_file or DEFAULT_SCENE))


def load_robot(robot_file: str | Path | None = None) -> Robot:
    """Returns the :class:`Robot` of a robot file on twr's stage (None: the shipped TWR-A).

    Raises
    ------
    ModelError
        The file breaks the model contract; the message starts with its path.
    """
    if robot_file is None:
        return Robot()
    model = load_scene(robot_file)
    try:
        return Robot(model)
    except ModelError as exc:
        raise ModelError(f"{robot_file}: {exc}") from None


def _quat_from_heading_pitch(heading: float, pitch: float) -> np.ndarray:
    """Returns the chassis quaternion Rz(heading) Ry(pitch), MuJoCo (w, x, y, z) order."""
    qz = np.array([np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)])
    qy = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qz, qy)
    return out


class Robot:
    """The balancing robot in a MuJoCo scene, read by name.

    Parameters
    ----------
    model : str, Path or mujoco.MjModel
        Path to an MJCF scene (default: the package's ``models/scene.xml``) or an
        already compiled model (tests edit a model through :class:`mujoco.MjSpec`).

    Raises
    ------
    ModelError
        Missing file, invalid MJCF, or a named joint/actuator/body/geom/site missing
        or of the wrong kind.
    """

    def __init__(self, model: str | Path | mujoco.MjModel = DEFAULT_SCENE):
        _read_timer_setting()
        if isinstance(model, mujoco.MjModel):
            self._model = model
        else:
            path = Path(model)
            if not path.is_file():
                raise ModelError(f"model file not found: {path}")
            try:
                self._model = mujoco.MjModel.from_xml_path(str(path))
            except ValueError as exc:  # mujoco reports XML and compile errors this way
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else "?"
                raise ModelError(f"cannot load model {path}: {first}") from None
        # A diverged state must stay visible (and be reported as a fall), not be silently
        # replaced by the initial one, which MuJoCo's auto-reset would do.
        self._model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self._data = mujoco.MjData(self._model)
        self._bind_names()
        self._bind_views()
        self._ground_sink = self._find_ground_sink()
        # MuJoCo puts the contact point midway through the penetration, so a wheel
        # rolls without slip at this radius, not at the sphere radius.
        self._rolling_radius = self._wheel_radius - 0.5 * self._ground_sink
        self.reset()

    @classmethod
    def from_xml_string(cls, xml: str) -> Robot:
        """Returns a robot compiled from an MJCF string (no ``include`` of relative files)."""
        try:
            model = mujoco.MjModel.from_xml_string(xml)
        except ValueError as exc:
            raise ModelError(f"cannot compile model: {str(exc).strip().splitlines()[0]}") from None
        return cls(model)

    # -- name binding -------------------------------------------------------------------

    def _id(self, obj: mujoco.mjtObj, name: str, kind: str) -> int:
        index = mujoco.mj_name2id(self._model, obj, name)
        if index < 0:
            raise ModelError(f"model has no {kind} named '{name}'")
        return index

    def _bind_names(self) -> None:
        """Binds the named elements of the model contract (models/README.md) and checks
        their kinds; the first element missing or of the wrong kind raises ModelError."""
        m = self._model
        self._chassis = self._id(mujoco.mjtObj.mjOBJ_BODY, _CHASSIS_BODY, "body")
        if m.body_parentid[self._chassis] != 0:
            raise ModelError(f"body '{_CHASSIS_BODY}' must be a child of the world body")
        root = self._id(mujoco.mjtObj.mjOBJ_JOINT, _ROOT_JOINT, "joint")
        if m.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(f"joint '{_ROOT_JOINT}' must be a free joint")
        if m.jnt_bodyid[root] != self._chassis:
            raise ModelError(f"joint '{_ROOT_JOINT}' must be the joint of body '{_CHASSIS_BODY}'")
        self._root_qadr = int(m.jnt_qposadr[root])
        self._root_dadr = int(m.jnt_dofadr[root])
        self._wheel_bodies = [self._id(mujoco.mjtObj.mjOBJ_BODY, n, "body") for n in _WHEEL_BODIES]
        for body, name in zip(self._wheel_bodies, _WHEEL_BODIES, strict=True):
            if m.body_parentid[body] != self._chassis:
                raise ModelError(f"body '{name}' must be a child of body '{_CHASSIS_BODY}'")
            x, _, z = m.body_pos[body]
            if not (np.isclose(x, 0.0, atol=1e-9) and np.isclose(z, 0.0, atol=1e-9)):
                raise ModelError(
                    f"body '{name}' must sit on the chassis y axis (pos 0 y 0: the chassis "
                    f"frame origin is the axle midpoint), got x = {x:g} m, z = {z:g} m"
                )
        wheels = [self._id(mujoco.mjtObj.mjOBJ_JOINT, n, "joint") for n in _WHEEL_JOINTS]
        for j, name, body in zip(wheels, _WHEEL_JOINTS, _WHEEL_BODIES, strict=True):
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ModelError(f"joint '{name}' must be a hinge")
            if not np.allclose(m.jnt_axis[j], [0.0, 1.0, 0.0]):
                raise ModelError(f"joint '{name}' must turn about the chassis +y axis (0 1 0)")
            if m.jnt_bodyid[j] != self._id(mujoco.mjtObj.mjOBJ_BODY, body, "body"):
                raise ModelError(f"joint '{name}' must be the joint of body '{body}'")
            if not np.allclose(m.jnt_pos[j], 0.0, atol=1e-9):
                raise ModelError(f"joint '{name}' must sit at its body's origin (pos 0 0 0)")
        self._wheel_qadr = np.array([m.jnt_qposadr[j] for j in wheels])
        self._wheel_dadr = np.array([m.jnt_dofadr[j] for j in wheels])
        self._actuators = np.array(
            [self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, n, "actuator") for n in _MOTORS]
        )
        for a, j, name, joint in zip(self._actuators, wheels, _MOTORS, _WHEEL_JOINTS, strict=True):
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
        self._gear = m.actuator_gear[self._actuators, 0].copy()
        geoms = [self._id(mujoco.mjtObj.mjOBJ_GEOM, n, "geom") for n in _WHEEL_GEOMS]
        for g, name, body in zip(geoms, _WHEEL_GEOMS, self._wheel_bodies, strict=True):
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_SPHERE:
                raise ModelError(f"geom '{name}' must be a sphere (a cylinder scrubs in turns)")
            if m.geom_bodyid[g] != body or not np.allclose(m.geom_pos[g], 0.0, atol=1e-9):
                raise ModelError(
                    f"geom '{name}' must be centred on body '{_WHEEL_BODIES[geoms.index(g)]}'"
                )
        radii = m.geom_size[geoms, 0]
        if not np.isclose(radii[0], radii[1]):
            raise ModelError(f"wheel radii differ: {radii[0]} m and {radii[1]} m")
        self._wheel_radius = float(radii[0])
        offsets = m.body_pos[self._wheel_bodies]
        self._track_width = float(offsets[0, 1] - offsets[1, 1])
        if self._track_width <= 0:
            raise ModelError("the left wheel must sit at +y of the right wheel (track width > 0)")
        if not np.isclose(offsets[0, 1], -offsets[1, 1], atol=1e-9):
            raise ModelError(
                f"bodies '{_WHEEL_BODIES[0]}' and '{_WHEEL_BODIES[1]}' must sit at +-y alike "
                f"(the chassis frame origin is the axle midpoint), got y = {offsets[0, 1]:g} "
                f"and {offsets[1, 1]:g} m"
            )
        self._imu = self._id(mujoco.mjtObj.mjOBJ_SITE, _IMU_SITE, "site")
        if m.site_bodyid[self._imu] != self._chassis:
            raise ModelError(f"site '{_IMU_SITE}' must be on body '{_CHASSIS_BODY}'")
        for name, kind, obj, target in _SENSORS:
            i = self._id(mujoco.mjtObj.mjOBJ_SENSOR, name, "sensor")
            target_id = mujoco.mj_name2id(m, obj, target)
            if m.sensor_type[i] != kind or m.sensor_objid[i] != target_id:
                raise ModelError(
                    f"sensor '{name}' must be a {kind.name[len('mjSENS_') :].lower()} of "
                    f"{'site' if obj == mujoco.mjtObj.mjOBJ_SITE else 'joint'} '{target}'"
                )
        self._id(mujoco.mjtObj.mjOBJ_KEY, _HOME_KEY, "keyframe")

    def _bind_views(self) -> None:
        # The loop reads the state and writes the torques thousands of times per
        # simulated second: views into MjData, which never reallocates its buffers.
        d = self._data
        a, b = self._root_qadr, self._root_dadr
        self._root_qpos = d.qpos[a : a + 7]  # x, y, z, quaternion (w, x, y, z)
        self._root_qvel = d.qvel[b : b + 6]  # world linear velocity, chassis-frame rates
        self._chassis_xmat = d.xmat[self._chassis]  # row-major 3x3, flat
        self._ctrl = d.ctrl
        self._ctrl_index = tuple(int(i) for i in self._actuators)
        self._gear_floats = tuple(float(g) for g in self._gear)
        self._warning_counts = d.warning.number  # one int per mjtWarning

    def _find_ground_sink(self) -> float:
        """Returns how far the axle sits below the wheel radius at rest (soft contact), m.

        Bisects the chassis height, upright and at rest, until the vertical
        acceleration vanishes: that is the static equilibrium the linearization and
        :meth:`reset` use, so a reset robot does not bounce.
        """
        m, d = self._model, self._data
        lo, hi = -0.02, 0.0  # sink range, m: 2 cm is far beyond any sane soft contact
        z_dof = self._root_dadr + 2
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            self._set_pose(0.0, 0.0, 0.0, 0.0, sink=-mid)
            d.qvel[:] = 0.0
            mujoco.mj_forward(m, d)
            if d.qacc[z_dof] > 0.0:  # pushed up: too deep
                lo = mid
            else:
                hi = mid
        return -0.5 * (lo + hi)

    # -- properties -----------------------------------------------------------------------

    @property
    def model(self) -> mujoco.MjModel:
        """Returns the MuJoCo model."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """Returns the MuJoCo data."""
        return self._data

    @property
    def gravity(self) -> float:
        """Returns the magnitude of the model's gravity, m/s^2."""
        return float(np.linalg.norm(self._model.opt.gravity))

    @property
    def timestep(self) -> float:
        """Returns the physics timestep, s."""
        return float(self._model.opt.timestep)

    @property
    def time(self) -> float:
        """Returns the simulated time, s."""
        return float(self._data.time)

    @property
    def wheel_radius(self) -> float:
        """Returns the wheel (collision sphere) radius, m."""
        return self._wheel_radius

    @property
    def track_width(self) -> float:
        """Returns the distance between the wheel contact points, m."""
        return self._track_width

    @property
    def torque_limit(self) -> float:
        """Returns the per-wheel torque limit, N m (actuator ctrlrange times gear)."""
        limits = self._model.actuator_ctrlrange[self._actuators, 1] * np.abs(self._gear)
        return float(np.min(limits))

    @property
    def imu_height(self) -> float:
        """Returns the height of the ``imu`` site above the axle (chassis frame), m."""
        return float(self._model.site_pos[self._imu, 2])

    def set_torque_limit(self, limit: float) -> None:
        """Sets the per-wheel torque limit, N m, in the actuators' ctrlrange and forcerange."""
        if not (np.isfinite(limit) and limit > 0):
            raise ValueError(f"torque limit must be a finite number > 0 N m, got {limit}")
        a = self._actuators
        self._model.actuator_ctrlrange[a] = np.outer(1.0 / np.abs(self._gear), [-limit, limit])
        self._model.actuator_forcerange[a] = [-limit, limit]

    @property
    def rolling_radius(self) -> float:
        """Returns the effective rolling radius, m: sphere radius minus half the sink."""
        return self._rolling_radius

    @property
    def ground_sink(self) -> float:
        """Returns the static soft-contact penetration of the wheels, m."""
        return self._ground_sink

    @property
    def root_qposadr(self) -> int:
        """Returns the index of the free joint's first position in ``data.qpos``."""
        return self._root_qadr

    @property
    def root_dofadr(self) -> int:
        """Returns the index of the free joint's first velocity in ``data.qvel``."""
        return self._root_dadr

    @property
    def motor_controls(self) -> tuple[tuple[int, float], tuple[int, float]]:
        """Returns ((ctrl index, gear), ...) of the (left, right) motors: ctrl = torque / gear."""
        (i_left, i_right), (g_left, g_right) = self._ctrl_index, self._gear_floats
        return (i_left, g_left), (i_right, g_right)

    @property
    def chassis_body(self) -> int:
        """Returns the chassis body id."""
        return self._chassis

    # -- state ------------------------------------------------------------------------------

    def _set_pose(self, x: float, y: float, heading: float, pitch: float, *, sink: float) -> None:
        q = self._data.qpos
        a = self._root_qadr
        q[a : a + 3] = (x, y, self._wheel_radius - sink)  # spheres: axle height is pitch-free
        q[a + 3 : a + 7] = _quat_from_heading_pitch(heading, pitch)
        q[self._wheel_qadr] = 0.0

    def reset(
        self,
        x: float = 0.0,
        y: float = 0.0,
        heading: float = 0.0,
        speed: float = 0.0,
        pitch: float = 0.0,
    ) -> None:
        """Places the robot on the floor and computes the derived quantities.

        Parameters
        ----------
        x, y : float
            Axle midpoint in the plane, m.
        heading : float
            Heading, rad, counter-clockwise from +x.
        speed : float
            Forward speed along the heading, m/s; the wheels spin at ``speed / r``
            (``r`` the :attr:`rolling_radius`) so they roll without slip.
        pitch : float
            Initial pitch, rad (positive leaning forward); the wheels stay on the floor.
        """
        values = np.array([x, y, heading, speed, pitch], dtype=float)
        if not np.all(np.isfinite(values)):
            raise ValueError(f"reset values must be finite, got {values.tolist()}")
        m, d = self._model, self._data
        mujoco.mj_resetData(m, d)
        self._set_pose(x, y, heading, pitch, sink=self._ground_sink)
        b = self._root_dadr
        d.qvel[b : b + 3] = (speed * np.cos(heading), speed * np.sin(heading), 0.0)
        d.qvel[self._wheel_dadr] = speed / self._rolling_radius
        mujoco.mj_forward(m, d)

    def com_height(self) -> float:
        """Returns the height of the robot's centre of mass above the floor, upright at rest, m.

        Computed on a scratch MjData, so the simulation state is untouched.
        """
        scratch = mujoco.MjData(self._model)
        scratch.qpos[:] = self._model.qpos0
        a = self._root_qadr
        scratch.qpos[a : a + 3] = (0.0, 0.0, self._wheel_radius - self._ground_sink)
        scratch.qpos[a + 3 : a + 7] = _quat_from_heading_pitch(0.0, 0.0)
        mujoco.mj_kinematics(self._model, scratch)
        mujoco.mj_comPos(self._model, scratch)
        return float(scratch.subtree_com[self._chassis][2])

    def reset_to_keyframe(self, name: str = _HOME_KEY) -> None:
        """Resets to a named keyframe of the model (``home``: standing at the origin)."""
        key = self._id(mujoco.mjtObj.mjOBJ_KEY, name, "keyframe")
        mujoco.mj_resetDataKeyframe(self._model, self._data, key)
        mujoco.mj_forward(self._model, self._data)

    def _euler(self) -> tuple[float, float, float]:
        """Returns (roll, pitch, heading) of the chassis, ZYX Euler angles, rad."""
        return chassis_euler(self._chassis_xmat)

    def _body_rate(self) -> np.ndarray:
        """Returns the chassis angular velocity in the chassis frame, rad/s."""
        return self._root_qvel[3:6].copy()

    def _wheel_spin(self) -> np.ndarray:
        """Returns the absolute spin of (left, right) wheel about the axle, rad/s."""
        return self._body_rate()[1] + self._data.qvel[self._wheel_dadr]

    def posture(self) -> np.ndarray:
        """Returns (x m, y m, heading rad) of the axle midpoint, heading in (-pi, pi]."""
        x, y = self._root_qpos[:2].tolist()
        return np.array([x, y, wrap_angle(self._euler()[2])])

    def pitch(self) -> float:
        """Returns the chassis pitch, rad, positive leaning forward."""
        return self._euler()[1]

    def pitch_rate(self) -> float:
        """Returns the pitch Euler rate, rad/s."""
        return self.balance_floats()[1]

    def heading_rate(self) -> float:
        """Returns the time derivative of the heading (from the chassis motion), rad/s."""
        return self.balance_floats()[3]

    def chassis_velocity(self) -> float:
        """Returns the axle-midpoint velocity along the heading, m/s."""
        return self.balance_floats()[2]

    def balance_floats(self) -> tuple[float, float, float, float]:
        """Returns :data:`BALANCE_STATE` as floats (:func:`balance_state_of`)."""
        return balance_state_of(self._chassis_xmat, self._root_qvel)

    @property
    def state_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the views :func:`balance_state_of` reads: chassis xmat (9,), root qvel (6,)."""
        return self._chassis_xmat, self._root_qvel

    def balance_state(self) -> np.ndarray:
        """Returns the reduced state of the inner loop, order :data:`BALANCE_STATE`."""
        return np.array(self.balance_floats())

    def wheel_state(self) -> np.ndarray:
        """Returns (forward m/s, yaw rad/s) rolling speeds from the wheel spins (encoders)."""
        spin = self._wheel_spin()
        r = self._rolling_radius
        forward = r * 0.5 * (spin[0] + spin[1])
        yaw = r * (spin[1] - spin[0]) / self._track_width
        return np.array([forward, yaw])

    def torques(self) -> np.ndarray:
        """Returns the (left, right) wheel torques currently applied, N m."""
        return self._data.actuator_force[self._actuators].copy()

    # -- actuation and stepping ----------------------------------------------------------

    def set_torques(self, left: float, right: float) -> None:
        """Sets the wheel torques, N m; MuJoCo clamps them to the actuator ctrlrange."""
        i_left, i_right = self._ctrl_index
        g_left, g_right = self._gear_floats
        self._ctrl[i_left] = left / g_left
        self._ctrl[i_right] = right / g_right

    def apply(self, torques: np.ndarray) -> None:
        """Sets the (left, right) wheel torques from an array of shape (2,), N m."""
        if type(torques) is np.ndarray and torques.shape == (2,):
            left, right = torques.tolist()  # the inner loop's case: no temporary arrays
        else:
            left, right = np.asarray(torques, dtype=float).reshape(2).tolist()
        self.set_torques(left, right)

    def step(self, n: int = 1) -> None:
        """Advances the physics by ``n`` timesteps, holding the torques."""
        mujoco.mj_step(self._model, self._data, int(n))

    def has_warning(self) -> bool:
        """Returns True if any MuJoCo warning counter is non-zero."""
        # One vectorized read of the counters: iterating data.warning builds a
        # Python wrapper per warning.
        return any(self._warning_counts.tolist())

    def warnings(self) -> dict[str, int]:
        """Returns the non-zero MuJoCo warning counters by name."""
        return warning_counts(self._data)

    # -- linearization ----------------------------------------------------------------

    def steps_per(self, dt: float) -> int:
        """Returns dt / timestep, checking that dt is a positive multiple of the timestep."""
        n = round(dt / self.timestep)
        if not np.isfinite(dt) or n < 1 or not np.isclose(n * self.timestep, dt, rtol=1e-9):
            raise ValueError(f"dt = {dt} s must be a positive multiple of {self.timestep} s")
        return int(n)

    def tangent_model(
        self, dt: float, speed: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns the full tangent-space model over a torque hold and the reduction maps.

        With :math:`x_{k+1} = A x_k + B u_k` the one-physics-step transition from
        ``mjd_transitionFD`` (tangent space, ``2 nv`` states; ``u`` in N m), a
        zero-order hold of ``n = dt / timestep`` steps gives

        .. math::

            A_n = A^n, \\qquad B_n = \\sum_{k=0}^{n-1} A^k B .

        ``P`` (4 x 2nv) maps a tangent state to :data:`BALANCE_STATE`; ``L``
        (2nv x 4) lifts a reduced state to a rolling-without-slip tangent state
        (chassis velocity equal to the rolling speed), with ``P L = I``.
        Linearized upright at the soft-contact equilibrium, heading 0, driving
        at ``speed`` m/s; the robot's state is restored afterwards.
        """
        n = self.steps_per(dt)
        m, d = self._model, self._data
        saved = (d.time, d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy())
        self.reset(speed=speed)
        d.ctrl[:] = 0.0
        nx = 2 * m.nv + m.na
        a1 = np.zeros((nx, nx))
        b1 = np.zeros((nx, m.nu))
        mujoco.mjd_transitionFD(m, d, _FD_EPS, True, a1, b1, None, None)
        d.time, d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = saved
        mujoco.mj_forward(m, d)
        b1 = b1[:, self._actuators] / self._gear  # per N m of wheel torque
        an = np.eye(nx)
        bn = np.zeros_like(b1)
        for _ in range(n):
            bn = bn + an @ b1
            an = a1 @ an
        p, lift = self._reduction_maps(nx)
        return an, bn, p, lift

    def _reduction_maps(self, nx: int) -> tuple[np.ndarray, np.ndarray]:
        """Returns (P, L) between the tangent state and :data:`BALANCE_STATE` at heading 0."""
        nv = self._model.nv
        r, b = self._rolling_radius, self._track_width
        rot = self._root_dadr + 3  # tangent rotation of the free joint, chassis frame
        wy = nv + self._root_dadr + 4  # chassis pitch rate (chassis frame)
        wz = nv + self._root_dadr + 5
        vx = nv + self._root_dadr  # axle velocity along +x (world)
        left, right = nv + self._wheel_dadr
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

    def linearize(self, dt: float, speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Returns the discrete reduced model (A, B) over a torque hold of ``dt`` s.

        .. math:: s_{k+1} = A s_k + B \\tau_k, \\qquad A = P A_n L, \\quad B = P B_n,

        with ``s`` in :data:`BALANCE_STATE` order, ``tau`` = (left, right) wheel
        torques in N m, and ``A_n, B_n, P, L`` from :meth:`tangent_model`. The
        reduced state leaves out the cyclic coordinates (x, y, heading, wheel
        angles: their unit-circle modes make the discrete Riccati equation
        unsolvable) and the fast, stable modes (tyre slip, vertical bounce, roll),
        which the lift ``L`` sets to their rolling-without-slip values.
        """
        an, bn, p, lift = self.tangent_model(dt, speed)
        return p @ an @ lift, p @ bn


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

"""MuJoCo wrapper of the balancing robot TWR-A: its state and its actuation.

The model layer is the only one that indexes ``qpos`` / ``qvel``. Everything is read
from the model by name (:mod:`twr.model.elements`, names in :mod:`twr.model.contract`),
so an edited model (other masses, wheel size, torque limits) changes the derived
quantities and the linearization, and a model that lacks a named element fails at
construction with :class:`~twr.core.errors.ModelError`.

Conventions (SI units, radians; :mod:`twr.model.state`): x forward, y left, z up.
Heading is measured counter-clockwise from the inertial +x axis; pitch is positive when
the chassis leans forward (a positive rotation about the axle, the chassis +y axis); a
positive wheel velocity rolls that wheel forward relative to the chassis.

The scene functions (:mod:`twr.model.scene`), the state conventions
(:mod:`twr.model.state`) and the timer switch (:mod:`twr.model.timers`) are importable
from here too.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from twr.core.errors import ModelError
from twr.core.kinematics import wrap_angle
from twr.core.timing import steps_in
from twr.model import contact, linearize, messages, timers
from twr.model.contract import HOME_KEY
from twr.model.elements import Elements, bind_elements, element_id
from twr.model.scene import (
    DEFAULT_SCENE,
    compile_spec,
    compile_xml,
    load_model,
    load_scene,
    scene_spec,
)
from twr.model.state import BALANCE_STATE, balance_state_of, chassis_euler
from twr.model.timers import mujoco_timers

__all__ = [
    "BALANCE_STATE",
    "DEFAULT_SCENE",
    "Robot",
    "balance_state_of",
    "chassis_euler",
    "compile_spec",
    "load_robot",
    "load_scene",
    "mujoco_timers",
    "scene_spec",
]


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


class Robot:
    """The balancing robot in a MuJoCo scene, read by name.

    Parameters
    ----------
    model : str, Path or mujoco.MjModel
        Path to an MJCF scene (default: the package's ``models/scene.xml``) or an
        already compiled model (tests edit a model through :class:`mujoco.MjSpec`).

    The first Robot of a process applies ``TWR_MUJOCO_TIMERS``
    (:func:`twr.model.timers.mujoco_timers`) and installs twr's MuJoCo message handlers
    (:func:`twr.model.messages.install_handlers`).

    Raises
    ------
    ModelError
        Missing file, invalid MJCF, or a named element of the model contract missing,
        of the wrong kind or in the wrong place (models/README.md).
    """

    def __init__(self, model: str | Path | mujoco.MjModel = DEFAULT_SCENE):
        timers.apply_timer_setting()
        messages.install_handlers()
        self._model = model if isinstance(model, mujoco.MjModel) else load_model(model)
        # A diverged state must stay visible (and be reported as a fall), not be silently
        # replaced by the initial one, which MuJoCo's auto-reset would do.
        self._model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET
        self._data = mujoco.MjData(self._model)
        self._elements = bind_elements(self._model)
        self._bind_views()
        self._ground_sink = contact.ground_sink(self._model, self._data, self._elements)
        self._rolling_radius = contact.rolling_radius(self.wheel_radius, self._ground_sink)
        self.reset()

    @classmethod
    def from_xml_string(cls, xml: str) -> Robot:
        """Returns a robot compiled from an MJCF string (no ``include`` of relative files)."""
        return cls(compile_xml(xml))

    def _bind_views(self) -> None:
        # The loop reads the state and writes the torques thousands of times per
        # simulated second: views into MjData, which never reallocates its buffers.
        d, e = self._data, self._elements
        a, b = e.root_qposadr, e.root_dofadr
        self._root_qpos = d.qpos[a : a + 7]  # x, y, z, quaternion (w, x, y, z)
        self._root_qvel = d.qvel[b : b + 6]  # world linear velocity, chassis-frame rates
        self._chassis_xmat = d.xmat[e.chassis]  # row-major 3x3, flat
        self._ctrl = d.ctrl
        self._ctrl_index = tuple(int(i) for i in e.actuators)
        self._gear_floats = tuple(float(g) for g in e.gear)
        self._warning_counts = d.warning.number  # one int per mjtWarning

    # -- the model --------------------------------------------------------------------------

    @property
    def model(self) -> mujoco.MjModel:
        """Returns the MuJoCo model."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """Returns the MuJoCo data."""
        return self._data

    @property
    def elements(self) -> Elements:
        """Returns the model contract's elements of the model (ids, addresses, geometry)."""
        return self._elements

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
        return self._elements.wheel_radius

    @property
    def track_width(self) -> float:
        """Returns the distance between the wheel contact points, m."""
        return self._elements.track_width

    @property
    def torque_limit(self) -> float:
        """Returns the per-wheel torque limit, N m (actuator ctrlrange times gear)."""
        e = self._elements
        limits = self._model.actuator_ctrlrange[e.actuators, 1] * np.abs(e.gear)
        return float(np.min(limits))

    @property
    def imu_height(self) -> float:
        """Returns the height of the ``imu`` site above the axle (chassis frame), m."""
        return float(self._model.site_pos[self._elements.imu_site, 2])

    def set_torque_limit(self, limit: float) -> None:
        """Sets the per-wheel torque limit, N m, in the actuators' ctrlrange and forcerange."""
        if not (np.isfinite(limit) and limit > 0):
            raise ValueError(f"torque limit must be a finite number > 0 N m, got {limit}")
        e = self._elements
        self._model.actuator_ctrlrange[e.actuators] = np.outer(
            1.0 / np.abs(e.gear), [-limit, limit]
        )
        self._model.actuator_forcerange[e.actuators] = [-limit, limit]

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
        return self._elements.root_qposadr

    @property
    def root_dofadr(self) -> int:
        """Returns the index of the free joint's first velocity in ``data.qvel``."""
        return self._elements.root_dofadr

    @property
    def motor_controls(self) -> tuple[tuple[int, float], tuple[int, float]]:
        """Returns ((ctrl index, gear), ...) of the (left, right) motors: ctrl = torque / gear."""
        (i_left, i_right), (g_left, g_right) = self._ctrl_index, self._gear_floats
        return (i_left, g_left), (i_right, g_right)

    @property
    def chassis_body(self) -> int:
        """Returns the chassis body id."""
        return self._elements.chassis

    def com_height(self) -> float:
        """Returns the height of the robot's centre of mass above the floor, upright at rest, m.

        Computed on a scratch MjData, so the simulation state is untouched.
        """
        return contact.com_height(self._model, self._elements, self._ground_sink)

    # -- state ------------------------------------------------------------------------------

    def reset(
        self,
        x: float = 0.0,
        y: float = 0.0,
        heading: float = 0.0,
        speed: float = 0.0,
        pitch: float = 0.0,
    ) -> None:
        """Places the robot on the floor, at the soft contact's rest, and computes the
        derived quantities.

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
        m, d, e = self._model, self._data, self._elements
        mujoco.mj_resetData(m, d)
        contact.set_pose(d.qpos, e, x, y, heading, pitch, sink=self._ground_sink)
        b = e.root_dofadr
        d.qvel[b : b + 3] = (speed * np.cos(heading), speed * np.sin(heading), 0.0)
        d.qvel[e.wheel_dofadr] = speed / self._rolling_radius
        mujoco.mj_forward(m, d)

    def reset_to_keyframe(self, name: str = HOME_KEY) -> None:
        """Resets to a named keyframe of the model (``home``: standing at the origin)."""
        key = element_id(self._model, mujoco.mjtObj.mjOBJ_KEY, name, "keyframe")
        mujoco.mj_resetDataKeyframe(self._model, self._data, key)
        mujoco.mj_forward(self._model, self._data)

    def posture(self) -> np.ndarray:
        """Returns (x m, y m, heading rad) of the axle midpoint, heading in (-pi, pi]."""
        x, y = self._root_qpos[:2].tolist()
        return np.array([x, y, wrap_angle(chassis_euler(self._chassis_xmat)[2])])

    def pitch(self) -> float:
        """Returns the chassis pitch, rad, positive leaning forward."""
        return chassis_euler(self._chassis_xmat)[1]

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
    def root_qpos(self) -> np.ndarray:
        """Returns the view of the free joint's position in ``data.qpos``: x, y, z (m), then
        the quaternion (w, x, y, z)."""
        return self._root_qpos

    @property
    def state_views(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the views :func:`balance_state_of` reads: chassis xmat (9,), root qvel (6,)."""
        return self._chassis_xmat, self._root_qvel

    def balance_state(self) -> np.ndarray:
        """Returns the reduced state of the inner loop, order :data:`BALANCE_STATE`."""
        return np.array(self.balance_floats())

    def wheel_state(self) -> np.ndarray:
        """Returns (forward m/s, yaw rad/s) rolling speeds from the wheel spins (encoders)."""
        # each wheel's absolute spin about the axle: the chassis's rate about +y plus its joint's
        spin = self._root_qvel[4] + self._data.qvel[self._elements.wheel_dofadr]
        r = self._rolling_radius
        forward = r * 0.5 * (spin[0] + spin[1])
        yaw = r * (spin[1] - spin[0]) / self.track_width
        return np.array([forward, yaw])

    def torques(self) -> np.ndarray:
        """Returns the (left, right) wheel torques currently applied, N m."""
        return self._data.actuator_force[self._elements.actuators].copy()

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
        return messages.warning_counts(self._data)

    # -- linear models (twr.model.linearize) -------------------------------------------------

    def steps_per(self, dt: float) -> int:
        """Returns the physics steps in ``dt`` s (:func:`twr.core.timing.steps_in`).

        Raises
        ------
        ConfigError
            ``dt`` is not a positive whole number of physics steps.
        """
        return steps_in(dt, self.timestep, "dt")

    def tangent_model(self, dt: float, speed: float = 0.0) -> linearize.Matrices:
        """Returns the full tangent model over a torque hold of ``dt`` s, and the reduction
        maps: ``(A_n, B_n, P, L)`` of :func:`twr.model.linearize.tangent_model`."""
        return linearize.tangent_model(self, dt, speed)

    def linearize(self, dt: float, speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Returns the discrete reduced model (A, B) over a torque hold of ``dt`` s, in
        :data:`BALANCE_STATE` order and per N m of (left, right) wheel torque
        (:func:`twr.model.linearize.reduced_model`)."""
        return linearize.reduced_model(self, dt, speed)

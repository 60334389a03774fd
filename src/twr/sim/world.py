"""What the world does to the robot: model mismatch, ground, pushes.

The controllers are always designed on the NOMINAL robot. :class:`World` is the
simulated robot they meet, wrapped with the scenario's faults: it builds the simulated
model (the nominal one, or the nominal one edited by the scenario's ``[mismatch]`` and
``[ground]``) and steps its physics with the ``[[push]]`` forces switched on and off at
their exact physics steps. The pieces:

- :func:`simulated_model` edits the MJCF through :class:`mujoco.MjSpec`
  (chassis mass and COM height, wheel radius) and the compiled model's ground
  (slope as tilted gravity, friction of every contact);
- the ``[[push]]`` list becomes forces on the chassis centre of mass through
  ``data.xfrc_applied`` (world frame, applied at the body's COM), switched by the
  compiled :func:`twr.sim.stepping.world_step` at their exact steps.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from twr.config import GroundConfig, MismatchConfig, Scenario
from twr.core.errors import ConfigError, ModelError
from twr.model.contract import CHASSIS_BODY, TYRE_VISUALS, WHEEL_GEOMS
from twr.model.robot import Robot, compile_spec, scene_spec
from twr.sim.stepping import first_event, push_table, world_step


def gravity_vector(ground: GroundConfig, g: float) -> np.ndarray:
    """Returns gravity (m/s^2, world) for a slope: the floor stays level, gravity tilts.

    A slope of ``slope_deg`` climbing toward ``slope_direction_deg`` (CCW from +x)
    is the level floor under gravity rotated by the slope: a downhill pull of
    ``g sin(slope)`` and a normal component ``g cos(slope)``.
    """
    s = math.radians(ground.slope_deg)
    d = math.radians(ground.slope_direction_deg)
    return np.array(
        [-g * math.sin(s) * math.cos(d), -g * math.sin(s) * math.sin(d), -g * math.cos(s)]
    )


def simulated_model(
    scene: str | Path | mujoco.MjSpec, mismatch: MismatchConfig, ground: GroundConfig
) -> mujoco.MjModel:
    """Returns the scene (a scene file, or a spec such as :func:`twr.model.robot.scene_spec`'s)
    with the mismatch and ground applied.

    - ``chassis_mass_scale``: chassis mass and its inertia about the COM scale alike
      (same shape, denser);
    - ``com_height_scale``: the chassis COM height above the axle scales (inertia
      about the COM unchanged: the payload moved up or down);
    - ``wheel_radius_scale``: collision spheres (and the tyre visuals, if the model
      has them) scale; wheel mass and inertia are unchanged.
    """
    if isinstance(scene, mujoco.MjSpec):
        spec = scene
    else:
        try:
            spec = mujoco.MjSpec.from_file(str(scene))
        except ValueError as exc:
            first = str(exc).strip().splitlines()[0]
            raise ModelError(f"{scene}: cannot load: {first}") from None
    body = spec.body(CHASSIS_BODY)
    if body is None:
        raise ModelError(f"model has no body named '{CHASSIS_BODY}'")
    body.mass = body.mass * mismatch.chassis_mass_scale
    body.inertia = np.asarray(body.inertia) * mismatch.chassis_mass_scale
    ipos = np.array(body.ipos, dtype=float)
    ipos[2] *= mismatch.com_height_scale
    body.ipos = ipos
    for name in WHEEL_GEOMS + TYRE_VISUALS:
        geom = spec.geom(name)
        if geom is None:
            if name in TYRE_VISUALS:
                continue  # visual only: the physics does not need it
            raise ModelError(f"model has no geom named '{name}'")
        size = np.array(geom.size, dtype=float)
        size[0] *= mismatch.wheel_radius_scale
        geom.size = size
    model = compile_spec(spec)
    apply_ground(model, ground)
    return model


def apply_ground(model: mujoco.MjModel, ground: GroundConfig) -> None:
    """Tilts gravity for the slope and sets the sliding friction of every geom.

    MuJoCo takes the larger friction of the two geoms in contact, so setting the
    floor alone could not lower it: every geom gets ``friction``.
    """
    g = float(np.linalg.norm(model.opt.gravity))
    model.opt.gravity[:] = gravity_vector(ground, g)
    if ground.friction is not None:
        model.geom_friction[:, 0] = ground.friction


def fit_to_scenario(robot: Robot, scenario: Scenario) -> None:
    """Sets the scenario's physics step and, if it gives one, its motor torque limit."""
    robot.model.opt.timestep = scenario.simulation.timestep
    if scenario.robot.torque_limit is not None:
        robot.set_torque_limit(scenario.robot.torque_limit)


class World:
    """The simulated robot in the scenario's world: its model, its ground, its pushes.

    Parameters
    ----------
    scenario
        Its ``[mismatch]``, ``[ground]`` and ``[[push]]`` tables, and its physics step.
    nominal
        The robot the controllers are designed on, fitted to the scenario. It is the
        simulated robot when the scenario changes neither the model nor the ground;
        otherwise the simulated robot is built from the scenario's ``[robot] model``.
    editable
        Whether that rebuild is allowed: a robot passed in from outside cannot be
        rebuilt from the scenario (a :class:`ConfigError` if the scenario needs it).

    :meth:`step` is the only way the plant advances the physics, so that the pushes
    switch at their exact steps whatever the plant's own stepping; :attr:`steps` counts
    the physics steps since :meth:`reset`.
    """

    def __init__(self, scenario: Scenario, nominal: Robot, *, editable: bool):
        self._robot = nominal
        if not (scenario.mismatch.nominal and scenario.ground.flat):
            if not editable:
                raise ConfigError(
                    "mismatch" if not scenario.mismatch.nominal else "ground",
                    "needs the plant to build the simulated robot from the scenario's robot "
                    "model; a robot passed in cannot be edited",
                )
            spec = scene_spec(scenario.robot.model)
            self._robot = Robot(simulated_model(spec, scenario.mismatch, scenario.ground))
            fit_to_scenario(self._robot, scenario)
        self.pushes = push_table(scenario.pushes, scenario.simulation.timestep)
        self.push_vectors = np.zeros((len(self.pushes), 3))
        self.push_fixed = np.zeros(len(self.pushes))
        data = self._robot.data
        self.xfrc = data.xfrc_applied[self._robot.chassis_body]
        self.reset()

    @property
    def robot(self) -> Robot:
        """Returns the simulated robot."""
        return self._robot

    @property
    def steps(self) -> int:
        """Returns the physics steps taken since :meth:`reset`."""
        return self._steps

    @property
    def next_event(self) -> int:
        """Returns the step of the next push event (:data:`twr.sim.stepping.NO_EVENT`: none)."""
        return self._next_event

    def moved_to(self, steps: int, next_event: int) -> None:
        """Takes the clock and the next event a compiled caller of
        :func:`~twr.sim.stepping.world_step` left."""
        self._steps, self._next_event = steps, next_event

    def reset(self) -> None:
        """Restarts the world's clock at step 0, with no push on (call after the robot's reset)."""
        self._steps = 0
        self.push_vectors[:] = 0.0
        self.push_fixed[:] = 0.0
        self._next_event = first_event(self.pushes)
        self._robot.data.xfrc_applied[:] = 0.0

    def step(self, n: int) -> None:
        """Advances the physics ``n`` steps, switching the pushes on and off at their steps."""
        robot = self._robot
        self._steps, self._next_event = world_step(
            robot.model._address, robot.data._address, robot.state_views[0], self.xfrc,
            self.pushes, self.push_vectors, self.push_fixed, self._steps, n, self._next_event,
        )  # fmt: skip

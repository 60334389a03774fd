"""What the world does to the robot: model mismatch, ground, pushes.

The controllers are always designed on the NOMINAL model; these functions build
or change the SIMULATED one:

- :func:`simulated_model` edits the MJCF through :class:`mujoco.MjSpec`
  (chassis mass and COM height, wheel radius) and the compiled model's ground
  (slope as tilted gravity, friction of every contact);
- :class:`PushSchedule` turns the scenario's ``[[push]]`` list into forces on
  the chassis centre of mass through ``data.xfrc_applied`` (world frame, applied
  at the body's COM), switched on and off at exact physics steps.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from twr.config import GroundConfig, MismatchConfig, PushConfig
from twr.core.errors import ModelError
from twr.model.robot import compile_spec

_CHASSIS = "chassis"
_WHEEL_GEOMS = ("left_wheel_collision", "right_wheel_collision")
_TYRE_VISUALS = ("left_tyre_visual", "right_tyre_visual")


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
      has geoms of those names) scale; wheel mass and inertia are unchanged.
    """
    if isinstance(scene, mujoco.MjSpec):
        spec = scene
    else:
        try:
            spec = mujoco.MjSpec.from_file(str(scene))
        except ValueError as exc:
            first = str(exc).strip().splitlines()[0]
            raise ModelError(f"{scene}: cannot load: {first}") from None
    body = spec.body(_CHASSIS)
    if body is None:
        raise ModelError(f"model has no body named '{_CHASSIS}'")
    body.mass = body.mass * mismatch.chassis_mass_scale
    body.inertia = np.asarray(body.inertia) * mismatch.chassis_mass_scale
    ipos = np.array(body.ipos, dtype=float)
    ipos[2] *= mismatch.com_height_scale
    body.ipos = ipos
    for name in _WHEEL_GEOMS + _TYRE_VISUALS:
        geom = spec.geom(name)
        if geom is None:
            if name in _TYRE_VISUALS:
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


class PushSchedule:
    """The scenario's pushes as step-indexed on/off events of a chassis force.

    Parameters
    ----------
    pushes
        The ``[[push]]`` list.
    timestep
        Physics step, s: a push starts at step ``round(start_s / timestep)`` and
        lasts ``max(1, round(duration_s / timestep))`` steps.
    """

    def __init__(self, pushes: tuple[PushConfig, ...], timestep: float):
        self._pushes = pushes
        spans = []
        for p in pushes:
            start = round(p.start_s / timestep)
            spans.append((start, start + max(1, round(p.duration_s / timestep))))
        self._spans = spans
        self.events = sorted({s for span in spans for s in span})
        self._vectors: list[np.ndarray | None] = [None] * len(pushes)

    def reset(self) -> None:
        """Forgets the force directions fixed at the pushes' starts."""
        self._vectors = [None] * len(self._pushes)

    def next_event(self, step: int) -> int | None:
        """Returns the first event step strictly after ``step``, or None."""
        for e in self.events:
            if e > step:
                return e
        return None

    def force(self, step: int, heading: float) -> np.ndarray:
        """Returns the total force (N, world) from ``step`` on; fixes robot-frame directions."""
        total = np.zeros(3)
        for i, (p, (start, end)) in enumerate(zip(self._pushes, self._spans, strict=True)):
            if start <= step < end:
                if self._vectors[i] is None:
                    angle = math.radians(p.direction_deg)
                    if p.frame == "robot":
                        angle += heading
                    self._vectors[i] = p.force_n * np.array([math.cos(angle), math.sin(angle), 0.0])
                total += self._vectors[i]
        return total

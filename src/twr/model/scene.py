"""The scene: a robot file on twr's stage, loaded and compiled with one-line errors."""

from __future__ import annotations

from pathlib import Path

import mujoco

from twr.core.errors import ModelError
from twr.model.contract import STAGE_PREFIX
from twr.model.files import model_path
from twr.model.messages import error_line

DEFAULT_SCENE = model_path("scene.xml")
"""The scene the package ships: robot, floor, light and the ``track`` camera."""

STAGE = model_path("stage.xml")
"""twr's stage without a robot: floor, light, sky and offscreen buffer (:func:`scene_spec`)."""

_STAGE_VISUALS = ("global_", "headlight", "rgba")  # the stage's visual settings a scene takes


def _load_spec(path: Path) -> mujoco.MjSpec:
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # mujoco reports XML errors this way
        raise ModelError(f"{path}: cannot load: {error_line(exc)}") from None


def scene_spec(robot_file: str | Path | None = None) -> mujoco.MjSpec:
    """Returns the MJCF spec of a scene: a robot file on twr's stage (:data:`STAGE`).

    ``robot_file`` is an MJCF of the robot alone (models/README.md, "Model contract"):
    its options, defaults, assets (relative to its own folder), keyframes and names are
    kept; the stage's floor, light and textures are attached to its world body (their
    names prefixed :data:`~twr.model.contract.STAGE_PREFIX`) and the stage's visual
    settings replace the robot's. None gives the shipped scene, :data:`DEFAULT_SCENE`
    (``twr.xml`` on the same stage).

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
    spec.attach(stage, prefix=STAGE_PREFIX, frame=spec.worldbody.add_frame())
    for group in _STAGE_VISUALS:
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
        raise ModelError(f"{what}: cannot compile: {error_line(exc)}") from None


def load_scene(robot_file: str | Path | None = None) -> mujoco.MjModel:
    """Returns the compiled :func:`scene_spec` of ``robot_file`` (None: :data:`DEFAULT_SCENE`)."""
    return compile_spec(scene_spec(robot_file), str(robot_file or DEFAULT_SCENE))


def load_model(path: str | Path) -> mujoco.MjModel:
    """Returns the compiled MJCF scene file ``path`` as it is (no stage added).

    Raises
    ------
    ModelError
        Missing file, or one MuJoCo cannot parse or compile: one line naming the file,
        the line and what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"model file not found: {path}")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # mujoco reports XML and compile errors this way
        raise ModelError(f"{path}: cannot load: {error_line(exc)}") from None


def compile_xml(xml: str) -> mujoco.MjModel:
    """Returns the model compiled from an MJCF string (no ``include`` of relative files)."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ModelError(f"cannot compile model: {error_line(exc)}") from None

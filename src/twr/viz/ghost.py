"""TWR-B drawn as a ghost of TWR-A: a translucent copy of A's visual geoms posed at B's
posture, with an opaque marker above it, added to a scene as decor (never to the model).

The ghost is a little smaller than A: where B coincides with A (A tracking B well, most of
a run) its surface lies inside A's, so A keeps its own colour, and the ghost shows where B
is apart from A, by the distance between them. The marker shows B wherever it is.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twr.model.contract import CHASSIS_BODY
from twr.viz.palette import ROBOT_B_RGB, is_visual

_RGBA = (*ROBOT_B_RGB, 0.18)  # translucent: the floor and A show through it
# The ghost's size over A's: its surface inside A's when they coincide, so A is not tinted
# violet (a translucent violet over A's orange reads red); apart, the two never z-fight.
_SCALE = 0.94
_MARKER_RGBA = (*ROBOT_B_RGB, 1.0)  # an opaque sphere above the ghost, seen over A too
_MARKER_RADIUS = 0.035  # m
_MARKER_GAP = 0.12  # m from the ghost's top to the marker's centre

# Fallback ghost when the model has no visual geoms in the chassis subtree: the
# shipped twr.xml's chassis box and tyres (chassis frame, axle midpoint origin).
_FALLBACK = (
    (mujoco.mjtGeom.mjGEOM_BOX, (0.06, 0.11, 0.2), (0.0, 0.0, 0.2), "z"),
    (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.09, 0.015, 0.0), (0.0, 0.15, 0.0), "y"),
    (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.09, 0.015, 0.0), (0.0, -0.15, 0.0), "y"),
)
_FALLBACK_WHEEL_RADIUS = 0.09  # m

GhostGeom = tuple[int, np.ndarray, np.ndarray, np.ndarray]
"""One geom of the ghost: type, size, position and rotation matrix in the chassis frame."""


def _axis_mat(axis: str) -> np.ndarray:
    """Returns the rotation taking the geom's z axis onto the chassis ``axis``."""
    if axis == "y":  # z -> y: rotate -90 deg about x
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return np.eye(3)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Returns True if ``body`` is ``root`` or one of its descendants."""
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def ghost_template(model: mujoco.MjModel) -> tuple[list[GhostGeom], float]:
    """Returns the ghost's geoms (in the chassis frame) and the axle height, m.

    The ghost copies the visual-only primitive geoms (contype = conaffinity = 0) of
    the chassis subtree, posed at qpos0 on a private MjData; without a chassis
    body or such geoms it falls back to the shipped robot's box and two tyres.
    """
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, CHASSIS_BODY)
    geoms: list[GhostGeom] = []
    axle_height = _FALLBACK_WHEEL_RADIUS
    if chassis >= 0:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        c_pos, c_mat = data.xpos[chassis], data.xmat[chassis].reshape(3, 3)
        for g in range(model.ngeom):
            if not (_in_subtree(model, int(model.geom_bodyid[g]), chassis) and is_visual(model, g)):
                continue
            pos = c_mat.T @ (data.geom_xpos[g] - c_pos)
            mat = c_mat.T @ data.geom_xmat[g].reshape(3, 3)
            geoms.append((int(model.geom_type[g]), model.geom_size[g].copy(), pos, mat))
        wheels = [
            g
            for g in range(model.ngeom)
            if int(model.body_parentid[model.geom_bodyid[g]]) == chassis
            and model.geom_type[g] in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_CYLINDER)
        ]
        if wheels:
            axle_height = float(max(model.geom_size[g, 0] for g in wheels))
    if not geoms:
        geoms = [
            (int(t), np.array(s, dtype=float), np.array(p, dtype=float), _axis_mat(a))
            for t, s, p, a in _FALLBACK
        ]
    return geoms, axle_height


def add_decor_geom(scene: mujoco.MjvScene, gtype: int, size, pos, mat, rgba: np.ndarray) -> None:
    """Appends one decor geom to ``scene``, if it has room."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, gtype, size, pos, mat, rgba)
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    geom.transparent = int(rgba[3] < 1.0)
    geom.objtype, geom.objid = mujoco.mjtObj.mjOBJ_UNKNOWN, -1  # the slot may hold an old geom's
    geom.segid = scene.ngeom  # as mjv_updateScene numbers its geoms (segmentation)
    scene.ngeom += 1


class Ghost:
    """TWR-B's ghost for a robot ``model``: its geoms, ``_SCALE`` times A's size,
    translucent in :data:`~twr.viz.palette.ROBOT_B_RGB`, and an opaque marker above."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self._geoms, self._axle_height = ghost_template(model)
        top = max(float(pos[2] + np.max(size[:3])) for _, size, pos, _ in self._geoms)
        self._marker_z = self._axle_height + top + _MARKER_GAP

    def draw(self, scene: mujoco.MjvScene, posture_b: np.ndarray) -> None:
        """Appends the ghost and its marker at ``posture_b`` (x m, y m, psi rad) to ``scene``."""
        self.draw_body(scene, posture_b)
        self.draw_marker(scene, posture_b)

    def draw_body(self, scene: mujoco.MjvScene, posture_b: np.ndarray) -> None:
        """Appends the ghost's translucent geoms at ``posture_b`` to ``scene``."""
        x, y, heading = (float(v) for v in posture_b[:3])
        rot = _rot_z(heading)
        origin = np.array([x, y, self._axle_height])
        rgba = np.array(_RGBA, dtype=np.float32)
        for gtype, size, pos, mat in self._geoms:
            world_mat = (rot @ mat).ravel()
            add_decor_geom(scene, gtype, _SCALE * size, origin + rot @ pos, world_mat, rgba)

    def draw_marker(self, scene: mujoco.MjvScene, posture_b: np.ndarray) -> None:
        """Appends the opaque marker above ``posture_b`` to ``scene``."""
        x, y = float(posture_b[0]), float(posture_b[1])
        add_decor_geom(
            scene,
            mujoco.mjtGeom.mjGEOM_SPHERE,
            np.array([_MARKER_RADIUS, 0.0, 0.0]),
            np.array([x, y, self._marker_z]),
            np.eye(3).ravel(),
            np.array(_MARKER_RGBA, dtype=np.float32),
        )

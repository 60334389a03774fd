"""How the two robots look: their colours, and TWR-A's body painted in a model.

One owner for the colours of TWR-A (orange) and TWR-B (violet) wherever they are drawn:
A's body (:func:`paint_robot`), B's ghost and marker (:mod:`twr.viz.ghost`), both paths
(:mod:`twr.viz.traces`) and the overlay's legend (:func:`twr.viz.overlay.overlay_lines`),
in the videos and in the viewer alike.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from twr.model.contract import CHASSIS_BODY

ROBOT_A_RGB = (0.9, 0.35, 0.0)
"""TWR-A's colour: its body, its path and its overlay label (orange, against the blue floor).
Dark enough that the faces the sun and the headlight both light stay orange (x 1.6) and
so do its path's lines, drawn once per light when ``high`` renders shadows."""

ROBOT_B_RGB = (0.85, 0.3, 1.0)
"""TWR-B's colour: its ghost, its marker, its path and its label (violet: apart from the
floor's blue and from A's orange)."""

PRIMITIVES = frozenset(
    int(t)  # ints: a numpy geom type is never equal to an mjtGeom
    for t in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    )
)
"""Geom types drawn as themselves in a scene (no mesh, plane or height field): those the
body painting and the ghost take from a robot model."""


def is_visual(model: mujoco.MjModel, geom: int) -> bool:
    """Returns True if ``geom`` is a visual-only primitive (contype = conaffinity = 0)."""
    return (
        model.geom_contype[geom] == 0
        and model.geom_conaffinity[geom] == 0
        and int(model.geom_type[geom]) in PRIMITIVES
    )


def label_rgb(rgb: Sequence[float]) -> tuple[int, int, int]:
    """Returns a colour of [0, 1] components as the overlay's 0-255 integers."""
    r, g, b = (round(255 * c) for c in rgb)
    return r, g, b


def paint_robot(model: mujoco.MjModel) -> mujoco.MjModel:
    """Paints TWR-A's body :data:`ROBOT_A_RGB` in ``model``, in place; returns it.

    The body is the largest visual primitive of the chassis body itself; it loses its
    material, so its colour is the geom's. Only visual fields change: a model painted so
    steps as it did. A model without a chassis is left as is.
    """
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, CHASSIS_BODY)
    visual = [
        g for g in range(model.ngeom) if model.geom_bodyid[g] == chassis and is_visual(model, g)
    ]
    if chassis < 0 or not visual:
        return model
    body = max(visual, key=lambda g: float(np.prod(model.geom_size[g] + 1e-9)))
    model.geom_matid[body] = -1
    model.geom_rgba[body] = (*ROBOT_A_RGB, 1.0)
    return model

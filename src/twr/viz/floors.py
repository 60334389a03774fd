"""Floors drawn cheaply: MuJoCo's infinite planes made finite, on a coarse grid.

MuJoCo draws an infinite plane as a fine grid of quads, most of the vertices of a frame
rendered on the CPU (Mesa's llvmpipe). :func:`coarse_floors` gives such a plane the size
it is drawn at, on fewer cells; :func:`coarse_floors_keeping_haze` does so for ``high``
frames, whose horizon haze :func:`prepare_floors` gives back each frame. Only the
renderer's copy of a model is changed, never the physics.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

PREVIEW_CELLS = 10
"""Grid cells per side of a ``preview`` floor (MuJoCo's infinite one has 200)."""
HIGH_CELLS = 100
"""Grid cells per side of a ``high`` floor: fine enough for the sun's per-vertex specular
highlight seen from above (tests/test_render.py bounds its difference)."""


def coarse_floors(model: mujoco.MjModel, cells: int = PREVIEW_CELLS) -> None:
    """Gives each infinite plane of a visual model the finite size MuJoCo renders it at.

    MuJoCo draws an infinite plane as a grid of ``mjMAXPLANEGRID`` x ``mjMAXPLANEGRID``
    (40,000) quads spanning 2.1 ``zfar`` (render_context.c, ``makePlane``), each vertex of
    which a CPU renderer transforms and lights. A finite plane of the same extent
    is drawn on a grid of ``size[2]``-sized cells: ``cells`` x ``cells`` here (MuJoCo pads
    them with a row of zero-width cells on each side). Its texture lines up with the
    infinite plane's when the half-size is an odd number of half texture periods,
    (2 k + 1) / texrepeat m for a uniform texture (misaligned, whole checker squares
    move). Preview's chase-camera frames then differ from the infinite floor's by a few
    levels in a fraction of a percent of their pixels, as tests/test_render.py bounds: the
    rounding of per-vertex lighting over larger triangles, and MuJoCo's horizon haze, which
    it draws above infinite planes alone (``high`` keeps it, :func:`prepare_floors`).

    That holds for directional lights (the headlight is one). The fixed-function
    pipeline lights per vertex, and a spot's or a point light's pool on the floor needs
    the fine grid, so a model with any other light keeps its infinite planes. So do
    planes with a texture other than a uniform 2D one repeated alike along x and y
    (texrepeat > 0), and planes finite along either side. Collisions use the physics
    model, not this one.
    """
    lit = model.light_active.astype(bool)
    if np.any(model.light_type[lit] != mujoco.mjtLightType.mjLIGHT_DIRECTIONAL):
        return  # lit per vertex, a spot's or a point light's pool needs the fine grid
    zfar = float(model.vis.map.zfar * model.stat.extent)
    for i in np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE):
        size = model.geom_size[i]
        if size[0] != 0.0 or size[1] != 0.0:
            continue
        matid = int(model.geom_matid[i])
        rgb = mujoco.mjtTextureRole.mjTEXROLE_RGB
        texid = int(model.mat_texid[matid, rgb]) if matid >= 0 else -1
        repeat = model.mat_texrepeat[matid] if matid >= 0 else np.zeros(2)
        textured = texid >= 0
        if textured and not (
            model.tex_type[texid] == mujoco.mjtTexture.mjTEXTURE_2D
            and model.mat_texuniform[matid]
            and repeat[0] == repeat[1] > 0
        ):
            continue  # only a uniform 2D texture repeated alike along x and y is lined up
        # The half-extent of the infinite grid (makePlane): 1.05 zfar plus one texture
        # period (2 / texrepeat m), or plus one grid cell without a repeat.
        period = 2.0 / repeat[0] if repeat[0] > 0 else 2.1 * zfar / (mujoco.mjMAXPLANEGRID - 2)
        half = 1.05 * zfar + period
        if textured:  # the next odd number of half-periods
            half = (2 * math.ceil((half * repeat[0] - 1.0) / 2.0) + 1) / repeat[0]
        model.geom_size[i] = (half, half, half / cells)


def _infinite_planes(model: mujoco.MjModel) -> np.ndarray:
    """Returns the ids of the model's planes infinite along both sides."""
    planes = model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    return np.flatnonzero(planes & (model.geom_size[:, 0] == 0.0) & (model.geom_size[:, 1] == 0.0))


def coarse_floors_keeping_haze(model: mujoco.MjModel) -> frozenset[int]:
    """Makes the infinite planes of a ``high`` model finite on ``HIGH_CELLS`` cells
    (:func:`coarse_floors`), all of them or none; returns the ids of those made finite,
    which :func:`prepare_floors` gives their haze back each frame.

    All or none: MuJoCo draws its haze above the scene's first infinite plane, and one
    left infinite would be that plane instead of the first of those made finite.
    """
    infinite = _infinite_planes(model)
    if infinite.size == 0:
        return frozenset()
    sizes = model.geom_size[infinite].copy()
    coarse_floors(model, HIGH_CELLS)
    if _infinite_planes(model).size:
        model.geom_size[infinite] = sizes
        return frozenset()
    return frozenset(int(g) for g in infinite)


def _casts_onto_floor_only(scene: mujoco.MjvScene, geom: Any) -> bool:
    """Returns True if every shadow-casting light of the scene lies in front of the plane
    ``geom`` (a directional one shining on its front face): the plane's shadow then falls
    behind it alone, so it darkens nothing in front of it."""
    normal = np.array([geom.mat[0, 2], geom.mat[1, 2], geom.mat[2, 2]])
    for i in range(scene.nlight):
        light = scene.lights[i]
        if not light.castshadow:
            continue
        if light.type == mujoco.mjtLightType.mjLIGHT_DIRECTIONAL:
            if float(np.dot(light.dir, normal)) >= 0.0:
                return False
        elif float(np.dot(light.pos - geom.pos, normal)) <= 0.0:
            return False
    return True


def prepare_floors(scene: mujoco.MjvScene, hazed: frozenset[int]) -> None:
    """Gives the scene's planes of ``hazed`` (made finite) their infinite selves' haze and
    leaves them out of the shadow map when that changes no pixel; after ``mjv_updateScene``.

    MuJoCo draws its horizon haze above the first plane of the scene infinite along
    both sides. A plane geom of the scene with a zero size and no data id counts as
    infinite, yet is drawn as a 4 x 4 grid scaled to a point (no pixels): appended
    where the first of these planes lies, it gives that plane's haze for a few
    degenerate quads. A plane that every shadow-casting light shines on from the front
    can shadow only what lies behind it, so it is drawn as decor, which MuJoCo leaves
    out of the shadow map: the floor would otherwise be the one geom filling the whole
    map, drawn on every texel of it each frame.
    """
    plane = mujoco.mjtGeom.mjGEOM_PLANE
    geoms = scene.geoms
    first = None
    for i in range(scene.ngeom):
        geom = geoms[i]
        if geom.type == plane and geom.objtype == mujoco.mjtObj.mjOBJ_GEOM and geom.objid in hazed:
            if _casts_onto_floor_only(scene, geom):
                geom.category = mujoco.mjtCatBit.mjCAT_DECOR
            first = geom if first is None else first
    if first is None or scene.ngeom >= scene.maxgeom:
        return
    haze = geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        haze, plane, np.zeros(3), first.pos, first.mat.ravel(), np.ones(4, np.float32)
    )
    haze.category = mujoco.mjtCatBit.mjCAT_DECOR
    haze.objtype, haze.objid = mujoco.mjtObj.mjOBJ_UNKNOWN, -1  # the slot may hold an old geom's
    haze.segid = scene.ngeom
    scene.ngeom += 1

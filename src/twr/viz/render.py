"""Offscreen frames of a run: TWR-A, TWR-B as a ghost, both traces, a text overlay.

:class:`FrameRenderer` renders the robot's scene from a following camera
(:class:`CameraRig`), draws TWR-B kinematically as translucent decor geoms added to
the renderer's :class:`mujoco.MjvScene` (the physics model is never changed,
:class:`Decor`) and burns a text overlay into the pixels. :mod:`twr.viz.video` turns
those frames into MP4s and stills; :mod:`twr.viz.viewer` draws the same decor live.

``MUJOCO_GL`` is read when ``mujoco`` is first imported, so it is set here before
that import; if ``mujoco`` was imported earlier with another backend (for instance
glfw, which needs a display), the renderer is still built on EGL or OSMesa (see
:func:`_make_renderer`).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import copy  # noqa: E402
import functools  # noqa: E402
import importlib  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from twr.core.errors import ConfigError, TwrError  # noqa: E402

QUALITIES = ("preview", "high")
"""Render qualities: ``preview`` turns shadows, reflections and multisampling off and
draws infinite floors on a coarse grid, without the horizon haze (5.5-6.7x the frame rate
of ``high`` at 640x480 on llvmpipe); ``high`` keeps the model's visual defaults
(shadows, reflections, 4x multisampling, haze), with infinite floors drawn on 100 x 100
grid cells instead of MuJoCo's 200 x 200 and a shadow map of the frame's larger side."""


def check_quality(quality: str) -> str:
    """Returns ``quality`` if it is one of :data:`QUALITIES`; raises ConfigError otherwise."""
    if quality not in QUALITIES:
        raise ConfigError("quality", f"must be one of {', '.join(QUALITIES)}, got {quality!r}")
    return quality


_BACKENDS = ("egl", "osmesa")  # headless GL backends tried in this order

ROBOT_A_RGB = (0.9, 0.35, 0.0)
"""TWR-A's colour: its body, its path and its overlay label (orange, against the blue floor).
Dark enough that the faces the sun and the headlight both light stay orange (x 1.6) and
so do its path's lines, drawn once per light when ``high`` renders shadows."""
ROBOT_B_RGB = (0.85, 0.3, 1.0)
"""TWR-B's colour: its ghost, its marker, its path and its label (violet: apart from the
floor's blue and from A's orange, and a tint of A where the ghost covers it)."""

_GHOST_RGBA = (*ROBOT_B_RGB, 0.18)  # translucent: A shows through where they overlap
_GHOST_INFLATE = 1.06  # the ghost's size over A's: its surface in front of A's when they coincide
_MARKER_RGBA = (*ROBOT_B_RGB, 1.0)  # an opaque sphere above the ghost, seen over A too
_MARKER_RADIUS = 0.035  # m
_MARKER_GAP = 0.12  # m from the ghost's top to the marker's centre
_TRACE_A_RGBA = (*ROBOT_A_RGB, 1.0)
_TRACE_B_RGBA = (*ROBOT_B_RGB, 1.0)
_TRACE_Z = {"a": 0.012, "b": 0.004}  # m above the floor: no z-fighting with it, and
# A's line drawn over B's where A tracks B exactly (equal heights give dashes)
_TRACE_SPACING = 0.02  # m, initial minimum distance between stored trace points
_TRACE_POINTS = 300  # points kept per trace; past that the trace is subsampled 2:1
_TRACE_TOLERANCE = 0.002  # m a trace may leave the path to save a vertex (~0.4 px at 3 m)
_TRACE_RUN = 64  # points one segment may stand for (bounds the straightness check)

# Chase camera: behind and above TWR-A, pulled back to keep TWR-B in view.
_CAM_ELEVATION_DEG = -22.0
_CAM_DISTANCE = (3.0, 15.0)  # m, min and max
_CAM_LOOKAT_Z = 0.25  # m
_CAM_TAU_POS = 0.5  # s, low-pass time constant of look-at point and distance
_CAM_TAU_YAW = 1.0  # s, low-pass time constant of the azimuth (heading of A)

# Fallback ghost when the model has no visual geoms in the chassis subtree: the
# shipped twr.xml's chassis box and tyres (chassis frame, axle midpoint origin).
_FALLBACK_GHOST = (
    (mujoco.mjtGeom.mjGEOM_BOX, (0.06, 0.11, 0.2), (0.0, 0.0, 0.2), "z"),
    (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.09, 0.015, 0.0), (0.0, 0.15, 0.0), "y"),
    (mujoco.mjtGeom.mjGEOM_CYLINDER, (0.09, 0.015, 0.0), (0.0, -0.15, 0.0), "y"),
)
_FALLBACK_WHEEL_RADIUS = 0.09  # m
_GHOST_TYPES = {  # ints: a numpy geom type is never equal to an mjtGeom
    int(t)
    for t in (
        mujoco.mjtGeom.mjGEOM_BOX,
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        mujoco.mjtGeom.mjGEOM_CAPSULE,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    )
}


class RenderError(TwrError):
    """No headless OpenGL backend works, so nothing can be rendered."""


# -- GL backend ---------------------------------------------------------------------------

_working_backend: str | None = None


def _gl_context_class(backend: str) -> type:
    """Returns the GLContext class of a MuJoCo backend (``egl`` or ``osmesa``)."""
    return importlib.import_module(f"mujoco.{backend}").GLContext


def _make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """Returns a ``mujoco.Renderer`` on the first headless backend that works.

    ``mujoco.Renderer`` builds its context from the module global
    ``mujoco.rendering.classic.gl_context.GLContext``, fixed by ``MUJOCO_GL`` at
    ``import mujoco``. When that is not a headless backend (mujoco imported before
    ``MUJOCO_GL`` was set: glfw, which needs a display), the global is swapped for
    the construction only; the renderer keeps its own context afterwards.

    Raises
    ------
    RenderError
        If neither EGL nor OSMesa can create a context.
    """
    global _working_backend
    from mujoco.rendering.classic import gl_context

    chosen = os.environ.get("MUJOCO_GL", "").lower().strip()
    order = [_working_backend] if _working_backend else []
    order += [b for b in ((chosen,) + _BACKENDS) if b in _BACKENDS and b not in order]
    failures = []
    for backend in order:
        saved = getattr(gl_context, "GLContext", None)
        try:
            cls = _gl_context_class(backend)
            gl_context.GLContext = cls
            renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # ImportError, OSError, RuntimeError, GLError...
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            failures.append(f"{backend}: {first}")
            continue
        finally:
            gl_context.GLContext = saved
        _working_backend = backend
        return renderer
    raise RenderError(
        "no headless OpenGL backend works (tried "
        + "; ".join(failures)
        + "); install EGL (apt-get install libegl1 libgl1-mesa-dri) or OSMesa (libosmesa6)"
        " and set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
    )


# -- text overlay ------------------------------------------------------------------------

_TEXT_PX = 8  # font size at scale 1, pixels (scale 2 at 480 rows: 16 px)


@functools.lru_cache(maxsize=8)
def _font(scale: int) -> Any:
    """Returns DejaVu Sans Mono at ``_TEXT_PX * scale`` pixels: monospaced, so that the
    overlay's numbers line up, and shipped with matplotlib, so it is the same font (and
    the same pixels) wherever twr is installed."""
    import matplotlib
    from PIL import ImageFont

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
    return ImageFont.truetype(str(path), _TEXT_PX * scale)


@functools.lru_cache(maxsize=1024)
def _text_layer(
    text: str, scale: int, color: tuple[int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (256 - coverage, colour x coverage + 128) of a line, (h, w, 3) uint16 each:
    the line blended onto pixels p is (p (256 - a) + c a + 128) >> 8, in integers."""
    alpha = np.rint(text_mask(text, scale) * 256.0).astype(np.uint16)[:, :, None]
    keep = np.repeat(256 - alpha, 3, axis=2)
    ink = np.asarray(color, dtype=np.uint16) * alpha + 128
    keep.setflags(write=False)
    ink.setflags(write=False)
    return keep, ink


@functools.lru_cache(maxsize=1024)
def _glyph(char: str, scale: int) -> np.ndarray:
    """Returns the coverage of one character in its cell of the monospaced font."""
    from PIL import Image, ImageDraw

    font = _font(scale)
    ascent, descent = font.getmetrics()
    cell = math.ceil(font.getlength("0"))  # every character's advance, rounded up
    image = Image.new("L", (cell, ascent + descent), 0)
    ImageDraw.Draw(image).text((0, 0), char, font=font, fill=255)
    glyph = np.asarray(image, dtype=np.float32) / 255.0
    glyph.setflags(write=False)
    return glyph


def text_mask(text: str, scale: int = 2) -> np.ndarray:
    """Returns the coverage of ``text`` drawn by Pillow, a float array in [0, 1].

    Every line of one ``scale`` has the same height (the font's ascent plus descent);
    each character takes one cell of the monospaced font (its advance, rounded up to
    whole pixels), so a line is its characters' cells side by side, each drawn once
    and kept: the overlay's numbers change every frame, its characters do not.
    """
    glyphs = [_glyph(char, scale) for char in text]
    if not glyphs:
        return np.zeros((_glyph(" ", scale).shape[0], 0), dtype=np.float32)
    return np.hstack(glyphs)


def draw_text(
    image: np.ndarray,
    lines: Sequence[tuple[str, tuple[int, int, int]]],
    *,
    scale: int = 2,
    origin: tuple[int, int] = (6, 6),
) -> None:
    """Burns ``(text, rgb)`` lines into ``image`` in place, on a darkened panel."""
    # Cached: most lines (legend, labels) repeat from frame to frame.
    layers = [_text_layer(text, scale, tuple(color)) for text, color in lines]
    if not layers:
        return
    pad, spacing = 2 * scale, scale
    line_h = layers[0][0].shape[0]
    panel_h = len(layers) * line_h + (len(layers) - 1) * spacing + 2 * pad
    panel_w = max(keep.shape[1] for keep, _ in layers) + 2 * pad
    r0, c0 = origin
    r1, c1 = min(image.shape[0], r0 + panel_h), min(image.shape[1], c0 + panel_w)
    if r1 <= r0 or c1 <= c0:
        return
    panel = image[r0:r1, c0:c1]
    panel[:] = (panel.astype(np.uint16) * 2 // 5).astype(np.uint8)  # 60 % darker
    for i, (keep, ink) in enumerate(layers):
        top = r0 + pad + i * (line_h + spacing)
        left = c0 + pad
        h = max(0, min(keep.shape[0], image.shape[0] - top))
        w = max(0, min(keep.shape[1], image.shape[1] - left))
        region = image[top : top + h, left : left + w]
        region[:] = (region * keep[:h, :w] + ink[:h, :w]) >> 8


# -- the frame renderer ----------------------------------------------------------------------


def _axis_mat(axis: str) -> np.ndarray:
    """Returns the rotation taking the geom's z axis onto the chassis ``axis``."""
    if axis == "y":  # z -> y: rotate -90 deg about x
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    return np.eye(3)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _shadow_map_size(width: int, height: int) -> int:
    """Returns the largest useful shadow map for a frame of this size, texels per side.

    The larger frame side, rounded up to a power of two. The map spans 2 ``shadowclip``
    of floor around the light (2 m on the shipped stage), which the follow cameras show
    at most a frame high at their nearest, so every pixel of a shadow gets a texel or
    more: at 640x480 a 2048 map changes 11 pixels of a chase frame with the robot's
    shadow in view, yet llvmpipe still fills the whole map each frame (MuJoCo's
    default 4096 makes such a ``high`` frame 36 % slower than 1024).
    """
    return 1 << math.ceil(math.log2(max(width, height)))


_COARSE_FLOOR_CELLS = 10  # grid cells per side of a preview floor (MuJoCo's infinite one: 200)
# Of a high floor: seen from above, the sun's per-vertex specular highlight on it stays
# within 7 levels of the infinite floor's (19 on 10 x 10 cells; tests/test_render.py).
_HIGH_FLOOR_CELLS = 100


def _coarse_floors(model: mujoco.MjModel, cells: int = _COARSE_FLOOR_CELLS) -> None:
    """Gives each infinite plane of a visual model the finite size MuJoCo renders it at.

    MuJoCo draws an infinite plane as a grid of ``mjMAXPLANEGRID`` x ``mjMAXPLANEGRID``
    (40,000) quads spanning 2.1 ``zfar`` (render_context.c, ``makePlane``), whose vertices
    are most of a preview frame's draw calls on llvmpipe. A finite plane of the same extent
    is drawn on a grid of ``size[2]``-sized cells: ``cells`` x ``cells`` here (MuJoCo pads
    them with a row of zero-width cells on each side). Its texture lines up with the
    infinite plane's when the half-size is an odd number of half texture periods,
    (2 k + 1) / texrepeat m for a uniform texture (misaligned, whole checker squares
    move). Preview's chase-camera frames then differ from the infinite floor's by a few
    levels in a fraction of a percent of their pixels, as tests/test_render.py bounds: the
    rounding of per-vertex lighting over larger triangles, and MuJoCo's horizon haze, which
    it draws above infinite planes alone (``high`` keeps it, :func:`_prepare_floors`).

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


def _coarse_floors_keeping_haze(model: mujoco.MjModel) -> frozenset[int]:
    """Makes the infinite planes of a ``high`` model finite on ``_HIGH_FLOOR_CELLS`` cells
    (:func:`_coarse_floors`), all of them or none; returns the ids of those made finite,
    which :func:`_prepare_floors` gives their haze back each frame.

    All or none: MuJoCo draws its haze above the scene's first infinite plane, and one
    left infinite would be that plane instead of the first of those made finite.
    """
    infinite = _infinite_planes(model)
    if infinite.size == 0:
        return frozenset()
    sizes = model.geom_size[infinite].copy()
    _coarse_floors(model, _HIGH_FLOOR_CELLS)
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


def _prepare_floors(scene: mujoco.MjvScene, hazed: frozenset[int]) -> None:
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


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _off_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Returns the distance of point p from the segment a-b, m."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - (ax + u * dx), py - (ay + u * dy))


class _Trace:
    """A simplified polyline: vertices where the path bends, at most ``_TRACE_POINTS``.

    Points closer than ``spacing`` to the last vertex are skipped; a new point that
    keeps every point since the previous vertex within ``_TRACE_TOLERANCE`` of the
    straight line replaces the last vertex instead of adding one, so a straight run
    is one segment and a turn a few (each segment is a geom to render).
    """

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []
        self._spacing = _TRACE_SPACING
        self._run: list[tuple[float, float]] = []  # points since the previous vertex

    def add(self, x: float, y: float) -> None:
        points = self.points
        if points:
            px, py = points[-1]
            if math.hypot(x - px, y - py) < self._spacing:
                return
        if len(points) >= 2 and len(self._run) < _TRACE_RUN:
            ax, ay = points[-2]
            run = self._run
            if all(_off_segment(qx, qy, ax, ay, x, y) < _TRACE_TOLERANCE for qx, qy in run):
                points[-1] = (x, y)  # still straight: extend the last segment
                run.append((x, y))
                return
        self._run = [(x, y)]
        points.append((x, y))
        if len(self.points) > _TRACE_POINTS:
            # Subsample the whole path 2:1 (keeping its end) and coarsen new points
            # alike, so the full path stays drawn within a fixed geom budget.
            self.points = self.points[::-1][::2][::-1]
            self._spacing *= 2.0


class FrameRenderer:
    """Renders frames of the robot scene with TWR-B's ghost, both traces and a text overlay.

    Parameters
    ----------
    model : mujoco.MjModel
        The robot's model. It is copied: the visual settings of ``quality`` and the
        offscreen buffer size are applied to the copy, never to the physics.
    size : (int, int)
        Frame (width, height), pixels.
    quality : str
        One of :data:`QUALITIES`.
    camera : str
        One of :data:`CAMERAS` (smoothed free cameras, :class:`CameraRig`: ``chase``
        behind and above TWR-A, pulled back to keep TWR-B in view; ``top`` down on both;
        ``side`` beside A) or the name of a camera of the model (``"track"``).
    show_ghost, show_traces : bool
        Draw TWR-B's ghost; draw both robots' paths (:class:`Decor`). TWR-A's body is
        painted :data:`ROBOT_A_RGB` (:func:`paint_robot`) in the renderer's copy.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        size: tuple[int, int] = (640, 480),
        *,
        quality: str = "preview",
        camera: str = "chase",
        show_ghost: bool = True,
        show_traces: bool = True,
    ) -> None:
        width, height = _check_size(size)
        check_quality(quality)
        vis_model = copy.deepcopy(model)
        # The offscreen buffer the size of the frame, not the model's (1280x720): llvmpipe
        # pays for pixels of the buffer outside the frame too. The frames are the same to
        # the last pixel (tests/test_render.py).
        vis_model.vis.global_.offwidth = width
        vis_model.vis.global_.offheight = height
        self._preview = quality == "preview"
        if self._preview:
            vis_model.vis.quality.shadowsize = 0
            vis_model.vis.quality.offsamples = 0
            _coarse_floors(vis_model)
        else:
            visual = vis_model.vis.quality
            visual.shadowsize = min(int(visual.shadowsize), _shadow_map_size(width, height))
        # High's floors finite too, on a finer grid, with MuJoCo's haze kept (_prepare_floors).
        self._hazed = frozenset() if self._preview else _coarse_floors_keeping_haze(vis_model)
        paint_robot(vis_model)
        self._model = vis_model
        self._camera_id = -1
        if camera not in CAMERAS:
            self._camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if self._camera_id < 0:
                raise ConfigError(
                    "camera",
                    f"one of {', '.join(CAMERAS)} or a camera of the model, got {camera!r}",
                )
        self._renderer = _make_renderer(vis_model, height, width)
        self.width, self.height = width, height
        self.scale = max(1, height // 240)
        self.decor = Decor(
            model, show_ghost=show_ghost, show_traces=show_traces, line_width=2.0 * self.scale
        )
        self._cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(vis_model, self._cam)
        self._rig = CameraRig(camera if camera in CAMERAS else "chase", width / height)

    def close(self) -> None:
        """Frees the GL context."""
        self._renderer.close()

    def add_trace_points(self, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Extends both traces with the current (x, y) of TWR-A and TWR-B."""
        self.decor.add_points(posture_a, posture_b)

    def follow(self, t: float, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Moves a following camera to simulated time ``t`` s without rendering a frame."""
        if self._camera_id < 0:
            self._rig.update(self._cam, t, posture_a, posture_b)

    def render(
        self,
        t: float,
        data: mujoco.MjData,
        posture_a: np.ndarray,
        posture_b: np.ndarray,
        lines: Sequence[tuple[str, tuple[int, int, int]]] = (),
    ) -> np.ndarray:
        """Returns the (height, width, 3) uint8 frame at simulated time ``t`` s."""
        r = self._renderer
        self.follow(t, posture_a, posture_b)
        if self._camera_id >= 0:
            r.update_scene(data, camera=self._camera_id)
        else:
            r.update_scene(data, camera=self._cam)
        scene = r.scene
        if self._preview:
            scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        if self._hazed:
            _prepare_floors(scene, self._hazed)
        self.decor.draw(scene, posture_a, posture_b)
        frame = r.render()
        if lines:
            draw_text(frame, lines, scale=self.scale, origin=(3 * self.scale, 3 * self.scale))
        return frame


CAMERAS = ("chase", "top", "side")
"""Cameras that follow the run: ``chase`` behind and above TWR-A, ``top`` straight down
on both robots (the paper's x-y view: x to the right, y up), ``side`` beside TWR-A."""


def check_camera(camera: str, field: str = "camera") -> str:
    """Returns ``camera`` if it is one of :data:`CAMERAS`; raises ConfigError naming ``field``."""
    if camera not in CAMERAS:
        raise ConfigError(field, f"must be one of {', '.join(CAMERAS)}, got {camera!r}")
    return camera


_SIDE_ELEVATION_DEG = -8.0
_TOP_MARGIN = 0.6  # m of floor framed around the two robots
_TOP_HALF_MIN = 1.0  # m, the smallest half-height of floor framed from above
_TOP_DISTANCE = (2.0, 60.0)  # m, min and max


def label_rgb(rgb: Sequence[float]) -> tuple[int, int, int]:
    """Returns a colour of [0, 1] components as the overlay's 0-255 integers."""
    r, g, b = (round(255 * c) for c in rgb)
    return r, g, b


def paint_robot(model: mujoco.MjModel) -> mujoco.MjModel:
    """Paints TWR-A's body :data:`ROBOT_A_RGB` in ``model``, in place; returns it.

    The body is the largest visual geom (contype = conaffinity = 0) of the ``chassis``
    body itself; it loses its material, so its colour is the geom's. Only visual fields
    change: a model painted so steps as it did. A model without a chassis is left as is.
    """
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    visual = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == chassis
        and model.geom_contype[g] == 0
        and model.geom_conaffinity[g] == 0
        and model.geom_type[g] in _GHOST_TYPES
    ]
    if chassis < 0 or not visual:
        return model
    body = max(visual, key=lambda g: float(np.prod(model.geom_size[g] + 1e-9)))
    model.geom_matid[body] = -1
    model.geom_rgba[body] = (*ROBOT_A_RGB, 1.0)
    return model


class CameraRig:
    """Moves a free :class:`mujoco.MjvCamera` to follow a run, one of :data:`CAMERAS`.

    The distance is low-pass filtered in simulated time (``_CAM_TAU_POS``), and so are
    the look-at point and azimuth of ``chase`` and ``side`` (``_CAM_TAU_YAW``), so the
    view glides; ``top`` stays centred on the two robots.
    ``top`` frames both robots with ``_TOP_MARGIN`` m around them in a frame of
    ``aspect`` = width / height and vertical field of view ``fovy`` degrees: it zooms
    out as they separate and in as A closes on B.
    """

    def __init__(self, mode: str = "chase", aspect: float = 4.0 / 3.0, fovy: float = 45.0):
        self.mode = check_camera(mode)
        self._aspect = aspect
        self._tan = math.tan(math.radians(fovy) / 2.0)
        self._t: float | None = None
        self._yaw = 0.0

    def _target(self, a: np.ndarray, b: np.ndarray, heading: float) -> tuple[np.ndarray, float]:
        if self.mode == "top":
            low, high = np.minimum(a, b), np.maximum(a, b)
            span_x, span_y = high - low
            half = max(span_y / 2.0, span_x / (2.0 * self._aspect)) + _TOP_MARGIN
            distance = float(np.clip(max(half, _TOP_HALF_MIN) / self._tan, *_TOP_DISTANCE))
            return np.array([*(0.5 * (low + high)), 0.0]), distance
        sep = float(np.linalg.norm(b - a))
        distance = float(np.clip(2.5 + 1.2 * sep, *_CAM_DISTANCE))
        return np.array([*(0.5 * (a + b)), _CAM_LOOKAT_Z]), distance

    def update(
        self, cam: mujoco.MjvCamera, t: float, posture_a: np.ndarray, posture_b: np.ndarray
    ) -> None:
        """Moves ``cam`` towards its target at simulated time ``t`` s."""
        a = np.asarray(posture_a[:2], dtype=float)
        b = np.asarray(posture_b[:2], dtype=float)
        heading = float(posture_a[2])
        lookat, distance = self._target(a, b, heading)
        yaw = heading - math.pi / 2.0 if self.mode == "side" else heading
        if self._t is None:
            cam.lookat[:], cam.distance, self._yaw = lookat, distance, yaw
        else:
            dt = max(0.0, t - self._t)
            k_pos = 1.0 - math.exp(-dt / _CAM_TAU_POS)
            k_yaw = 1.0 - math.exp(-dt / _CAM_TAU_YAW)
            if self.mode == "top":  # centred on the robots: a lag would show as an offset
                cam.lookat[:] = lookat
            else:
                cam.lookat[:] = cam.lookat + k_pos * (lookat - cam.lookat)
            cam.distance += k_pos * (distance - cam.distance)
            self._yaw += k_yaw * _wrap(yaw - self._yaw)
        self._t = t
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        if self.mode == "top":  # x to the right, y up, as the paper's figures
            cam.azimuth, cam.elevation = 90.0, -90.0
        else:  # chase looks along A's heading (from behind), side across it
            cam.azimuth = math.degrees(self._yaw)
            cam.elevation = _CAM_ELEVATION_DEG if self.mode == "chase" else _SIDE_ELEVATION_DEG


class Decor:
    """TWR-B's ghost and both robots' traces, drawn into a :class:`mujoco.MjvScene`.

    The one drawing of them: the videos' and the Gymnasium env's frames
    (:class:`FrameRenderer`) and the live viewer's ``user_scn`` (:mod:`twr.viz.viewer`).
    The ghost is a copy of the robot's visual geoms, ``_GHOST_INFLATE`` times larger,
    translucent in :data:`ROBOT_B_RGB` (so it tints A where they overlap rather than
    hiding inside it), with an opaque marker above it. Traces are line geoms
    ``line_width`` pixels wide, A's in :data:`ROBOT_A_RGB`, B's in :data:`ROBOT_B_RGB`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        *,
        show_ghost: bool = True,
        show_traces: bool = True,
        line_width: float = 2.0,
    ) -> None:
        self.show_ghost, self.show_traces = show_ghost, show_traces
        self.line_width = line_width
        self._ghost, self._axle_height = _ghost_template(model)
        top = max(float(pos[2] + np.max(size[:3])) for _, size, pos, _ in self._ghost)
        self._marker_z = self._axle_height + _GHOST_INFLATE * top + _MARKER_GAP
        self.trace_a, self.trace_b = _Trace(), _Trace()

    def add_points(self, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Extends both traces with the current (x, y) of TWR-A and TWR-B."""
        self.trace_a.add(float(posture_a[0]), float(posture_a[1]))
        self.trace_b.add(float(posture_b[0]), float(posture_b[1]))

    def draw(self, scene: mujoco.MjvScene, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Appends the ghost at ``posture_b`` and the traces (ending at the current
        postures) to ``scene``, within its ``maxgeom``."""
        if self.show_ghost:
            self._add_ghost(scene, posture_b)
        if self.show_traces:
            self._add_trace(scene, self.trace_a, posture_a, _TRACE_A_RGBA, _TRACE_Z["a"])
            self._add_trace(scene, self.trace_b, posture_b, _TRACE_B_RGBA, _TRACE_Z["b"])

    def _add_geom(self, scene: mujoco.MjvScene, gtype: int, size, pos, mat, rgba) -> None:
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, gtype, size, pos, mat, rgba)
        geom.category = mujoco.mjtCatBit.mjCAT_DECOR
        geom.transparent = int(rgba[3] < 1.0)
        geom.segid = scene.ngeom  # as mjv_updateScene numbers its geoms (segmentation)
        scene.ngeom += 1

    def _add_ghost(self, scene: mujoco.MjvScene, posture_b: np.ndarray) -> None:
        x, y, heading = (float(v) for v in posture_b[:3])
        rot = _rot_z(heading)
        origin = np.array([x, y, self._axle_height])
        rgba = np.array(_GHOST_RGBA, dtype=np.float32)
        for gtype, size, pos, mat in self._ghost:
            world_mat = (rot @ mat).ravel()
            self._add_geom(scene, gtype, _GHOST_INFLATE * size, origin + rot @ pos, world_mat, rgba)
        marker = np.array([x, y, self._marker_z])
        size = np.array([_MARKER_RADIUS, 0.0, 0.0])
        self._add_geom(
            scene,
            mujoco.mjtGeom.mjGEOM_SPHERE,
            size,
            marker,
            np.eye(3).ravel(),
            np.array(_MARKER_RGBA, dtype=np.float32),
        )

    def _add_trace(
        self,
        scene: mujoco.MjvScene,
        trace: _Trace,
        current: np.ndarray,
        rgba: tuple[float, ...],
        z: float,
    ) -> None:
        points = [*trace.points, (float(current[0]), float(current[1]))]
        budget = (scene.maxgeom - scene.ngeom) // 2  # leave room for the other trace
        if len(points) < 2 or budget < 1:
            return
        step = max(1, math.ceil((len(points) - 1) / budget))
        points = points[::-step][::-1]
        color = np.array(rgba, dtype=np.float32)
        width = self.line_width  # pixels (mjGEOM_LINE)
        zero3, eye9 = np.zeros(3), np.eye(3).ravel()
        # Up to 600 segments a frame: reuse the endpoint arrays and hoist the lookups
        # (this loop is a large share of a preview video's wall time otherwise).
        start, end = np.array([0.0, 0.0, z]), np.array([0.0, 0.0, z])
        line, decor = mujoco.mjtGeom.mjGEOM_LINE, mujoco.mjtCatBit.mjCAT_DECOR
        geoms, n, n_max = scene.geoms, scene.ngeom, scene.maxgeom
        for (x0, y0), (x1, y1) in zip(points[:-1], points[1:], strict=True):
            if n >= n_max:
                break
            geom = geoms[n]
            mujoco.mjv_initGeom(geom, line, zero3, zero3, eye9, color)
            start[0], start[1], end[0], end[1] = x0, y0, x1, y1
            mujoco.mjv_connector(geom, line, width, start, end)
            geom.category = decor
            geom.segid = n
            n += 1
        scene.ngeom = n


def _ghost_template(
    model: mujoco.MjModel,
) -> tuple[list[tuple[int, np.ndarray, np.ndarray, np.ndarray]], float]:
    """Returns the ghost's geoms (type, size, pos, mat in the chassis frame) and axle height.

    The ghost copies the visual-only primitive geoms (contype = conaffinity = 0) of
    the ``chassis`` subtree, posed at qpos0 on a private MjData; without a chassis
    body or such geoms it falls back to the shipped robot's box and two tyres.
    """
    chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    geoms: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
    axle_height = _FALLBACK_WHEEL_RADIUS
    if chassis >= 0:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        c_pos, c_mat = data.xpos[chassis], data.xmat[chassis].reshape(3, 3)
        for g in range(model.ngeom):
            in_subtree = _in_subtree(model, int(model.geom_bodyid[g]), chassis)
            visual = model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
            if not (in_subtree and visual and model.geom_type[g] in _GHOST_TYPES):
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
            for t, s, p, a in _FALLBACK_GHOST
        ]
    return geoms, axle_height


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Returns True if ``body`` is ``root`` or one of its descendants."""
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


def _check_size(size: Sequence[int], field: str = "size") -> tuple[int, int]:
    """Returns (width, height), checked positive and even (yuv420p needs even sizes)."""
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be (width, height) in pixels, got {size!r}") from None
    if width <= 0 or height <= 0 or width % 2 or height % 2:
        raise ConfigError(
            field, f"width and height must be positive and even, got {width}x{height}"
        )
    return width, height


def robot_of(plant: Any, shadow: Any = None) -> tuple[Any, Any]:
    """Returns (the robot to draw, the private robot) for a plant's state now.

    A plant with a ``robot`` (the balancing plant) is drawn as it is. One without (the
    kinematic plant) is drawn by posing a private :class:`twr.model.robot.Robot` (``shadow``,
    made on the first call when None) upright at its posture.
    """
    robot = plant.robot
    if robot is not None:
        return robot, shadow
    if shadow is None:
        from twr.model.robot import Robot

        shadow = Robot()
    x, y, heading = (float(v) for v in np.asarray(plant.posture())[:3])
    shadow.reset(x=x, y=y, heading=heading)
    return shadow, shadow


def overlay_lines(
    t: float, pa: np.ndarray, pb: np.ndarray, pitch: float
) -> list[tuple[str, tuple[int, int, int]]]:
    """Returns the overlay's (text, 0-255 colour) lines: time, position error, heading
    error, pitch, legend; the videos' and the viewer's."""
    e_pos = float(np.hypot(pb[0] - pa[0], pb[1] - pa[1]))  # TWR-B minus TWR-A, eq. (6)
    e_psi_deg = math.degrees(_wrap(float(pb[2] - pa[2])))
    white = (255, 255, 255)
    return [
        (f"t          {t:7.2f} s", white),
        (f"pos error  {e_pos:7.3f} m", white),
        (f"hdg error  {e_psi_deg:+7.1f} deg", white),
        (f"pitch      {math.degrees(pitch):+7.1f} deg", white),
        ("A  robot", label_rgb(ROBOT_A_RGB)),
        ("B  reference", label_rgb(ROBOT_B_RGB)),
    ]


_max_frame_side: int | None = None  # of the working backend, pixels


def _probe_backend() -> None:
    """Raises :class:`RenderError` now if no GL backend works; else notes the largest
    frame side it renders (both cached after the first call)."""
    global _max_frame_side
    if _working_backend is not None and _max_frame_side is not None:
        return
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    renderer = _make_renderer(model, 16, 16)
    try:
        from OpenGL import GL

        renderer._gl_context.make_current()
        side = int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))
        viewport = [int(v) for v in np.ravel(GL.glGetIntegerv(GL.GL_MAX_VIEWPORT_DIMS))]
        _max_frame_side = min([side, *viewport])
    finally:
        renderer.close()


def max_frame_side() -> int:
    """Returns the largest frame width or height that can be rendered here, pixels.

    MuJoCo renders off-screen into a framebuffer of ``model.vis.global_.offwidth`` x
    ``offheight`` pixels, which :class:`FrameRenderer` sets to the frame size; OpenGL
    bounds each side of that framebuffer by ``GL_MAX_RENDERBUFFER_SIZE`` (and the
    viewport by ``GL_MAX_VIEWPORT_DIMS``): 16384 on Mesa's llvmpipe.

    Raises
    ------
    RenderError
        If no headless OpenGL backend works.
    """
    _probe_backend()
    assert _max_frame_side is not None
    return _max_frame_side


def check_frame_size(size: Sequence[int], field: str = "size") -> tuple[int, int]:
    """Returns (width, height) if a frame of that size can be rendered and encoded here;
    raises :class:`ConfigError` naming ``field`` otherwise (RenderError without GL)."""
    width, height = _check_size(size, field)
    limit = max_frame_side()
    if width > limit or height > limit:
        raise ConfigError(
            field,
            f"{width}x{height} is larger than the offscreen framebuffer OpenGL allows here: "
            f"at most {limit} pixels a side (GL_MAX_RENDERBUFFER_SIZE; MuJoCo renders into "
            "a framebuffer of model.vis.global_.offwidth x offheight, set to the frame size)",
        )
    return width, height


_WARM_UP = 10  # frames rendered before render_fps starts its clock


def render_fps(quality: str, size: tuple[int, int] = (640, 480), frames: int = 60) -> float:
    """Returns the rendering throughput on the shipped robot scene, frames per second.

    Renders ``frames`` frames (after ``_WARM_UP`` warm-up frames: llvmpipe compiles
    its shaders on the first ones) of the full pipeline (scene update, ghost, traces,
    overlay), without video encoding, with the robot driving a circle so the camera
    and traces move.
    """
    from twr.model.robot import Robot

    robot = Robot()
    frames_renderer = FrameRenderer(robot.model, size, quality=quality)
    try:
        dt = 1.0 / 30.0
        start = 0.0
        for k in range(frames + _WARM_UP):
            if k == _WARM_UP:
                start = time.perf_counter()
            t = k * dt
            robot.reset(x=math.cos(0.5 * t), y=math.sin(0.5 * t), heading=0.5 * t + math.pi / 2)
            pa = robot.posture()
            pb = np.array([pa[0] + 0.5, pa[1] + 0.3, pa[2]])
            frames_renderer.add_trace_points(pa, pb)
            frames_renderer.render(t, robot.data, pa, pb, overlay_lines(t, pa, pb, robot.pitch()))
        return frames / (time.perf_counter() - start)
    finally:
        frames_renderer.close()

"""The headless OpenGL backend of the off-screen renderer (EGL or OSMesa) and its limits.

``MUJOCO_GL`` is read when ``mujoco`` is first imported, and twr leaves it as the user
set it (unset, MuJoCo loads GLFW, which needs a display to draw but not to be loaded).
Whatever backend ``mujoco`` was imported with, the off-screen renderer is built on EGL or
OSMesa (see :func:`make_renderer`), so a run that renders nothing loads no OpenGL.
"""

from __future__ import annotations

import importlib
import os

import mujoco
import numpy as np

from twr.core.errors import TwrError

_BACKENDS = ("egl", "osmesa")  # headless GL backends tried in this order


class RenderError(TwrError):
    """No headless OpenGL backend works, so nothing can be rendered."""


_working_backend: str | None = None
_max_frame_side: int | None = None  # of the working backend, pixels


def _gl_context_class(backend: str) -> type:
    """Returns the GLContext class of a MuJoCo backend (``egl`` or ``osmesa``)."""
    return importlib.import_module(f"mujoco.{backend}").GLContext


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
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
        saved = getattr(gl_context, "GLContext", None)  # absent when no backend loaded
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


def _probe_backend() -> None:
    """Raises :class:`RenderError` now if no GL backend works; else notes the largest
    frame side it renders (both cached after the first call)."""
    global _max_frame_side
    if _working_backend is not None and _max_frame_side is not None:
        return
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    renderer = make_renderer(model, 16, 16)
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
    ``offheight`` pixels, which :class:`twr.viz.frames.FrameRenderer` sets to the frame
    size; OpenGL bounds each side of that framebuffer by ``GL_MAX_RENDERBUFFER_SIZE``
    (and the viewport by ``GL_MAX_VIEWPORT_DIMS``).

    Raises
    ------
    RenderError
        If no headless OpenGL backend works.
    """
    _probe_backend()
    assert _max_frame_side is not None
    return _max_frame_side

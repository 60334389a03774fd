"""Off-screen frames of a run: TWR-A, TWR-B as a ghost, both paths, the text overlay.

:class:`FrameRenderer` renders the robot's scene on a headless GL backend
(:mod:`twr.viz.gl`) from a following camera (:class:`twr.viz.camera.CameraRig`), adds
TWR-B's ghost and the paths to the renderer's :class:`mujoco.MjvScene`
(:class:`twr.viz.decor.Decor`: the physics model is never changed) and burns the overlay
into the pixels (:func:`twr.viz.overlay.draw_text`). :mod:`twr.viz.video` turns these
frames into MP4s and stills; the Gymnasium environment returns them from ``render()``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from twr.viz import floors, gl
from twr.viz.camera import CAMERAS, CameraRig, check_camera
from twr.viz.decor import Decor
from twr.viz.overlay import Line, draw_text, panel_origin, text_scale
from twr.viz.palette import paint_robot
from twr.viz.settings import DEFAULT, check_frame_size, check_quality

if TYPE_CHECKING:
    from twr.model.robot import Robot
    from twr.sim.plant import Plant


def _shadow_map_size(width: int, height: int) -> int:
    """Returns the shadow map for a frame of this size, texels per side: the larger frame
    side, rounded up to a power of two.

    The map spans 2 ``shadowclip`` of floor around the light, which the follow cameras
    show at most a frame high at their nearest, so every pixel of a shadow gets a texel
    or more; a larger map gives no more detail, and a CPU renderer fills all of it each
    frame.
    """
    return 1 << math.ceil(math.log2(max(width, height)))


class FrameRenderer:
    """Renders frames of the robot scene with TWR-B's ghost, both traces and a text overlay.

    Parameters
    ----------
    model : mujoco.MjModel
        The robot's model. It is copied: the visual settings of ``quality`` and the
        offscreen buffer size are applied to the copy, never to the physics.
    size : (int, int)
        Frame (width, height), pixels (:func:`twr.viz.settings.check_frame_size`).
    quality : str
        One of :data:`twr.viz.settings.QUALITIES`.
    camera : str
        One of :data:`twr.viz.camera.CAMERAS` (smoothed free cameras, :class:`CameraRig`:
        ``chase`` behind and above TWR-A, pulled back to keep TWR-B in view; ``top`` down
        on both; ``side`` beside A) or the name of a camera of the model (``"track"``).
    show_ghost, show_traces : bool
        Draw TWR-B's ghost; draw both robots' paths (:class:`Decor`). TWR-A's body is
        painted :data:`twr.viz.palette.ROBOT_A_RGB` (:func:`paint_robot`) in the copy.

    Raises
    ------
    ConfigError
        Bad size, quality or camera.
    twr.viz.gl.RenderError
        No headless OpenGL backend.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        size: tuple[int, int] = DEFAULT.size,
        *,
        quality: str = DEFAULT.quality,
        camera: str = DEFAULT.camera,
        show_ghost: bool = True,
        show_traces: bool = True,
    ) -> None:
        width, height = check_frame_size(size)
        check_quality(quality)
        check_camera(camera, model=model)
        vis_model = copy.deepcopy(model)
        # The offscreen buffer the size of the frame, not the model's: a CPU renderer
        # pays for the pixels of the buffer outside the frame too. The frames are the
        # same to the last pixel (tests/test_render.py).
        vis_model.vis.global_.offwidth = width
        vis_model.vis.global_.offheight = height
        self._preview = quality == "preview"
        if self._preview:
            vis_model.vis.quality.shadowsize = 0
            vis_model.vis.quality.offsamples = 0
            floors.coarse_floors(vis_model)
        else:
            visual = vis_model.vis.quality
            visual.shadowsize = min(int(visual.shadowsize), _shadow_map_size(width, height))
        # High's floors finite too, on a finer grid, with MuJoCo's haze kept (prepare_floors).
        self._hazed = frozenset() if self._preview else floors.coarse_floors_keeping_haze(vis_model)
        paint_robot(vis_model)
        self._model = vis_model
        self._camera_id = -1
        if camera not in CAMERAS:
            self._camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        self._renderer = gl.make_renderer(vis_model, height, width)
        self.width, self.height = width, height
        self.scale = text_scale(height)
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
        lines: Sequence[Line] = (),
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
            floors.prepare_floors(scene, self._hazed)
        self.decor.draw(scene, posture_a, posture_b)
        frame = r.render()
        if lines:
            draw_text(frame, lines, scale=self.scale, origin=panel_origin(self.scale))
        return frame


def robot_of(plant: Plant, shadow: Robot | None = None) -> tuple[Robot, Robot | None]:
    """Returns (the robot to draw, the private robot) for a plant's state now.

    A plant with a :attr:`~twr.sim.plant.Plant.robot` (the balancing plant) is drawn as
    it is. One without (the kinematic plant) is drawn by posing a private
    :class:`twr.model.robot.Robot` (``shadow``, made on the first call when None) upright
    at its :meth:`~twr.sim.plant.Plant.posture`.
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

"""Watching a run live in MuJoCo's own viewer (``twr view``).

A :class:`LiveView` is handed to :func:`twr.sim.run.simulate` as ``on_update``, the loop
of ``twr run``, so a viewed run's metrics are a run's. At each outer update it draws
TWR-B's ghost and both traces into the viewer's ``user_scn`` (:class:`twr.viz.decor.Decor`,
the videos' drawing), shows the overlay's lines (:func:`twr.viz.overlay.overlay_lines`)
on a panel drawn as the videos draw them (:func:`twr.viz.overlay.text_panel`, the same
font and colours), syncs the window and sleeps until the wall clock reaches the
simulated time divided by ``speed``. Space pauses and resumes (a hint at the bottom
left says so). The ``chase`` camera
tracks TWR-A's chassis from the videos' chase pose (:mod:`twr.viz.camera`) and MuJoCo's
mouse controls turn and zoom it; ``top`` and ``side`` are the videos' cameras
(:class:`twr.viz.camera.CameraRig`), which move themselves at every window update.
TWR-A's body is painted :data:`twr.viz.palette.ROBOT_A_RGB` in the plant's model (visual
fields only).

The window is made by MuJoCo's viewer with GLFW, which needs an X or Wayland display,
whatever ``MUJOCO_GL`` says (that variable picks the off-screen renderer's backend).
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from twr.core.errors import TwrError
from twr.model.contract import CHASSIS_BODY
from twr.viz.camera import (
    CHASE_DISTANCE_M,
    CHASE_ELEVATION_DEG,
    CameraRig,
    check_camera,
)
from twr.viz.decor import Decor
from twr.viz.frames import robot_of
from twr.viz.overlay import (
    Line,
    overlay_lines,
    panel_origin,
    text_panel,
    text_scale,
)
from twr.viz.palette import paint_robot

if TYPE_CHECKING:
    from twr.model.robot import Robot
    from twr.sim.plant import Plant

_SPACE = 32  # GLFW key code
_SYNC_PERIOD = 1.0 / 60.0  # s of wall time between window updates, at most 60 a second
_LINE_WIDTH = 3.0  # pixels, the traces in the window
_HINTS = ("Space pauses", "paused: Space resumes")  # the window's bottom line, running | paused
_SETTLE_S = 0.5  # s for the render thread to draw the last state before a screenshot


class NoDisplay(TwrError):
    """There is no display to open a window on."""


class WindowClosed(Exception):
    """The viewer's window was closed before the run ended."""


_opened = False


def window_was_opened() -> bool:
    """Returns whether this process opened a viewer window (see :func:`twr.cli.program`)."""
    return _opened


def check_display() -> None:
    """Raises :class:`NoDisplay` unless GLFW can reach a display."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise NoDisplay("no display: run under xvfb-run, or use `twr run --video`")
    import glfw

    with warnings.catch_warnings():  # GLFW's own warning would come before the one line
        warnings.simplefilter("ignore", glfw.GLFWError)
        reached = glfw.init()
    if not reached:
        raise NoDisplay(
            f"no display: GLFW cannot open {os.environ.get('DISPLAY') or 'the display'}: "
            "run under xvfb-run, or use `twr run --video`"
        )


class LiveView:
    """Shows a run in a window as it is simulated, paced at ``speed`` x real time.

    Parameters
    ----------
    speed : float
        Simulated seconds per wall-clock second, > 0.
    screenshot : str or Path, optional
        After the run (:meth:`finish`), save the window as it is shown to this PNG.
    camera : str
        One of :data:`twr.viz.camera.CAMERAS`.
    """

    def __init__(
        self, speed: float = 1.0, screenshot: str | Path | None = None, camera: str = "chase"
    ) -> None:
        self.camera = check_camera(camera)
        self._rig: CameraRig | None = None
        self.speed = float(speed)
        self.screenshot = None if screenshot is None else Path(screenshot)
        self.paused = False
        self._handle: Any = None
        self._view_data: Any = None  # the copy of the state the window shows
        self._decor: Decor | None = None
        self._shadow: Robot | None = None
        self._wall0 = 0.0
        self._paused_s = 0.0  # wall time spent paused
        self._last_sync = -np.inf
        self._state: tuple[float, Robot, np.ndarray, np.ndarray] | None = None

    def _key(self, keycode: int) -> None:  # on the viewer's thread
        if keycode == _SPACE:
            self.paused = not self.paused

    def _open(self, robot: Robot) -> None:
        import mujoco.viewer

        global _opened
        _opened = True
        paint_robot(robot.model)
        self._decor = Decor(robot.model, line_width=_LINE_WIDTH)
        # The window shows a copy of the state: its render thread then never touches the
        # simulation's own data while a physics step writes it, and a viewed run's metrics
        # are twr run's to the last bit (tests/test_viewer.py).
        self._view_data = mujoco.MjData(robot.model)
        self._handle = mujoco.viewer.launch_passive(
            robot.model,
            self._view_data,
            key_callback=self._key,
            show_left_ui=False,
            show_right_ui=False,
        )
        cam = self._handle.cam
        if self.camera == "chase":
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, CHASSIS_BODY)
            cam.distance, cam.elevation = CHASE_DISTANCE_M[0], CHASE_ELEVATION_DEG
        else:
            viewport = self._handle.viewport
            aspect = viewport.width / viewport.height if viewport.height else 4.0 / 3.0
            self._rig = CameraRig(self.camera, aspect, float(robot.model.vis.global_.fovy))
        self._wall0 = time.perf_counter()

    def on_update(self, t: float, plant: Plant, posture_b: np.ndarray) -> None:
        """Shows the state at simulated time ``t`` s; waits for its wall-clock time."""
        robot, self._shadow = robot_of(plant, self._shadow)
        if self._handle is None:
            self._open(robot)
        pa = np.asarray(robot.posture(), dtype=float)
        pb = np.asarray(posture_b, dtype=float)
        assert self._decor is not None
        self._decor.add_points(pa, pb)
        self._state = (t, robot, pa, pb)
        now = time.perf_counter()
        if now - self._last_sync >= _SYNC_PERIOD:
            self._show(t, robot, pa, pb)
        if self.paused:
            self._show_hint()
        while self.paused:
            if not self._handle.is_running():
                raise WindowClosed()
            time.sleep(0.05)
            self._paused_s += 0.05
            self._handle.sync()
        delay = self._wall0 + self._paused_s + t / self.speed - time.perf_counter()
        if delay > 0:
            time.sleep(delay)

    def _show(self, t: float, robot: Robot, pa: np.ndarray, pb: np.ndarray) -> None:
        handle = self._handle
        if not handle.is_running():
            raise WindowClosed()
        with handle.lock():
            view, data = self._view_data, robot.data
            view.time, view.qpos[:], view.qvel[:] = data.time, data.qpos, data.qvel
            mujoco.mj_forward(robot.model, view)
            if self._rig is not None:
                self._rig.update(handle.cam, t, pa, pb)
            handle.user_scn.ngeom = 0
            assert self._decor is not None
            self._decor.draw(handle.user_scn, pa, pb)
        # The hint first: MuJoCo draws the images after the texts, which turn its depth test
        # off; without a text, the panel would be hidden wherever the floor is behind it.
        self._show_hint()
        self._show_panel(overlay_lines(t, pa, pb, robot.pitch()))
        handle.sync()
        self._last_sync = time.perf_counter()

    def _show_hint(self) -> None:
        """Shows the window's bottom line: how to pause, or how to resume."""
        font, bottom_left = mujoco.mjtFont.mjFONT_NORMAL, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT
        self._handle.set_texts((font, bottom_left, _HINTS[self.paused], ""))

    def _show_panel(self, lines: list[Line]) -> None:
        """Shows the overlay's lines at the window's top left, as a video frame shows them."""
        viewport = self._handle.viewport
        if viewport is None:  # the window is closing
            return
        scale = text_scale(int(viewport.height))
        panel = text_panel(lines, scale=scale)
        top, left = panel_origin(scale)
        height = min(panel.shape[0], int(viewport.height) - top)
        width = min(panel.shape[1], int(viewport.width) - left)
        if height <= 0 or width <= 0:
            return
        # MjrRect counts rows from the bottom of the window.
        rect = mujoco.MjrRect(left, int(viewport.height) - top - height, width, height)
        self._handle.set_images((rect, np.ascontiguousarray(panel[:height, :width])))

    def finish(self) -> Path | None:
        """Shows the last state; saves the screenshot, if asked, and closes the window.
        Returns the screenshot's path (None without one)."""
        if self._handle is None:
            return None
        try:
            if self._state is not None and self._handle.is_running():
                self._show(*self._state)
            if self.screenshot is None:
                return None
            time.sleep(_SETTLE_S)  # the render thread draws what the last sync handed it
            self._handle.sync()
            time.sleep(_SETTLE_S)
            return self._save_screenshot()
        finally:
            self.close()

    def _save_screenshot(self) -> Path:
        """Saves the window's pixels, as the display shows them, to :attr:`screenshot`."""
        from PIL import ImageGrab

        from twr.core.io import atomic_write

        assert self.screenshot is not None
        viewport = self._handle.viewport
        # The window's framebuffer, read back from the X server: GLFW places the window
        # at the screen's top-left corner when no window manager moves it (Xvfb).
        image = ImageGrab.grab(
            bbox=(0, 0, int(viewport.width), int(viewport.height)),
            xdisplay=os.environ.get("DISPLAY"),
        )
        atomic_write(self.screenshot, lambda f: image.convert("RGB").save(f, format="PNG"))
        return self.screenshot

    def close(self) -> None:
        """Closes the window (a no-op once closed)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

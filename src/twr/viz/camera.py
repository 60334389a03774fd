"""The cameras that follow a run, for the videos and the live viewer alike.

:data:`CAMERAS` names them and :func:`check_camera` is the one check of a camera's
name. The poses are defined here once: the chase camera stands :data:`CHASE_ELEVATION_DEG`
above TWR-A's heading, at :data:`CHASE_DISTANCE_M` (the viewer's tracking camera starts at
its nearest), and :class:`CameraRig` moves a free camera along a run.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twr.core.errors import ConfigError
from twr.core.kinematics import wrap_angle

CAMERAS = ("chase", "top", "side")
"""Cameras that follow the run: ``chase`` behind and above TWR-A, ``top`` straight down
on both robots (the paper's x-y view: x to the right, y up), ``side`` beside TWR-A."""

CHASE_ELEVATION_DEG = -22.0
"""The chase camera's elevation: looking down on TWR-A from behind, deg."""
CHASE_DISTANCE_M = (3.0, 15.0)
"""The chase and side cameras' (nearest, farthest) distance from their look-at point, m:
pulled back as TWR-B moves away from TWR-A, to keep both in view."""
SIDE_ELEVATION_DEG = -8.0
"""The side camera's elevation, deg."""

_LOOKAT_Z = 0.25  # m, the height the chase and side cameras look at
_TAU_POS = 0.5  # s, low-pass time constant of look-at point and distance
_TAU_YAW = 1.0  # s, low-pass time constant of the azimuth (heading of A)
_TOP_MARGIN = 0.6  # m of floor framed around the two robots
_TOP_HALF_MIN = 1.0  # m, the smallest half-height of floor framed from above
_TOP_DISTANCE = (2.0, 60.0)  # m, min and max


def check_camera(camera: str, field: str = "camera", model: mujoco.MjModel | None = None) -> str:
    """Returns ``camera`` if it is one of :data:`CAMERAS` (or, given a ``model``, the name
    of one of its cameras); raises ConfigError naming ``field`` otherwise."""
    if camera in CAMERAS:
        return camera
    if model is not None and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0:
        return camera
    others = " or a camera of the model" if model is not None else ""
    raise ConfigError(field, f"must be one of {', '.join(CAMERAS)}{others}, got {camera!r}")


class CameraRig:
    """Moves a free :class:`mujoco.MjvCamera` to follow a run, one of :data:`CAMERAS`.

    The distance is low-pass filtered in simulated time (``_TAU_POS``), and so are
    the look-at point and azimuth of ``chase`` and ``side`` (``_TAU_YAW``), so the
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

    def _target(self, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
        if self.mode == "top":
            low, high = np.minimum(a, b), np.maximum(a, b)
            span_x, span_y = high - low
            half = max(span_y / 2.0, span_x / (2.0 * self._aspect)) + _TOP_MARGIN
            distance = float(np.clip(max(half, _TOP_HALF_MIN) / self._tan, *_TOP_DISTANCE))
            return np.array([*(0.5 * (low + high)), 0.0]), distance
        sep = float(np.linalg.norm(b - a))
        distance = float(np.clip(2.5 + 1.2 * sep, *CHASE_DISTANCE_M))
        return np.array([*(0.5 * (a + b)), _LOOKAT_Z]), distance

    def update(
        self, cam: mujoco.MjvCamera, t: float, posture_a: np.ndarray, posture_b: np.ndarray
    ) -> None:
        """Moves ``cam`` towards its target at simulated time ``t`` s."""
        a = np.asarray(posture_a[:2], dtype=float)
        b = np.asarray(posture_b[:2], dtype=float)
        heading = float(posture_a[2])
        lookat, distance = self._target(a, b)
        yaw = heading - math.pi / 2.0 if self.mode == "side" else heading
        if self._t is None:
            cam.lookat[:], cam.distance, self._yaw = lookat, distance, yaw
        else:
            dt = max(0.0, t - self._t)
            k_pos = 1.0 - math.exp(-dt / _TAU_POS)
            k_yaw = 1.0 - math.exp(-dt / _TAU_YAW)
            if self.mode == "top":  # centred on the robots: a lag would show as an offset
                cam.lookat[:] = lookat
            else:
                cam.lookat[:] = cam.lookat + k_pos * (lookat - cam.lookat)
            cam.distance += k_pos * (distance - cam.distance)
            self._yaw += k_yaw * wrap_angle(yaw - self._yaw)
        self._t = t
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        if self.mode == "top":  # x to the right, y up, as the paper's figures
            cam.azimuth, cam.elevation = 90.0, -90.0
        else:  # chase looks along A's heading (from behind), side across it
            cam.azimuth = math.degrees(self._yaw)
            cam.elevation = CHASE_ELEVATION_DEG if self.mode == "chase" else SIDE_ELEVATION_DEG

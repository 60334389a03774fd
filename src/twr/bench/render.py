"""Rendering throughput: frames per second of the video pipeline, on the shipped robot."""

from __future__ import annotations

import math
import time

import numpy as np

from twr.model.robot import Robot
from twr.viz.frames import FrameRenderer
from twr.viz.overlay import overlay_lines
from twr.viz.settings import DEFAULT

_WARM_UP = 10  # frames rendered before the clock starts: a CPU renderer compiles shaders then


def render_fps(quality: str, size: tuple[int, int] = DEFAULT.size, frames: int = 60) -> float:
    """Returns the frames per second of ``quality`` at ``size`` (width, height) pixels.

    Renders ``frames`` frames (after ``_WARM_UP`` frames) of the full pipeline of a video
    frame (scene update, ghost, traces, overlay), without encoding, with the robot driving
    a circle so that the camera and the traces move.
    """
    robot = Robot()
    renderer = FrameRenderer(robot.model, size, quality=quality)
    try:
        dt = 1.0 / DEFAULT.fps
        start = 0.0
        for k in range(frames + _WARM_UP):
            if k == _WARM_UP:
                start = time.perf_counter()
            t = k * dt
            robot.reset(x=math.cos(0.5 * t), y=math.sin(0.5 * t), heading=0.5 * t + math.pi / 2)
            pa = robot.posture()
            pb = np.array([pa[0] + 0.5, pa[1] + 0.3, pa[2]])
            renderer.add_trace_points(pa, pb)
            renderer.render(t, robot.data, pa, pb, overlay_lines(t, pa, pb, robot.pitch()))
        return frames / (time.perf_counter() - start)
    finally:
        renderer.close()

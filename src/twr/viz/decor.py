"""What twr adds to a MuJoCo scene of a run: TWR-B's ghost and both robots' paths."""

from __future__ import annotations

import mujoco
import numpy as np

from twr.viz.ghost import Ghost
from twr.viz.palette import ROBOT_A_RGB, ROBOT_B_RGB
from twr.viz.traces import Trace, draw_trace

_TRACE_A_RGBA = (*ROBOT_A_RGB, 1.0)
_TRACE_B_RGBA = (*ROBOT_B_RGB, 1.0)
_TRACE_A_Z = 0.012  # m above the floor: no z-fighting with it, and A's line drawn
_TRACE_B_Z = 0.004  # over B's where A tracks B exactly (equal heights give dashes)


class Decor:
    """TWR-B's ghost and both robots' traces, drawn into a :class:`mujoco.MjvScene`.

    The one drawing of them: the videos' and the Gymnasium env's frames
    (:class:`twr.viz.frames.FrameRenderer`) and the live viewer's ``user_scn``
    (:mod:`twr.viz.viewer`). The ghost is :class:`twr.viz.ghost.Ghost`; the traces are
    line geoms ``line_width`` pixels wide, A's in
    :data:`~twr.viz.palette.ROBOT_A_RGB`, B's in :data:`~twr.viz.palette.ROBOT_B_RGB`.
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
        self.ghost = Ghost(model)
        self.trace_a, self.trace_b = Trace(), Trace()

    def add_points(self, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Extends both traces with the current (x, y) of TWR-A and TWR-B."""
        self.trace_a.add(float(posture_a[0]), float(posture_a[1]))
        self.trace_b.add(float(posture_b[0]), float(posture_b[1]))

    def draw(self, scene: mujoco.MjvScene, posture_a: np.ndarray, posture_b: np.ndarray) -> None:
        """Appends the ghost at ``posture_b`` and the traces (ending at the current
        postures) to ``scene``, within its ``maxgeom``."""
        if self.show_ghost:
            self.ghost.draw(scene, posture_b)
        if self.show_traces:
            for trace, posture, rgba, z in (
                (self.trace_a, posture_a, _TRACE_A_RGBA, _TRACE_A_Z),
                (self.trace_b, posture_b, _TRACE_B_RGBA, _TRACE_B_Z),
            ):
                budget = (scene.maxgeom - scene.ngeom) // 2  # leave room for the other trace
                draw_trace(scene, trace, posture, rgba, z, self.line_width, budget)

"""The robots' paths on the floor: a polyline kept within a tolerance of the path and
bounded in vertices (:class:`Trace`), drawn as line geoms into a scene (:func:`draw_trace`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

SPACING = 0.02  # m, initial minimum distance between stored trace points
MAX_POINTS = 300  # points kept per trace; past that the trace is subsampled 2:1
TOLERANCE = 0.002  # m a trace may leave the path to save a vertex (a fraction of a pixel at 3 m)
RUN = 64  # points one segment may stand for (bounds the straightness check)


def _off_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    """Returns the distance of point p from the segment a-b, m."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - (ax + u * dx), py - (ay + u * dy))


class Trace:
    """A simplified polyline: vertices where the path bends, at most :data:`MAX_POINTS`.

    Points closer than the spacing (:data:`SPACING` at first) to the last vertex are
    skipped; a new point that keeps every point since the previous vertex within
    :data:`TOLERANCE` of the straight line replaces the last vertex instead of adding
    one, so a straight run is one segment and a turn a few (each segment is a geom to
    render).
    """

    def __init__(self) -> None:
        self.points: list[tuple[float, float]] = []
        self._spacing = SPACING
        self._run: list[tuple[float, float]] = []  # points since the previous vertex

    def add(self, x: float, y: float) -> None:
        """Extends the path to (x, y) m."""
        points = self.points
        if points:
            px, py = points[-1]
            if math.hypot(x - px, y - py) < self._spacing:
                return
        if len(points) >= 2 and len(self._run) < RUN:
            ax, ay = points[-2]
            run = self._run
            if all(_off_segment(qx, qy, ax, ay, x, y) < TOLERANCE for qx, qy in run):
                points[-1] = (x, y)  # still straight: extend the last segment
                run.append((x, y))
                return
        self._run = [(x, y)]
        points.append((x, y))
        if len(self.points) > MAX_POINTS:
            # Subsample the whole path 2:1 (keeping its end) and coarsen new points
            # alike, so the full path stays drawn within a fixed geom budget.
            self.points = self.points[::-1][::2][::-1]
            self._spacing *= 2.0


def draw_trace(
    scene: mujoco.MjvScene,
    trace: Trace,
    current: np.ndarray,
    rgba: tuple[float, ...],
    z: float,
    width: float,
    budget: int,
) -> None:
    """Appends ``trace``, ending at the ``current`` posture, to ``scene`` as line geoms
    ``width`` pixels wide at height ``z`` m, in at most ``budget`` geoms (the path
    subsampled to fit)."""
    points = [*trace.points, (float(current[0]), float(current[1]))]
    if len(points) < 2 or budget < 1:
        return
    step = max(1, math.ceil((len(points) - 1) / budget))
    points = points[::-step][::-1]
    color = np.array(rgba, dtype=np.float32)
    zero3, eye9 = np.zeros(3), np.eye(3).ravel()
    # Hundreds of segments a frame: the endpoint arrays are reused and the lookups hoisted.
    start, end = np.array([0.0, 0.0, z]), np.array([0.0, 0.0, z])
    line, decor = mujoco.mjtGeom.mjGEOM_LINE, mujoco.mjtCatBit.mjCAT_DECOR
    unknown = mujoco.mjtObj.mjOBJ_UNKNOWN
    geoms, n, n_max = scene.geoms, scene.ngeom, scene.maxgeom
    for (x0, y0), (x1, y1) in zip(points[:-1], points[1:], strict=True):
        if n >= n_max:
            break
        geom = geoms[n]
        mujoco.mjv_initGeom(geom, line, zero3, zero3, eye9, color)
        start[0], start[1], end[0], end[1] = x0, y0, x1, y1
        mujoco.mjv_connector(geom, line, width, start, end)
        geom.category = decor
        geom.objtype, geom.objid = unknown, -1  # the slot may hold an old geom's
        geom.segid = n  # as mjv_updateScene numbers its geoms (segmentation)
        n += 1
    scene.ngeom = n

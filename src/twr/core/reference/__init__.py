"""The reference robot TWR-B: a trajectory known at every time, past and future.

Three kinds, one interface (``state``, ``velocity``, ``acceleration``, ``distance``,
``pieces``; :class:`twr.control.observation.ReferenceView`):

- :class:`Reference` (:mod:`.segments`): pieces of constant yaw rate whose speed is
  constant or ramps linearly, integrated in closed form; the named shapes (line, circle,
  figure-eight) and waypoint paths (:mod:`.waypoints`) are built of these;
- :class:`SampledTrajectory` (:mod:`.sampled`): a recorded or planned trajectory of
  (t, x, y[, psi]) samples, through smoothing splines.

None of them is ever integrated numerically or touched by the physics.
"""

from twr.core.reference.segments import (
    PERIODIC_SHAPES,
    SHAPES,
    Reference,
    Segment,
    circle_segments,
    figure8_segments,
    line_segments,
)
from twr.core.reference.waypoints import waypoint_segments


def __getattr__(name: str):
    if name == "SampledTrajectory":
        from twr.core.reference.sampled import SampledTrajectory

        return SampledTrajectory
    raise AttributeError(f"module 'twr.core.reference' has no attribute {name!r}")

__all__ = [
    "PERIODIC_SHAPES", "SHAPES", "Reference", "Segment", "circle_segments",
    "figure8_segments", "line_segments", "waypoint_segments",
]  # fmt: skip

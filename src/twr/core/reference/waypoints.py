"""A waypoint path as reference segments: straight lines, rounded or turned-on-the-spot corners.

TWR-B drives the polyline through the waypoints, starting and ending at rest:

- ``corner_radius > 0``: each corner is a circular arc of that radius tangent to both
  lines, driven at the cruise ``speed`` (yaw rate ``speed / radius``). The speed ramps
  from rest at ``accel`` on the first straight and back to rest on the last; where
  those straights are too short for it, the cruise speed is lowered to what they allow.
- ``corner_radius = 0``: on each line the speed ramps up at ``accel`` to ``speed`` (or as
  far as the line allows) and back down to rest at its end; at each corner TWR-B turns on
  the spot at ``turn_rate``.

Every piece is a :class:`twr.core.reference.segments.Segment` (constant yaw rate, speed
constant or ramping), so the path is integrated in closed form like any other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from twr.core.kinematics import Posture, wrap_angle
from twr.core.reference.segments import Segment

_STRAIGHT = 1e-12  # rad: a corner turning less than this is no corner
_U_TURN = math.pi - 1e-6  # rad: a corner this sharp has no tangent arc


def _ramp_segments(length: float, speed: float, accel: float) -> list[Segment]:
    """Returns rest-to-rest segments along a straight of ``length`` m: up at ``accel`` to
    ``speed`` (or as fast as the length allows), on, and down to rest."""
    peak = min(speed, math.sqrt(accel * length))
    ramp_t, ramp_d = peak / accel, peak * peak / (2.0 * accel)
    out = [Segment(ramp_t, 0.0, 0.0, v_end=peak)]
    cruise = length - 2.0 * ramp_d
    if cruise > 0.0:
        out.append(Segment(cruise / peak, peak, 0.0))
    out.append(Segment(ramp_t, peak, 0.0, v_end=0.0))
    return out


def waypoint_segments(
    points: Sequence[Sequence[float]],
    *,
    speed: float,
    corner_radius: float,
    accel: float,
    turn_rate: float,
    wait: float = 0.0,
) -> tuple[Posture, tuple[Segment, ...]]:
    """Returns (the start posture, the segments) of TWR-B driving through ``points``.

    Parameters
    ----------
    points
        The waypoints ``[x m, y m]``, at least two; consecutive ones distinct.
    speed
        Cruise speed, m/s (> 0).
    corner_radius
        Radius of the corner arcs, m; 0 stops at each corner and turns on the spot.
    accel
        Acceleration of the speed ramps, m/s^2 (> 0).
    turn_rate
        Yaw rate of a turn on the spot, rad/s (> 0; with ``corner_radius = 0``).
    wait
        Time TWR-B stands at the first waypoint before it drives, s (>= 0).

    Raises
    ------
    ValueError
        A message naming the waypoint (0-based) whose geometry cannot be driven.
    """
    pts = [(float(p[0]), float(p[1])) for p in points]
    if len(pts) < 2:
        raise ValueError(f"needs at least 2 waypoints, got {len(pts)}")
    lengths, headings = [], []
    for i in range(len(pts) - 1):
        dx, dy = pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]
        length = math.hypot(dx, dy)
        if length == 0.0:
            raise ValueError(f"waypoint {i + 1} repeats waypoint {i}")
        lengths.append(length)
        headings.append(math.atan2(dy, dx))
    turns = [wrap_angle(headings[i] - headings[i - 1]) for i in range(1, len(headings))]
    start = (pts[0][0], pts[0][1], headings[0])
    rest = (Segment(wait, 0.0, 0.0),) if wait > 0.0 else ()
    if corner_radius == 0.0:
        segments: list[Segment] = list(rest)
        for i, length in enumerate(lengths):
            if i > 0 and abs(turns[i - 1]) > _STRAIGHT:
                turn = turns[i - 1]
                segments.append(Segment(abs(turn) / turn_rate, 0.0, math.copysign(turn_rate, turn)))
            segments.extend(_ramp_segments(length, speed, accel))
        return start, tuple(segments)
    return start, rest + _rounded(lengths, turns, speed, corner_radius, accel)


def _rounded(
    lengths: list[float], turns: list[float], speed: float, radius: float, accel: float
) -> tuple[Segment, ...]:
    """Returns the segments of a path with arcs of ``radius`` at its corners."""
    cuts = [0.0]  # tangent length of the arc at each corner, 0 at the ends
    for i, turn in enumerate(turns):
        if abs(turn) > _U_TURN:
            raise ValueError(
                f"waypoint {i + 1} turns back on itself: an arc cannot round it (corner_radius = 0)"
            )
        cuts.append(radius * math.tan(0.5 * abs(turn)))
    cuts.append(0.0)
    straights = []
    for i, length in enumerate(lengths):
        straight = length - cuts[i] - cuts[i + 1]
        if straight < -1e-9 * length:
            raise ValueError(
                f"corner_radius {radius:g} m does not fit between waypoints {i} and {i + 1} "
                f"({length:.3g} m apart)"
            )
        straights.append(max(straight, 0.0))
    # The ramps from and to rest happen on the first and last straights.
    ends = (straights[0], straights[-1]) if len(straights) > 1 else (0.5 * straights[0],) * 2
    cruise = min(speed, math.sqrt(2.0 * accel * min(ends)))
    if cruise <= 0.0:
        raise ValueError("the first and last straights leave no room to start and stop")
    ramp_t, ramp_d = cruise / accel, cruise * cruise / (2.0 * accel)
    segments = [Segment(ramp_t, 0.0, 0.0, v_end=cruise)]
    for i, straight in enumerate(straights):
        rest = straight - (ramp_d if i == 0 else 0.0) - (ramp_d if i == len(straights) - 1 else 0.0)
        if rest > 1e-12:
            segments.append(Segment(rest / cruise, cruise, 0.0))
        if i < len(turns) and abs(turns[i]) > _STRAIGHT:
            arc = radius * abs(turns[i])
            segments.append(Segment(arc / cruise, cruise, math.copysign(cruise / radius, turns[i])))
    segments.append(Segment(ramp_t, cruise, 0.0, v_end=0.0))
    return tuple(segments)

"""Whether TWR-A can reach TWR-B at all within a run, from its start.

A robot whose speed is at most ``v_max`` and whose acceleration is at most ``a`` covers,
from a start speed ``s_0``, at most

.. math::

    D(t) = s_0 t + \\tfrac12 a t^2 \\quad (t < t_v), \\qquad
    D(t) = D(t_v) + v_{\\max} (t - t_v), \\qquad t_v = (v_{\\max} - s_0) / a,

in any direction, turning for free. If TWR-B stays farther from TWR-A's start than
``D(t)`` at every time of the run, no law can bring the robots together before it ends:
the run cannot converge, whatever the controller. The bound is never pessimistic, so a
warning from it is never false.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from twr.control.observation import ReferenceView


def reach_distance(t: float, start_speed: float, v_max: float, accel: float) -> float:
    """Returns D(t), m: the farthest a robot limited to ``v_max`` m/s and ``accel`` m/s^2
    can be from its start ``t`` s after leaving it at ``start_speed`` m/s."""
    s0 = min(abs(start_speed), v_max)
    if not math.isfinite(accel):
        return v_max * t
    ramp = (v_max - s0) / accel if accel > 0.0 else math.inf
    if t <= ramp:
        return s0 * t + 0.5 * accel * t * t
    return s0 * ramp + 0.5 * accel * ramp * ramp + v_max * (t - ramp)


def closest_shortfall(
    reference: ReferenceView,
    start: Sequence[float],
    start_speed: float,
    times: Sequence[float],
    *,
    v_max: float,
    accel: float,
) -> tuple[float, float]:
    """Returns (the least distance, m, by which TWR-B stays out of reach over ``times``,
    the time of it, s); a distance <= 0 means TWR-A can be at TWR-B at that time."""
    best, when = math.inf, 0.0
    x0, y0 = float(start[0]), float(start[1])
    for t in times:
        xb, yb = reference.state(t)[:2]
        short = math.hypot(xb - x0, yb - y0) - reach_distance(t, start_speed, v_max, accel)
        if short < best:
            best, when = short, float(t)
            if best <= 0.0:
                break
    return best, when


def speed_step_bound(reference: ReferenceView, duration: float, accel: float) -> float:
    """Returns dv^2 / (8 a), m, for the largest speed step dv of ``reference`` within the
    first ``duration`` s: the least along-track error a robot whose acceleration is at most
    ``accel`` m/s^2 can keep through that step, even knowing it is coming (it ramps at
    ``accel`` centred on the step, ahead and then behind by this much); 0 without steps."""
    steps = reference.speed_steps(0.0, duration)
    return max((abs(dv) for _, dv in steps), default=0.0) ** 2 / (8.0 * accel)

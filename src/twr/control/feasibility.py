"""Whether a reference is one the robot can follow: its speed, yaw rate, rollover and
speed changes against the robot's :class:`~twr.control.limits.CommandLimits`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

from twr.control.limits import CommandLimits


class _Segment(Protocol):
    duration: float
    v: float
    w: float


def reference_violations(
    segments: Sequence[_Segment], duration: float, limits: CommandLimits, *, periodic: bool = False
) -> list[str]:
    """Returns what of a piecewise-constant reference the robot cannot follow, one line each.

    A reference is feasible when, over the first ``duration`` s, every segment keeps
    |v| <= v_max, |w| <= w_max and |v w| <= the rollover limit, and every speed change
    Δv can be made at the lean-limited acceleration before the next change:
    |Δv| / accel_max <= the duration of the segment it leads into (the last one is
    taken to last to the end). ``segments`` are :class:`twr.core.reference.Segment`.
    """
    found: list[str] = []
    t, i, previous = 0.0, 0, None
    n = len(segments)
    while t < duration and i < (10 * n + 1000 if periodic else n):
        seg = segments[i % n]
        last = not periodic and i == n - 1
        length = duration - t if last else seg.duration
        where = f"at {t:g} s"
        if abs(seg.v) > limits.v_max:
            found.append(f"{where}: speed {abs(seg.v):g} m/s beyond v_max {limits.v_max:g} m/s")
        if abs(seg.w) > limits.w_max:
            found.append(f"{where}: yaw rate {abs(seg.w):g} rad/s beyond w_max {limits.w_max:g}")
        if abs(seg.v * seg.w) > limits.lateral_accel_max:
            found.append(
                f"{where}: lateral acceleration {abs(seg.v * seg.w):.3g} m/s^2 beyond the "
                f"rollover limit {limits.lateral_accel_max:.3g} m/s^2"
            )
        if previous is not None and math.isfinite(limits.accel_max):
            dv = abs(seg.v - previous)
            if dv / limits.accel_max > length:
                found.append(
                    f"{where}: a speed change of {dv:g} m/s needs {dv / limits.accel_max:.2g} s "
                    f"at the lean-limited {limits.accel_max:.3g} m/s^2, the segment lasts "
                    f"{length:g} s"
                )
        previous = seg.v
        t += seg.duration if not last else length
        i += 1
    return found

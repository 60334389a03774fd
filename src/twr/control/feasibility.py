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

    @property
    def end_speed(self) -> float: ...

    @property
    def accel(self) -> float: ...


class _Pieces(Protocol):
    def pieces(self, duration: float) -> Sequence[tuple[float, _Segment]]: ...


def reference_violations(reference: _Pieces, duration: float, limits: CommandLimits) -> list[str]:
    """Returns what of a reference the robot cannot follow, one line each.

    The reference is read as the pieces of its first ``duration`` s (``reference.pieces``:
    (start time s, :class:`twr.core.reference.Segment`), each of constant yaw rate, its
    speed constant or ramping). It is feasible when every piece keeps |v| <= v_max,
    |w| <= w_max and |v w| <= the rollover limit at both its ends (the speed is linear in
    between), ramps at no more than the lean-limited acceleration, and every speed step
    Δv between pieces can be made at that acceleration before the next piece ends:
    |Δv| / accel_max <= the duration of the piece it leads into.

    Consecutive pieces that break a limit in the same way make one line, from the first
    one's start to the last one's end, with the worst value among them.
    """
    found: list[list] = []  # [kind, start s, end s, worst, text, pieces]

    def flag(kind: str, start: float, end: float, worst: float, text: str) -> None:
        last = found[-1] if found else None
        if last is not None and last[0] == kind and math.isclose(last[2], start, abs_tol=1e-9):
            last[2], last[5] = end, last[5] + 1
            if worst > last[3]:
                last[3], last[4] = worst, text
            return
        found.append([kind, start, end, worst, text, 1])

    accel_max, previous = limits.accel_max, None
    for t, seg in reference.pieces(duration):
        end = t + seg.duration
        speed = max(abs(seg.v), abs(seg.end_speed))
        if speed > limits.v_max:
            text = f"speed {speed:g} m/s beyond v_max {limits.v_max:g} m/s"
            flag("v", t, end, speed, text)
        if abs(seg.w) > limits.w_max:
            text = f"yaw rate {abs(seg.w):g} rad/s beyond w_max {limits.w_max:g}"
            flag("w", t, end, abs(seg.w), text)
        lateral = speed * abs(seg.w)
        if lateral > limits.lateral_accel_max:
            text = (
                f"lateral acceleration {lateral:.3g} m/s^2 beyond the rollover limit "
                f"{limits.lateral_accel_max:.3g} m/s^2"
            )
            flag("rollover", t, end, lateral, text)
        if math.isfinite(accel_max) and abs(seg.accel) > accel_max:
            text = (
                f"an acceleration of {abs(seg.accel):.3g} m/s^2 beyond the lean-limited "
                f"{accel_max:.3g} m/s^2"
            )
            flag("ramp", t, end, abs(seg.accel), text)
        dv = abs(seg.v - previous) if previous is not None else 0.0
        if math.isfinite(accel_max) and dv / accel_max > seg.duration:
            text = (
                f"a speed change of {dv:g} m/s needs {dv / accel_max:.2g} s at the "
                f"lean-limited {accel_max:.3g} m/s^2, the segment lasts {seg.duration:g} s"
            )
            flag("step", t, t, dv, text)
        previous = seg.end_speed
    return [
        (f"at {start:g} s: " if count == 1 else f"from {start:g} s to {end:g} s: ") + text
        for _, start, end, _, text, count in found
    ]

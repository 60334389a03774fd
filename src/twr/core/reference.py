"""The reference robot TWR-B: a unicycle (eq. 3) driven by piecewise-constant (v, w).

Every trajectory, whether given as segments or as a named shape, is a list of
constant-velocity segments, so TWR-B's posture is known in closed form at any
time (circular arcs and straight lines, :func:`twr.core.kinematics.unicycle_advance`):
it is never integrated numerically and never touched by the physics.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from twr.core.kinematics import Array, unicycle_advance, wrap_angle


@dataclass(frozen=True)
class Segment:
    """A piece of constant velocity: ``duration`` in s, ``v`` in m/s, ``w`` in rad/s."""

    duration: float
    v: float
    w: float


def line_segments(*, v: float) -> tuple[Segment, ...]:
    """Returns a straight run at ``v`` m/s (one segment, which holds)."""
    return (Segment(1.0, v, 0.0),)


def circle_segments(*, v: float, radius: float, direction: str = "left") -> tuple[Segment, ...]:
    """Returns a circle of ``radius`` m at ``v`` m/s, turning ``direction`` (left = CCW)."""
    sign = 1.0 if direction == "left" else -1.0
    return (Segment(2.0 * math.pi * radius / abs(v), v, sign * abs(v) / radius),)


def figure8_segments(*, v: float, radius: float) -> tuple[Segment, ...]:
    """Returns one period of a figure-eight: a full left circle, then a full right one.

    The two lobes of ``radius`` m touch at the start posture, where the path
    crosses itself; the yaw rate steps from +v/r to -v/r there. Use it with
    ``periodic=True``.
    """
    lobe = 2.0 * math.pi * radius / abs(v)
    w = abs(v) / radius
    return (Segment(lobe, v, w), Segment(lobe, v, -w))


SHAPES = {"line": line_segments, "circle": circle_segments, "figure8": figure8_segments}
"""Named trajectory shapes, each a function returning segments."""

PERIODIC_SHAPES = ("figure8",)
"""Shapes whose segments repeat, rather than the last one holding."""


class Reference:
    """Posture and velocity of TWR-B at any time, from a start posture and segments.

    Parameters
    ----------
    start
        Initial posture ``(x m, y m, psi rad)``.
    segments
        Constant ``(v, w)`` pieces in order. Past the last one, the last holds,
        or, if ``periodic``, the whole list repeats from the posture reached.
    """

    def __init__(self, start: Sequence[float], segments: Sequence[Segment], periodic: bool = False):
        if not segments:
            raise ValueError("a reference needs at least one segment")
        self.start = np.asarray(start, dtype=float)
        self.segments = tuple(segments)
        self.periodic = periodic
        durations = [s.duration for s in self.segments]
        self.period = float(sum(durations))
        self._t0 = [0.0]
        for d in durations[:-1]:
            self._t0.append(self._t0[-1] + d)
        self._vw = [(s.v, s.w) for s in self.segments]
        # Signed distance travelled (the integral of v) and its integral, at segment starts.
        self._d0, self._e0 = [0.0], [0.0]
        for seg in self.segments[:-1]:
            self._e0.append(
                self._e0[-1] + self._d0[-1] * seg.duration + 0.5 * seg.v * seg.duration**2
            )
            self._d0.append(self._d0[-1] + seg.v * seg.duration)
        last = self.segments[-1]
        self._period_distance = self._d0[-1] + last.v * last.duration
        self._period_integral = (
            self._e0[-1] + self._d0[-1] * last.duration + 0.5 * last.v * last.duration**2
        )
        postures = [tuple(float(p) for p in start)]
        for seg in self.segments:
            postures.append(unicycle_advance(postures[-1], seg.v, seg.w, seg.duration))
        self._p0 = np.array(postures[:-1])
        # Posture change over one period, applied as a rigid motion for periodic references.
        self._period_end = np.array(postures[-1])
        self._cycle_starts: tuple[int, list] = (0, self._p0.tolist())

    def _starts(self, cycles: int) -> list:
        """Returns the segment start postures of cycle ``cycles`` (0 is the first), cached."""
        if self._cycle_starts[0] != cycles:
            shifted = _repeat_start(self.start, self._period_end, cycles, self._p0)
            self._cycle_starts = (cycles, shifted.tolist())
        return self._cycle_starts[1]

    def _locate(self, t: float) -> tuple[int, float, list]:
        """Returns the segment index, time into it, and its start posture at time ``t``."""
        cycles = 0
        if self.periodic and t >= self.period:
            cycles, t = divmod(t, self.period)
        i = max(0, bisect.bisect_right(self._t0, t) - 1)
        return i, t - self._t0[i], self._starts(int(cycles))[i]

    def velocity(self, t: float) -> tuple[float, float]:
        """Returns ``(v_b, w_b)`` at time ``t`` s."""
        i, _, _ = self._locate(t)
        return self._vw[i]

    def posture(self, t: float) -> Array:
        """Returns TWR-B's posture ``(x, y, psi)`` at time ``t`` s, heading wrapped."""
        return np.array(self.state(t)[:3])

    def state(self, t: float) -> tuple[float, float, float, float, float]:
        """Returns ``(x m, y m, psi rad, v_b m/s, w_b rad/s)`` at time ``t`` s, heading wrapped."""
        i, tau, start = self._locate(t)
        v, w = self._vw[i]
        x, y, psi = unicycle_advance(start, v, w, tau)
        return x, y, wrap_angle(psi), v, w

    def distance(self, t: float) -> tuple[float, float]:
        """Returns the signed distance TWR-B has travelled by time ``t`` s (the integral of
        v_b, m) and that distance's own integral from 0 to ``t`` (m s).

        Before 0 the first segment's velocity is taken to have held, so windows that
        reach back before the start are defined.
        """
        if t < 0.0:
            v = self._vw[0][0]
            return v * t, 0.5 * v * t * t
        cycles = 0
        if self.periodic and t >= self.period:
            cycles, t = divmod(t, self.period)
        i = max(0, bisect.bisect_right(self._t0, t) - 1)
        tau, v = t - self._t0[i], self._vw[i][0]
        d = self._d0[i] + v * tau
        e = self._e0[i] + self._d0[i] * tau + 0.5 * v * tau * tau
        if cycles:
            # Each earlier cycle adds its own integral plus the distance already done then.
            c, period = float(cycles), self.period
            d_p, e_p = self._period_distance, self._period_integral
            e += c * e_p + d_p * period * c * (c - 1.0) / 2.0 + c * d_p * t
            d += c * d_p
        return d, e


def _repeat_start(start: Array, end: Array, cycles: int, p0: Array) -> Array:
    """Returns the segment start postures after ``cycles`` repetitions of a periodic path.

    One period moves the robot by the rigid motion taking ``start`` to ``end``;
    ``cycles`` periods compose it ``cycles`` times, in closed form per cycle.
    """
    shifted = p0.copy()
    for _ in range(cycles):
        dpsi = end[2] - start[2]
        c, s = np.cos(dpsi), np.sin(dpsi)
        rel = shifted[:, :2] - start[:2]
        shifted[:, 0] = end[0] + c * rel[:, 0] - s * rel[:, 1]
        shifted[:, 1] = end[1] + s * rel[:, 0] + c * rel[:, 1]
        shifted[:, 2] = shifted[:, 2] + dpsi
    return shifted

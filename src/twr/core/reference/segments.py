"""TWR-B driven by segments: a constant yaw rate each, the speed constant or ramping linearly.

A segment of ``duration`` s starts at speed ``v`` m/s and ends at ``v_end`` (the same, by
default), turning at ``w`` rad/s throughout: its acceleration is ``(v_end - v) /
duration``. The unicycle (eq. 3) driven so is integrated in closed form, segment by
segment (circular arcs and straight lines at constant speed,
:func:`twr.core.kinematics.unicycle_advance`; the integrals of ``(v_0 + a s) (cos, sin)(
psi_0 + w s)`` with a ramp, :func:`ramp_advance`), so TWR-B's posture is known exactly at
any time.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from twr.core.kinematics import Array, Posture, unicycle_advance, wrap_angle


@dataclass(frozen=True)
class Segment:
    """A piece of the reference: ``duration`` s at yaw rate ``w`` rad/s, the speed going
    linearly from ``v`` to ``v_end`` m/s (``v_end`` None: constant ``v``)."""

    duration: float
    v: float
    w: float
    v_end: float | None = field(default=None)

    @property
    def end_speed(self) -> float:
        """Returns the speed at the segment's end, m/s."""
        return self.v if self.v_end is None else self.v_end

    @property
    def accel(self) -> float:
        """Returns the segment's constant acceleration, m/s^2."""
        return 0.0 if self.v_end is None else (self.v_end - self.v) / self.duration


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

_SERIES = 1e-3  # |w tau| below which the ramp integrals use their Taylor series


def _ramp_integrals(theta: float) -> tuple[float, float, float, float]:
    """Returns (c0, c1, s0, s1): the integrals over u in [0, 1] of cos(theta u), u cos(theta u),
    sin(theta u) and u sin(theta u)."""
    if abs(theta) < _SERIES:
        t2 = theta * theta
        return (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            0.5 - t2 / 8.0 + t2 * t2 / 144.0,
            theta * (0.5 - t2 / 24.0 + t2 * t2 / 720.0),
            theta * (1.0 / 3.0 - t2 / 30.0 + t2 * t2 / 840.0),
        )
    s, c = math.sin(theta), math.cos(theta)
    t2 = theta * theta
    return s / theta, (theta * s + c - 1.0) / t2, (1.0 - c) / theta, (s - theta * c) / t2


def ramp_advance(posture: Sequence[float], v: float, a: float, w: float, tau: float) -> Posture:
    """Returns the posture after ``tau`` s from ``posture`` at speed ``v + a s`` m/s and yaw
    rate ``w`` rad/s (``psi`` not wrapped):

    .. math::
        x_1 = x_0 + \\int_0^\\tau (v + a s) \\cos(\\psi_0 + w s)\\,ds

    and the same with ``sin`` for ``y``, in closed form (a series for small ``w tau``).
    """
    if a == 0.0:
        return unicycle_advance(posture, v, w, tau)
    x, y, psi = posture
    c0, c1, s0, s1 = _ramp_integrals(w * tau)
    forward = tau * (v * c0 + a * tau * c1)  # along the start heading
    left = tau * (v * s0 + a * tau * s1)
    c, s = math.cos(psi), math.sin(psi)
    return x + c * forward - s * left, y + s * forward + c * left, psi + w * tau


class Reference:
    """Posture and velocity of TWR-B at any time, from a start posture and segments.

    Parameters
    ----------
    start
        Initial posture ``(x m, y m, psi rad)``.
    segments
        The pieces in order. Past the last one, its end speed and yaw rate hold, or, if
        ``periodic``, the whole list repeats from the posture reached.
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
        # (v at the start, acceleration, w) of each segment.
        self._vaw = [(s.v, s.accel, s.w) for s in self.segments]
        # Signed distance travelled (the integral of v) and its integral, at segment starts.
        self._d0, self._e0 = [0.0], [0.0]
        for seg in self.segments[:-1]:
            d, e = _travel(self._d0[-1], self._e0[-1], seg.v, seg.accel, seg.duration)
            self._d0.append(d)
            self._e0.append(e)
        last = self.segments[-1]
        self._period_distance, self._period_integral = _travel(
            self._d0[-1], self._e0[-1], last.v, last.accel, last.duration
        )
        postures = [tuple(float(p) for p in start)]
        for seg in self.segments:
            postures.append(ramp_advance(postures[-1], seg.v, seg.accel, seg.w, seg.duration))
        self._p0 = np.array(postures[:-1])
        # Posture change over one period, applied as a rigid motion for periodic references.
        self._period_end = np.array(postures[-1])
        self._end_posture = postures[-1]
        self._cycle_starts: tuple[int, list] = (0, self._p0.tolist())
        # The speed steps within a period, (times, changes): at segment starts, and for a
        # periodic reference at 0 (from the last segment's end, one period earlier).
        ends = [s.end_speed for s in self.segments]
        steps = [(t, s.v - before) for t, s, before in zip(
            self._t0, self.segments, ends[-1:] + ends[:-1], strict=True
        ) if (t > 0.0 or periodic) and s.v != before]  # fmt: skip
        self._steps = ([t for t, _ in steps], [dv for _, dv in steps])
        # The acceleration steps within a period, from none before 0 (the first speed
        # holds there), and the one back to none past the end of a reference that holds.
        accels = [s.accel for s in self.segments]
        before = [accels[-1] if periodic else 0.0] + accels[:-1]
        jumps = [(t, a - b) for t, a, b in zip(self._t0, accels, before, strict=True) if a != b]
        if not periodic and accels[-1] != 0.0:
            jumps.append((self.period, -accels[-1]))
        self._accel_steps = (np.array([t for t, _ in jumps]), np.array([da for _, da in jumps]))

    def _starts(self, cycles: int) -> list:
        """Returns the segment start postures of cycle ``cycles`` (0 is the first), cached."""
        if self._cycle_starts[0] != cycles:
            shifted = _repeat_start(self.start, self._period_end, cycles, self._p0)
            self._cycle_starts = (cycles, shifted.tolist())
        return self._cycle_starts[1]

    def _locate(self, t: float) -> tuple[int, float, list]:
        """Returns the segment index, the time into it, and its start posture at time ``t``."""
        cycles = 0
        if self.periodic and t >= self.period:
            cycles, t = divmod(t, self.period)
        i = max(0, bisect.bisect_right(self._t0, t) - 1)
        return i, t - self._t0[i], self._starts(int(cycles))[i]

    def _piece(self, t: float) -> tuple[float, float, float, float, list]:
        """Returns (v at the piece's start, a, w, time into it, start posture) at time ``t``.

        Past the end of a non-periodic reference whose last segment ramps, the end speed
        holds: a piece of constant speed from the end posture.
        """
        i, tau, start = self._locate(t)
        v, a, w = self._vaw[i]
        if a != 0.0 and not self.periodic and i == len(self.segments) - 1:
            seg = self.segments[i]
            if tau > seg.duration:
                return seg.end_speed, 0.0, w, tau - seg.duration, list(self._end_posture)
        return v, a, w, tau, start

    def velocity(self, t: float) -> tuple[float, float]:
        """Returns ``(v_b, w_b)`` at time ``t`` s."""
        v, a, w, tau, _ = self._piece(t)
        return (v + a * tau if a != 0.0 else v), w

    def acceleration(self, t: float) -> float:
        """Returns TWR-B's forward acceleration at time ``t`` s, m/s^2 (0 at speed steps)."""
        return self._piece(t)[1]

    def posture(self, t: float) -> Array:
        """Returns TWR-B's posture ``(x, y, psi)`` at time ``t`` s, heading wrapped."""
        return np.array(self.state(t)[:3])

    def state(self, t: float) -> tuple[float, float, float, float, float]:
        """Returns ``(x m, y m, psi rad, v_b m/s, w_b rad/s)`` at time ``t`` s, heading wrapped."""
        v, a, w, tau, start = self._piece(t)
        x, y, psi = ramp_advance(start, v, a, w, tau)
        return x, y, wrap_angle(psi), (v + a * tau if a != 0.0 else v), w

    def pieces(self, duration: float) -> list[tuple[float, Segment]]:
        """Returns the (start time s, segment) pieces the first ``duration`` s are made of;
        the last lasts to ``duration`` (what the feasibility check reads)."""
        out: list[tuple[float, Segment]] = []
        t, i, n = 0.0, 0, len(self.segments)
        while t < duration:
            seg = self.segments[i % n]
            last = not self.periodic and i == n - 1
            if last:
                held = Segment(max(duration - t, 0.0), seg.v, seg.w, seg.v_end)
                out.append((t, held if seg.v_end is None else seg))
                if seg.v_end is not None and t + seg.duration < duration:
                    rest = duration - t - seg.duration
                    out.append((t + seg.duration, Segment(rest, seg.end_speed, seg.w)))
                break
            out.append((t, seg))
            t += seg.duration
            i += 1
        return out

    def speed_steps(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """Returns the steps of the speed in ``[t0, t1)`` s, as (time s, change m/s) in time
        order: where a segment starts at another speed than the one before it ended (a
        periodic reference's first one too, at each repetition; none at 0, and none past
        the end of a reference that holds its last speed)."""
        times, changes = self._steps
        if not self.periodic:
            lo, hi = bisect.bisect_left(times, t0), bisect.bisect_left(times, t1)
            return list(zip(times[lo:hi], changes[lo:hi], strict=True))
        out = []
        period = self.period
        for c in range(max(0, math.floor(t0 / period)), max(0, math.floor(t1 / period)) + 1):
            base = c * period
            lo = bisect.bisect_left(times, t0 - base)
            hi = bisect.bisect_left(times, t1 - base)
            out.extend((base + t, dv) for t, dv in zip(times[lo:hi], changes[lo:hi], strict=True)
                       if c > 0 or t > 0.0)  # fmt: skip
        return out

    def largest_speed_step(self) -> float:
        """Returns the largest |change| of :meth:`speed_steps` at any time, m/s (0: none)."""
        return max((abs(dv) for dv in self._steps[1]), default=0.0)

    def acceleration_steps(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Returns the steps of the acceleration in ``[t0, t1)`` s, as (times s, changes
        m/s^2) in time order: at segment starts, from none before 0, and back to none at
        the end of a reference that holds its last speed.

        With :meth:`acceleration` and the speed steps they describe the speed in full:
        piecewise linear, its acceleration piecewise constant.
        """
        times, changes = self._accel_steps
        if not self.periodic:
            lo, hi = np.searchsorted(times, [t0, t1])
            return times[lo:hi], changes[lo:hi]
        period = self.period
        out_t, out_a = [], []
        for c in range(max(0, math.floor(t0 / period)), max(0, math.floor(t1 / period)) + 1):
            base = c * period
            lo, hi = np.searchsorted(times, [t0 - base, t1 - base])
            cycle_t, cycle_a = base + times[lo:hi], changes[lo:hi]
            if c == 0:  # at 0 the step is from none, not from the last segment's
                cycle_t, cycle_a = cycle_t[cycle_t > 0.0], cycle_a[cycle_t > 0.0]
                first = self.segments[0].accel
                if first != 0.0 and t0 <= 0.0 < t1:
                    cycle_t, cycle_a = np.append(0.0, cycle_t), np.append(first, cycle_a)
            out_t.append(cycle_t)
            out_a.append(cycle_a)
        return np.concatenate(out_t), np.concatenate(out_a)

    def distance(self, t: float) -> tuple[float, float]:
        """Returns the signed distance TWR-B has travelled by time ``t`` s (the integral of
        v_b, m) and that distance's own integral from 0 to ``t`` (m s).

        Before 0 the first segment's starting speed is taken to have held, so windows that
        reach back before the start are defined.
        """
        if t < 0.0:
            v = self._vaw[0][0]
            return v * t, 0.5 * v * t * t
        cycles = 0
        if self.periodic and t >= self.period:
            cycles, t = divmod(t, self.period)
        i = max(0, bisect.bisect_right(self._t0, t) - 1)
        tau = t - self._t0[i]
        v, a, _ = self._vaw[i]
        seg = self.segments[i]
        if a != 0.0 and not self.periodic and i == len(self.segments) - 1 and tau > seg.duration:
            d, e = _travel(self._d0[i], self._e0[i], v, a, seg.duration)
            d, e = _travel(d, e, seg.end_speed, 0.0, tau - seg.duration)
        else:
            d, e = _travel(self._d0[i], self._e0[i], v, a, tau)
        if cycles:
            # Each earlier cycle adds its own integral plus the distance already done then.
            c, period = float(cycles), self.period
            d_p, e_p = self._period_distance, self._period_integral
            e += c * e_p + d_p * period * c * (c - 1.0) / 2.0 + c * d_p * t
            d += c * d_p
        return d, e


def _travel(d: float, e: float, v: float, a: float, tau: float) -> tuple[float, float]:
    """Returns the distance and its integral after ``tau`` s at speed ``v + a s``, from
    ``d`` m and ``e`` m s."""
    if a == 0.0:
        return d + v * tau, e + d * tau + 0.5 * v * tau * tau
    return d + v * tau + 0.5 * a * tau * tau, e + d * tau + 0.5 * v * tau * tau + a * tau**3 / 6.0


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

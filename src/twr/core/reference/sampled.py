"""A recorded or planned trajectory: TWR-B through samples (t, x, y[, psi]), by smoothing splines.

The position samples are fitted by cubic smoothing splines (scipy's ``make_splrep``,
not-a-knot at the ends; ``smoothing`` is the RMS distance, m, the spline may keep from the
samples: 0 interpolates them, for clean planned trajectories; a recorded one's noise
level smooths it), and TWR-B's motion is the splines':

.. math::

    v_b = \\pm\\sqrt{\\dot x^2 + \\dot y^2}, \\qquad
    \\psi_b = \\operatorname{atan2}(\\dot y, \\dot x) \\ (+\\pi \\text{ reversing}), \\qquad
    \\omega_b = \\frac{\\dot x \\ddot y - \\dot y \\ddot x}{\\dot x^2 + \\dot y^2},
    \\qquad a_b = \\dot v_b .

With a ``psi`` column the heading is its spline's (unwrapped), ``omega_b`` its
derivative, and ``v_b`` is negative where the motion is against the heading. Without
one, TWR-B drives forward and, where it stands still, keeps the heading it had.
Time runs from the first sample (t = 0 there). Before it the first sample's state is
taken to have held; after the last, its speed and yaw rate hold.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twr.core.kinematics import Posture, unicycle_advance, wrap_angle
from twr.core.reference.segments import Segment

_MOVING = 1e-6  # m/s: below this speed the heading of a path without psi is held
_GRID_PER_SAMPLE = 10  # evaluation points per sample interval, for the integrals and checks


class SampledTrajectory:
    """TWR-B through timed samples, by smoothing splines (module docstring).

    Parameters
    ----------
    t, x, y
        Sample times (s, strictly increasing) and positions (m), at least 4.
    psi
        Headings (rad), or None to take them from the direction of motion.
    smoothing
        RMS distance (m for positions, rad for headings) the splines may keep from the
        samples; 0 interpolates.
    """

    def __init__(
        self,
        t: Sequence[float],
        x: Sequence[float],
        y: Sequence[float],
        psi: Sequence[float] | None = None,
        *,
        smoothing: float = 0.0,
    ):
        from scipy.interpolate import make_splrep

        t = np.asarray(t, dtype=float)
        if len(t) < 4 or np.any(np.diff(t) <= 0.0):
            raise ValueError("needs at least 4 samples at strictly increasing times")
        self._t0 = float(t[0])
        self.period = float(t[-1] - t[0])
        tt = t - t[0]
        s = len(tt) * float(smoothing) ** 2

        def spline(values):
            return make_splrep(tt, np.asarray(values, dtype=float), k=3, s=s)

        self._x, self._y = spline(x), spline(y)
        self._dx, self._dy = self._x.derivative(), self._y.derivative()
        self._ddx, self._ddy = self._dx.derivative(), self._dy.derivative()
        self._psi = None
        if psi is not None:
            self._psi = spline(np.unwrap(np.asarray(psi, dtype=float)))
            self._dpsi = self._psi.derivative()
        # A fine grid for what is read as integrals or as a whole: the distance, the held
        # headings, the pieces the feasibility check reads.
        n = max(2, (len(tt) - 1) * _GRID_PER_SAMPLE + 1)
        self._grid = np.linspace(0.0, self.period, n)
        v, heading, w, a = self._motion(self._grid)
        self._v, self._heading, self._w, self._a = v, heading, w, a
        steps = np.diff(self._grid)
        d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * steps)])
        e = np.concatenate([[0.0], np.cumsum(0.5 * (d[1:] + d[:-1]) * steps)])
        self._d, self._e = d, e
        # The speed as the pieces read it, linear between grid points: its acceleration
        # steps at each point, from none before the first sample and back to none after.
        chords = np.diff(v) / steps
        self._accel_steps = np.diff(np.concatenate([[0.0], chords, [0.0]]))
        end = self.state(self.period)
        self._end = (end[0], end[1], float(self._heading[-1]))
        self.start = np.array(self.state(0.0)[:3])

    def _motion(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns (v_b, the unwrapped heading, w_b, a_b) at the times ``t`` (in range)."""
        dx, dy, ddx, ddy = self._dx(t), self._dy(t), self._ddx(t), self._ddy(t)
        speed = np.hypot(dx, dy)
        moving = speed > _MOVING
        with np.errstate(invalid="ignore", divide="ignore"):
            along = np.where(moving, (dx * ddx + dy * ddy) / speed, 0.0)
            turn = np.where(moving, (dx * ddy - dy * ddx) / speed**2, 0.0)
        if self._psi is not None:
            heading = self._psi(t)
            sign = np.where(np.cos(np.arctan2(dy, dx) - heading) < 0.0, -1.0, 1.0)
            return sign * speed, heading, self._dpsi(t), sign * along
        heading = np.arctan2(dy, dx)
        if not moving.any():
            heading = np.zeros_like(t)
        else:
            idx = np.where(moving, np.arange(len(t)), -1)
            idx = np.maximum.accumulate(idx)
            idx[idx < 0] = int(np.argmax(moving))  # before the first motion: its heading
            heading = np.unwrap(heading[idx])
        return speed, heading, turn, along

    def _clamp(self, t: float) -> float:
        return min(max(t, 0.0), self.period)

    def state(self, t: float) -> tuple[float, float, float, float, float]:
        """Returns ``(x m, y m, psi rad, v_b m/s, w_b rad/s)`` at time ``t`` s, heading wrapped."""
        if t > self.period:
            v, w = self.velocity(t)
            x, y, psi = unicycle_advance(self._end, v, w, t - self.period)
            return x, y, wrap_angle(psi), v, w
        tc = np.array([self._clamp(t)])
        v, heading, w, _ = self._motion(tc)
        if self._psi is None and abs(v[0]) <= _MOVING:  # standing still: the held heading
            heading = np.interp(tc, self._grid, self._heading)
        return (float(self._x(tc[0])), float(self._y(tc[0])), float(wrap_angle(heading[0])),
                float(v[0]), float(w[0]))  # fmt: skip

    def posture(self, t: float) -> np.ndarray:
        """Returns TWR-B's posture ``(x, y, psi)`` at time ``t`` s, heading wrapped."""
        return np.array(self.state(t)[:3])

    def velocity(self, t: float) -> tuple[float, float]:
        """Returns ``(v_b, w_b)`` at time ``t`` s."""
        v, _, w, _ = self._motion(np.array([self._clamp(t)]))
        return float(v[0]), float(w[0])

    def acceleration(self, t: float) -> float:
        """Returns TWR-B's forward acceleration at time ``t`` s, m/s^2 (0 outside the samples)."""
        if not 0.0 <= t <= self.period:
            return 0.0
        return float(self._motion(np.array([t]))[3][0])

    def distance(self, t: float) -> tuple[float, float]:
        """Returns the signed distance travelled by ``t`` s (m) and its integral from 0 (m s)."""
        if t < 0.0:
            v = float(self._v[0])
            return v * t, 0.5 * v * t * t
        if t > self.period:
            v = float(self._v[-1])
            d_end, e_end = float(self._d[-1]), float(self._e[-1])
            tau = t - self.period
            return d_end + v * tau, e_end + d_end * tau + 0.5 * v * tau * tau
        return float(np.interp(t, self._grid, self._d)), float(np.interp(t, self._grid, self._e))

    def pieces(self, duration: float) -> list[tuple[float, Segment]]:
        """Returns the run's first ``duration`` s as (start time s, segment) pieces: the fine
        grid's intervals, each ramping between its ends' speeds at its mean yaw rate."""
        out = []
        g, v, w = self._grid, self._v, self._w
        for i in range(len(g) - 1):
            if g[i] >= duration:
                return out
            dt = float(g[i + 1] - g[i])
            out.append((float(g[i]), Segment(dt, float(v[i]), 0.5 * float(w[i] + w[i + 1]),
                                             v_end=float(v[i + 1]))))  # fmt: skip
        if self.period < duration:
            out.append((self.period, Segment(duration - self.period, float(v[-1]), float(w[-1]))))
        return out

    def speed_steps(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """Returns the steps of the speed in ``[t0, t1)`` s: none, the splines are smooth and
        the speed holds before the first sample and after the last."""
        return []

    def largest_speed_step(self) -> float:
        """Returns the largest |change| of :meth:`speed_steps`: 0, there are none."""
        return 0.0

    def acceleration_steps(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Returns the steps in ``[t0, t1)`` s of the acceleration of the speed as
        :meth:`pieces` has it (linear between the points of the fine grid), as (times s,
        changes m/s^2): at each grid point, from none before the first sample and back to
        none after the last."""
        lo, hi = np.searchsorted(self._grid, [t0, t1])
        return self._grid[lo:hi], self._accel_steps[lo:hi]

    @property
    def start_posture(self) -> Posture:
        """Returns the posture of the first sample, heading wrapped."""
        x, y, psi, _, _ = self.state(0.0)
        return x, y, psi

    def speed_range(self) -> tuple[float, float]:
        """Returns the least and largest |v_b| over the samples, m/s."""
        speed = np.abs(self._v)
        return float(speed.min()), float(speed.max())

    def __repr__(self) -> str:
        return f"SampledTrajectory({self.period:g} s)"


def jump_speeds(t: Sequence[float], x: Sequence[float], y: Sequence[float]) -> np.ndarray:
    """Returns the speed between consecutive samples, m/s (the straight chord over the time)."""
    t, x, y = (np.asarray(a, dtype=float) for a in (t, x, y))
    return np.hypot(np.diff(x), np.diff(y)) / np.diff(t)

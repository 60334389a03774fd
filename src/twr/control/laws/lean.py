r"""Lean: feedforward of a plan the balancing robot can follow, its lean started ahead.

The law is ``feedforward`` (:class:`~twr.control.laws.controllers.FeedforwardController`)
of a planned speed :math:`v_p`, with the plan's acceleration fed forward to the inner
loop (:class:`twr.sim.plant.Plant` ``advance``'s ``accel``). The plan is made of the
reference in two steps, each a closed form of the reference's pieces.

**The plan at the lean limit.** A speed step :math:`\Delta v` at :math:`t_j` cannot be
followed: the acceleration is bounded by the lean, :math:`|a| \le a_\max`. Among the
speeds so bounded the one whose distance keeps closest to the reference's, in the worst
case, is a ramp of slope :math:`a_\max` centred on the step,

.. math::

    v_p(t) = v_b(t) + \Delta v\,\Big(\operatorname{clip}\big(\tfrac{t - t_j}{T} +
    \tfrac12, 0, 1\big) - H(t - t_j)\Big), \qquad T = \frac{|\Delta v|}{a_\max},

whose distance is ahead of (or behind) the reference's by at most
:math:`\Delta v^2 / (8 a_\max)` at :math:`t_j` and rejoins it at the ramp's ends: no robot
so bounded can do better, knowing the step is coming. The ramps of steps closer than
their half-lengths overlap and add. Where the reference's speed is continuous (ramps,
splines) the plan is the reference. The kernel's along-track error is
measured to the plan, :math:`\tilde z_1 = z_1 - (d_b - d_p)` (:math:`d` the distance
travelled), and its speed is the plan's.

**The lean ahead.** A balancing robot accelerates by leaning, and it must lean before
its wheels accelerate (its speed response has a zero in the right half-plane). For
the wheels to follow an acceleration :math:`a_p(t)` exactly, the linearized robot's
pitch must solve :math:`\theta - \ddot\theta / p^2 = \theta_a\,a_p` (:math:`\theta_a`
the lean of a steady acceleration, :math:`p` the pitch pole with the wheels' motion
prescribed, :class:`LeanModel`), whose bounded solution leans ahead of the plan by the
two-sided exponential of time constant :math:`\tau = 1/p`:

.. math::

    \theta = \theta_a\,a_s, \qquad a_s = k * a_p, \qquad k(t) = \frac{e^{-|t| / \tau}}{2\tau}.

The inner loop leans by :math:`\theta_a a` for the acceleration :math:`a` it is given and
holds a pitch rate of zero, with the steady trim torque; given :math:`a = a_s` it is on
the trajectory above if its speed reference is offset by the torque and the pitch rate
that trajectory needs:

.. math::

    v = v_p + c_a\,(a_p - a_s) + c_j\,\dot a_s

(:class:`LeanModel`'s ``c_a`` and ``c_j``, from the inner law's gains). The plan's
:math:`a_p` is piecewise constant, so :math:`a_s` and :math:`\dot a_s` are sums of
:math:`\Delta a\,K(t - t_i)` and :math:`\Delta a\,k(t - t_i)` over its steps, with
:math:`K` the integral of :math:`k`. The robot starts upright (:math:`\theta(0) = 0`):
the homogeneous solution :math:`-a_s(0)\,e^{-t/\tau}` is added, which leaves the wheels'
acceleration as planned.

On the kinematic plant (no acceleration limit, no lean) the law is ``feedforward``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twr.control.laws.base import Plan
from twr.control.laws.controllers import FeedforwardController
from twr.control.observation import ReferenceView
from twr.core.errors import ConfigError

_PITCH, _PITCH_RATE, _VELOCITY = 0, 1, 2  # of the reduced state, twr.control.pendulum
_REACH = 12.0  # kernel time constants beyond which a step's lean is taken as settled (e^-12)


@dataclass(frozen=True)
class LeanModel:
    """How the linearized inner loop follows a planned acceleration (module docstring).

    Attributes
    ----------
    tau
        :math:`1/p`, s: how far ahead of an acceleration the robot leans.
    c_a
        s: the speed reference per m/s^2 by which the planned acceleration exceeds the
        one leant for (the trim torque's shortfall through the speed gain).
    c_j
        s^2: the speed reference per m/s^3 of change of the acceleration leant for (the
        pitch rate the inner law holds at zero, through its pitch-rate gain).
    """

    tau: float
    c_a: float
    c_j: float


def lean_model(design: Any) -> LeanModel:
    """Returns the :class:`LeanModel` of a balance loop (:class:`twr.control.lqi.BalanceDesign`).

    From the design's discrete reduced model ``(A, B)`` over ``dt``, made continuous
    (the matrix logarithm of the held model), with :math:`b` the input column of both
    wheels and ``K`` the gain of its command response (``command_gain``, one wheel's row):

    .. math::

        p^2 = A_{\\dot\\theta\\theta} - b_{\\dot\\theta} A_{v\\theta} / b_v, \\qquad
        c_a = \\frac{1}{b_v K_v}, \\qquad c_j = \\frac{K_{\\dot\\theta}\\,\\theta_a}{K_v},

    :math:`\\theta_a` the design's trim pitch per m/s^2. The velocity row gives the wheels'
    acceleration, :math:`\\dot v = A_{v\\theta}\\theta + b_v u`; with the pitch row and the
    wheels' acceleration prescribed, :math:`\\theta` solves the equation of the module
    docstring.
    """
    import scipy.linalg

    a, b = np.asarray(design.A, dtype=float), np.asarray(design.B, dtype=float)
    n, m = b.shape
    held = np.eye(n + m)
    held[:n, :n], held[:n, n:] = a, b
    continuous = scipy.linalg.logm(held).real / float(design.dt)
    a_c, b_c = continuous[:n, :n], continuous[:n, n:].sum(axis=1)
    p2 = a_c[_PITCH_RATE, _PITCH] - b_c[_PITCH_RATE] * a_c[_VELOCITY, _PITCH] / b_c[_VELOCITY]
    if not p2 > 0.0:
        raise ConfigError("model", "the reduced model has no falling pitch mode: is it inverted?")
    k = np.asarray(design.command_gain, dtype=float)[0]
    theta_a = float(design.trim[0])
    return LeanModel(
        tau=1.0 / math.sqrt(p2),
        c_a=float(1.0 / (b_c[_VELOCITY] * k[_VELOCITY])),
        c_j=float(k[_PITCH_RATE] * theta_a / k[_VELOCITY]),
    )


def _ramp_share(u: float) -> tuple[float, float]:
    """Returns, ``u`` ramp lengths from a unit step, the ramp's speed less the step's and
    its distance less the step's (per ramp length)."""
    if not -0.5 <= u < 0.5:
        return 0.0, 0.0
    rise = u + 0.5
    if u < 0.0:
        return rise, 0.5 * rise * rise
    return rise - 1.0, 0.5 * rise * rise - u


def _lean(s: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns (K(s) - H(s), k(s)) of the kernel at the times ``s`` from a unit step."""
    e = 0.5 * np.exp(-np.abs(s) / tau)
    return np.where(s < 0.0, e, -e), e / tau


class LeanController(FeedforwardController):
    """Feedforward of the reference planned at the lean limit, its lean started ahead
    (:mod:`twr.control.laws.lean`).

    Parameters
    ----------
    accel
        :math:`a_\\max`, m/s^2: the robot's lean-limited acceleration (``inf``: no plan,
        the reference as it is).
    lean
        The inner loop's :class:`LeanModel`, or None for a robot that does not lean
        (the plan's acceleration is then fed forward as it is).
    Q, R, braking_accel, heading_gain_max
        As :class:`~twr.control.laws.controllers.FeedforwardController`.
    """

    kind = "lean"

    def __init__(
        self,
        *,
        accel: float = math.inf,
        lean: LeanModel | None = None,
        **kw: Any,
    ):
        super().__init__(**kw)
        if math.isnan(accel) or accel <= 0.0:
            raise ConfigError("accel", f"must be > 0 m/s^2 (inf allowed), got {accel}")
        self.accel, self.lean = float(accel), lean

    def speed_plan(self, ref: ReferenceView, t: float) -> tuple[float, float, list]:
        """Returns the plan's speed (m/s) and offset d_b - d_p (m) at ``t`` s, and its
        ramps near ``t`` (start s, end s, acceleration m/s^2)."""
        v, offset, ramps = ref.velocity(t)[0], 0.0, []
        half = 0.5 * ref.largest_speed_step() / self.accel  # half the longest ramp, s
        if half == 0.0:
            return v, offset, ramps
        reach = half + (_REACH * self.lean.tau if self.lean is not None else 0.0)
        for t_j, dv in ref.speed_steps(t - reach, t + reach):
            length = abs(dv) / self.accel
            speed, distance = _ramp_share((t - t_j) / length)
            v += dv * speed
            offset -= dv * length * distance
            ramps.append((t_j - 0.5 * length, t_j + 0.5 * length, dv / length))
        return v, offset, ramps

    def _accelerations(self, ref: ReferenceView, t: float, ramps: list) -> tuple[float, float]:
        """Returns the plan's acceleration leant for and its rate, (a_s, da_s/dt), at ``t``
        (without the start's correction)."""
        tau = self.lean.tau
        times, changes = ref.acceleration_steps(t - _REACH * tau, t + _REACH * tau)
        for start, end, a in ramps:
            times = np.append(times, (start, end))
            changes = np.append(changes, (a, -a))
        offset, rate = _lean(t - np.asarray(times), tau)
        a_s = ref.acceleration(t) + self._ramping(t, ramps) + float(np.dot(changes, offset))
        return a_s, float(np.dot(changes, rate))

    @staticmethod
    def _ramping(t: float, ramps: list) -> float:
        """Returns the ramps' acceleration at ``t``, m/s^2."""
        return sum(a for start, end, a in ramps if start <= t < end)

    def plan(self, reference: ReferenceView, t: float, v_b: float, w_b: float) -> Plan:
        """Returns the plan at ``t``: (the speed of the module docstring, TWR-B's yaw rate,
        the offset, the acceleration leant for)."""
        v_p, offset, ramps = self.speed_plan(reference, t)
        a_p = float(reference.acceleration(t)) + self._ramping(t, ramps)
        lean = self.lean
        if lean is None:
            return float(v_p), float(w_b), float(offset), a_p
        a_s, rate = self._accelerations(reference, t, ramps)
        # The robot starts upright: lean from none at 0 (a homogeneous solution).
        start = self._accelerations(reference, 0.0, self.speed_plan(reference, 0.0)[2])[0]
        decay = math.exp(-max(t, 0.0) / lean.tau)
        a_s, rate = a_s - start * decay, rate + start * decay / lean.tau
        v = v_p + lean.c_a * (a_p - a_s) + lean.c_j * rate
        return float(v), float(w_b), float(offset), float(a_s)

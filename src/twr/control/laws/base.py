"""The two bounds every built-in law shares, and the call that applies them.

A law is named by a code (:data:`PAPER`, :data:`FEEDFORWARD`, :data:`SCHEDULED`,
:data:`KANAYAMA`) and its parameters by a float64 array (``gains``, of
:func:`twr.control.laws.lqr.pack_gains` or :func:`twr.control.laws.kanayama.pack_kanayama`).
:func:`bounded_command` is the whole law on plain floats, compiled by numba: the
Python classes call it, and so can a compiled loop.

The braking bound
    With a finite braking rate ``a`` (m/s^2, what the robot can count on to stop), the
    along-track correction ``v_a - v_ff`` is bounded by ``sqrt(2 a |z_1|)``: the speed
    from which the robot can still stop at the reference within the remaining distance.
    ``v_ff`` is the same law with the along-track error removed. Below
    ``|z_1| = 2 a / K_x^2`` (``K_x`` the law's along-track gain) the law is untouched.
    Without the bound a balancing robot, whose speed reference is slew-limited,
    overshoots and falls into a limit cycle.

The heading-gain bound
    The heading gain of a law, dw_a/dpsi_a (1/s), is found by a central difference of
    the law (:func:`heading_gain`). For the LQR laws it grows with the distance to the
    reference (the lateral gain times the along-track error). A robot's yaw response
    holds a gain up to :func:`heading_gain_limit`; past it, the position error (z_1, z_2)
    the law sees is scaled down, its direction kept, to where the gain meets the limit
    (the braking bound still uses the true z_1). Without it, a balancing robot started
    several metres away chatters between +-w_max, its wheels saturate in opposition,
    and some such starts tip it over.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from twr.control.laws.kanayama import kanayama_law
from twr.control.laws.lqr import lqr_law
from twr.control.observation import Observation, ReferenceView
from twr.core.errors import ConfigError
from twr.core.jit import njit

PAPER, FEEDFORWARD, SCHEDULED, KANAYAMA = 0, 1, 2, 3
"""Codes of the laws :func:`law` evaluates (the LQR laws, then Kanayama's)."""

HEADING_STEP = 1e-4
"""Heading change, rad, of the central difference in :func:`heading_gain`."""

_HEADING_PHASE_MARGIN = math.pi / 3  # rad (60 deg) kept by heading_gain_limit


def heading_gain_limit(period: float, yaw_delay: float) -> float:
    """Returns the largest heading-loop gain, 1/s, that a robot's yaw response holds.

    The heading loop is an integrator (the robot's heading follows the commanded yaw
    rate) behind a delay: half the outer period ``period`` (s) of the held command
    plus the mean delay ``yaw_delay`` (s) of the robot's yaw-rate response. A gain G
    crosses over at G rad/s with a phase margin of pi/2 - G T; the limit keeps 60 deg.
    """
    delay = 0.5 * float(period) + float(yaw_delay)
    if not delay > 0.0:
        return math.inf
    return (0.5 * math.pi - _HEADING_PHASE_MARGIN) / delay


@njit
def law(code: int, gains: np.ndarray, z1: float, z2: float, z3: float, v_b: float, w_b: float):
    """Returns the unbounded command ``(v_a m/s, w_a rad/s)`` of the law ``code`` for the
    body-frame error ``z`` and TWR-B's ``(v_b m/s, w_b rad/s)``."""
    if code == KANAYAMA:
        return kanayama_law(gains, z1, z2, z3, v_b, w_b)
    return lqr_law(gains, code != PAPER, code == SCHEDULED, z1, z2, z3, v_b, w_b)


@njit
def heading_gain(
    code: int, gains: np.ndarray, z1: float, z2: float, z3: float, v_b: float, w_b: float
) -> float:
    """Returns dw_a/dpsi_a of :func:`law` at ``z``, 1/s, by a central difference.

    Turning TWR-A by d rotates the body-frame position error by -d and lowers the
    heading error z_3 by d.
    """
    d = HEADING_STEP
    c, s = math.cos(d), math.sin(d)
    left = law(code, gains, c * z1 + s * z2, c * z2 - s * z1, z3 - d, v_b, w_b)[1]
    right = law(code, gains, c * z1 - s * z2, c * z2 + s * z1, z3 + d, v_b, w_b)[1]
    return (left - right) / (2.0 * d)


@njit
def heading_bounded(
    code: int,
    gains: np.ndarray,
    limit: float,
    z1: float,
    z2: float,
    z3: float,
    v_b: float,
    w_b: float,
):
    """Returns ``(z_1, z_2)`` scaled so that the heading gain at them stays within
    ``limit`` (1/s; ``inf`` for none), or unchanged where it does or scaling cannot help."""
    if not math.isfinite(limit) or (z1 == 0.0 and z2 == 0.0):
        return z1, z2
    full = heading_gain(code, gains, z1, z2, z3, v_b, w_b)
    if abs(full) <= limit:
        return z1, z2
    near = heading_gain(code, gains, 0.0, 0.0, z3, v_b, w_b)
    if abs(near) >= limit:
        return z1, z2  # the heading term alone passes the limit: scaling cannot help
    # The laws are linear in (z_1, z_2), so the gain is affine in their scale.
    scale = (math.copysign(limit, full) - near) / (full - near)
    return scale * z1, scale * z2


@njit
def braking_bounded(v: float, v_ff: float, z1: float, braking_accel: float) -> float:
    """Returns the speed command ``v`` (m/s) with its along-track correction ``v - v_ff``
    bounded by the speed from which ``braking_accel`` (m/s^2) stops within ``|z1|`` m."""
    bound = math.sqrt(2.0 * braking_accel * abs(z1))
    return v_ff + min(max(v - v_ff, -bound), bound)


@njit
def bounded_command(
    code: int,
    gains: np.ndarray,
    braking_accel: float,
    heading_gain_max: float,
    z1: float,
    z2: float,
    z3: float,
    v_b: float,
    w_b: float,
):
    """Returns the command ``(v_a m/s, w_a rad/s)`` of the law ``code``, within the
    heading-gain bound (``heading_gain_max`` 1/s) and the braking bound
    (``braking_accel`` m/s^2); ``inf`` turns either off."""
    s1, s2 = heading_bounded(code, gains, heading_gain_max, z1, z2, z3, v_b, w_b)
    v, w = law(code, gains, s1, s2, z3, v_b, w_b)
    if math.isfinite(braking_accel):
        v_ff = law(code, gains, 0.0, s2, z3, v_b, w_b)[0]
        v = braking_bounded(v, v_ff, z1, braking_accel)
    return v, w


def _check_limit(name: str, value: float) -> float:
    value = float(value)
    if math.isnan(value) or value <= 0.0:
        raise ConfigError(f"controller.{name}", f"must be > 0 (inf allowed), got {value}")
    return value


@functools.cache
def _warm_up() -> None:
    """Compiles (or loads) :func:`bounded_command` once per process, before any run
    steps (one compilation serves every law code)."""
    bounded_command(KANAYAMA, np.ones(3), 1.0, 1.0, 0.1, 0.1, 0.1, 1.0, 0.0)


Plan = tuple[float, float, float, float]
"""What a law takes at an update besides the error: the kernel's (v m/s, w rad/s, offset m)
and the acceleration it feeds forward (a m/s^2)."""


class TrackingController:
    """Base of the built-in tracking laws: the two bounds and the call.

    ``command(obs)`` maps an :class:`~twr.control.observation.Observation` to the
    command ``(v_a m/s, w_a rad/s, a_a m/s^2)``: the law :attr:`code` with the packed
    parameters :attr:`gains`, through :func:`bounded_command`, and the acceleration of
    its :meth:`plan`, which a balancing plant leans for. The plant limits the command to
    its ``v_max`` and ``w_max``.

    Parameters
    ----------
    gains
        The law's packed parameters (float64).
    braking_accel
        Deceleration the robot can count on to stop, m/s^2 (``inf`` for an ideal
        unicycle): the braking bound.
    heading_gain_max
        Largest gain of the heading loop, dw_a/dpsi_a in 1/s, that the robot's yaw
        response holds (:func:`heading_gain_limit`; ``inf`` for an ideal unicycle).

    Both may be changed between calls.
    """

    kind: str
    code: int

    def __init__(
        self,
        gains: np.ndarray,
        *,
        braking_accel: float = math.inf,
        heading_gain_max: float = math.inf,
    ):
        self.gains = gains
        self.braking_accel = _check_limit("braking_accel", braking_accel)
        self.heading_gain_max = _check_limit("heading_gain_max", heading_gain_max)
        _warm_up()

    def reset(self) -> None:
        """Forgets any internal state (the laws here have none)."""

    def plan(self, reference: ReferenceView, t: float, v_b: float, w_b: float) -> Plan:
        """Returns what the law takes at time ``t`` besides the error: in place of TWR-B's
        velocities ``(v_b m/s, w_b rad/s)``, (v m/s, w rad/s, offset m) for the kernel,
        the offset subtracted from the along-track error, and the acceleration (m/s^2) fed
        forward. Here the reference's own velocities and no offset, and the reference's
        acceleration for every law whose ``u_q`` follows the reference (all but
        :data:`PAPER`, whose ``u_q`` is fixed): the robot leans as the reference
        accelerates. A law that plans from the reference's future overrides it.

        It reads only the reference and the time, never the robot, so a compiled loop can
        take it for every update before the run.
        """
        a = float(reference.acceleration(t)) if self.code != PAPER else 0.0
        return v_b, w_b, 0.0, a

    def command(self, obs: Observation) -> tuple[float, float, float]:
        """Returns the bounded command ``(v_a m/s, w_a rad/s)`` for TWR-A, the kernel
        (:func:`bounded_command`) of the error and the law's :meth:`plan` at ``obs.t``, and
        the plan's acceleration ``a_a`` (m/s^2)."""
        v, w, offset, a = self.plan(obs.reference, obs.t, float(obs.v_b), float(obs.w_b))
        z1, z2, z3 = obs.body_error()
        v_a, w_a = bounded_command(
            self.code, self.gains, self.braking_accel, self.heading_gain_max,
            z1 - offset, z2, z3, v, w,
        )  # fmt: skip
        return v_a, w_a, a

    @property
    def kernel_inputs(self) -> tuple[int, np.ndarray, float, float]:
        """Returns what :func:`bounded_command` takes before the error and TWR-B's
        velocities: the law's code, its gains, the braking rate and the heading-gain limit."""
        return self.code, self.gains, self.braking_accel, self.heading_gain_max

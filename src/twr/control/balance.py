"""Inner loop at run time: the balance and velocity law of the balancing robot.

The law works on the reduced state ``s`` (:data:`twr.control.pendulum.N_STATE` = pitch
rad, pitch rate rad/s, forward velocity m/s, yaw rate rad/s, the order of
:data:`twr.model.robot.BALANCE_STATE`) and returns the (left, right) wheel torques in N m.
It never imports MuJoCo: its gains come from a :class:`~twr.control.lqi.BalanceDesign`,
designed on whatever MJCF model the robot loaded, so the gains follow the model.

The law is the two-degree-of-freedom form (python-control ``statefbk`` style)

.. math::

    \\tau = \\operatorname{alloc}\\big(-K (s - s_\\mathrm{ref}(v, \\omega))\\big), \\qquad
    s_\\mathrm{ref} = (0, 0, v, \\omega),

where ``(v, omega)`` is the commanded forward velocity and yaw rate (the outer
loop's (v_a, w_a), shaped) and ``alloc`` the balance-first torque limit
(:func:`allocate_torques`). Driving straight at constant ``v`` upright needs no torque in
the model (no rolling resistance), so ``s_ref`` is an equilibrium and the law has
no steady-state error on level ground.

With integral action (``K_i``) the law adds the integral of the forward-speed error
(LQI, a servo LQR), frozen while a wheel saturates (anti-windup by conditional
integration):

.. math::

    x_{i,k+1} = x_{i,k} + \\Delta t\\,(v_k - v_{\\mathrm{ref},k}), \\qquad
    \\tau = \\operatorname{alloc}\\big(-K (s - s_\\mathrm{ref}) - k_i\\,x_i\\big).

A commanded acceleration ``a`` (the shaper's, :mod:`twr.control.shaping`) adds the trim of a
steady acceleration on the same model (:func:`twr.control.pendulum.acceleration_trim`): the
reference leans by :math:`\\theta_a a` and each wheel adds :math:`\\tau_a a`, so that a
speed ramp is followed without the lag a proportional law needs to build its lean:

.. math::

    s_\\mathrm{ref} = (\\theta_a a, \\ 0, \\ v, \\ \\omega), \\qquad
    \\tau = \\tau_a a - K (s - s_\\mathrm{ref}) .

Balance comes first: the trim applies in full while the pitch is within
:attr:`BalanceController.trim_pitch_limit` and fades out by twice it. Beyond the
largest lean a commanded ramp needs, the robot is recovering from a disturbance (a
push), and a lean reference would only take the torque that rights it.

:func:`lqi_torques` is the law, one compiled function (:func:`twr.core.jit.njit`) on plain
arrays; :class:`BalanceController` holds those arrays for one design.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from twr.control.lqi import DEFAULT_RATE_HZ, N_AUGMENTED, BalanceDesign, balance_design_for
from twr.control.pendulum import N_INPUT, N_STATE
from twr.core.errors import ConfigError
from twr.core.jit import njit

# Layout of the LQI's scalar and state arrays (the compiled function's inputs).
_DT, _TORQUE_LIMIT, _INTEGRAL_LIMIT, _HAS_INTEGRAL, _HAS_MODEL = range(5)
_TRIM_PITCH, _TRIM_TORQUE, _TRIM_PITCH_LIMIT = 5, 6, 7
_N_PARAMS = 8
_INTEGRAL, _STARTED, _MODEL, _SATURATED = 0, 1, 2, 6
_N_LQI_STATE = 7
LQI_SATURATED = _SATURATED
"""Index of the saturation flag (1.0 when a wheel hit its limit) in the LQI's state array."""


class BalanceController:
    """The inner law of one :class:`~twr.control.lqi.BalanceDesign`, one update at a time.

    Reduced state and (v, w, a) commands in, wheel torques out (:meth:`step`). It holds
    the arrays :func:`lqi_torques` reads (:attr:`kernel_inputs`) and the law's state: the
    integrator, the reference model and the saturation flag. A plant that runs the law
    inside its own compiled kernel passes those arrays; :meth:`step` calls the same
    function from Python.

    Parameters
    ----------
    design
        The designed loop (:func:`twr.control.lqi.design_balance`).
    trim_pitch_limit : float, keyword-only
        Pitch, rad, up to which the acceleration trim applies in full (none from twice
        it on); infinite by default. It may be changed between steps.
    """

    def __init__(self, design: BalanceDesign, *, trim_pitch_limit: float = math.inf):
        self._design = design
        self._gains = np.zeros((N_INPUT, N_AUGMENTED))  # [K | K_i]
        self._gains[:, :N_STATE] = design.K
        self._model = np.zeros((N_STATE + N_INPUT, N_STATE + N_INPUT))  # [[A | B], [K_ref | 0]]
        self._params = np.zeros(_N_PARAMS)
        self._params[_DT] = design.dt
        self._params[_TORQUE_LIMIT] = design.torque_limit
        self._params[_INTEGRAL_LIMIT] = design.integral_limit
        self._params[_TRIM_PITCH], self._params[_TRIM_TORQUE] = design.trim
        if design.K_i is not None:
            self._gains[:, N_STATE] = design.K_i
            self._params[_HAS_INTEGRAL] = 1.0
        if design.K_ref is not None:
            self._model[:N_STATE] = np.hstack([design.A, design.B])
            self._model[N_STATE:, :N_STATE] = design.K_ref
            self._params[_HAS_MODEL] = 1.0
        self._state = np.zeros(_N_LQI_STATE)
        self.trim_pitch_limit = trim_pitch_limit

    @property
    def design(self) -> BalanceDesign:
        """Returns the design whose law this runs."""
        return self._design

    @property
    def dt(self) -> float:
        """Returns the update period, s (the design's)."""
        return self._design.dt

    @property
    def trim_pitch_limit(self) -> float:
        """Returns the pitch, rad, up to which the acceleration trim applies in full."""
        return float(self._params[_TRIM_PITCH_LIMIT])

    @trim_pitch_limit.setter
    def trim_pitch_limit(self, value: float) -> None:
        limit = float(value)
        if not limit > 0.0:
            raise ConfigError("trim_pitch_limit", f"must be > 0 rad, got {value!r}")
        self._params[_TRIM_PITCH_LIMIT] = limit

    def reset(self) -> None:
        """Forgets the saturation flag, zeroes the integrator and restarts the reference model."""
        self._state[:] = 0.0

    @property
    def integral(self) -> float:
        """Returns the integral of the speed error x_i, m."""
        return float(self._state[_INTEGRAL])

    @property
    def saturated(self) -> bool:
        """Returns whether a wheel hit the torque limit at the last step."""
        return bool(self._state[_SATURATED])

    @property
    def model_state(self) -> list[float] | None:
        """Returns the reference model's state (reduced-state order), None before a step."""
        if not self._state[_STARTED]:
            return None
        return self._state[_MODEL : _MODEL + N_STATE].tolist()

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns the arrays :func:`lqi_torques` takes: gains, model, scalars and state."""
        return self._gains, self._model, self._params, self._state

    def step(
        self, s: Sequence[float], v_ref: float, w_ref: float, a_ref: float = 0.0
    ) -> np.ndarray:
        """Returns the (left, right) wheel torques, N m, for the reduced state ``s``.

        The law is :func:`lqi_torques`; ``s`` is in reduced-state order, ``v_ref`` in
        m/s, ``w_ref`` in rad/s and the commanded acceleration ``a_ref`` in m/s^2.
        :attr:`saturated` then tells whether a wheel hit the limit.
        """
        s0, s1, s2, s3 = (float(x) for x in s)
        v, w, a = float(v_ref), float(w_ref), float(a_ref)
        left, right = lqi_torques(*self.kernel_inputs, s0, s1, s2, s3, v, w, a)
        return np.array([left, right])


def balance_controller_for(
    robot: Any, rate_hz: float = DEFAULT_RATE_HZ, **kw: Any
) -> BalanceController:
    """Returns the law of :func:`twr.control.lqi.balance_design_for` ``(robot, rate_hz, **kw)``."""
    return BalanceController(balance_design_for(robot, rate_hz, **kw))


@njit
def allocate_torques(left: float, right: float, limit: float) -> tuple[float, float]:
    """Returns the wheel torques within +-``limit``, N m: balance first, then turning.

    The common part (left + right) / 2 drives pitch and speed; the differential part
    (left - right) / 2 drives yaw. The common part is clipped to the limit and the
    differential part gets what the wheels have left, so that a saturating yaw demand
    never takes the torque that keeps the robot upright (clipping each wheel alone
    takes it: a yaw demand beyond the limit leaves no common torque at all). Within
    the limit both wheels pass unchanged.
    """
    if abs(left) <= limit and abs(right) <= limit:
        return left, right
    common = min(max(0.5 * (left + right), -limit), limit)
    room = limit - abs(common)
    differential = min(max(0.5 * (left - right), -room), room)
    return common + differential, common - differential


@njit
def lqi_torques(gains, model, params, state, s0, s1, s2, s3, v_ref, w_ref, a_ref):
    """Returns the (left, right) wheel torques, N m, of the inner LQR; advances ``state``.

    Without integrator, :math:`\\tau = \\tau_a a - K (s - s_\\mathrm{ref})`. With one, the
    law is the two-degree-of-freedom form :math:`\\tau = u_d - K (s - x_d) - k_i x_i`
    about a desired trajectory ``(x_d, u_d)``, and the integrator advances by
    :math:`\\Delta t\\,(v - v_d)`, ``v_d`` the forward velocity of ``x_d``. The
    reference holds the trim of the commanded acceleration ``a``
    (:attr:`~twr.control.lqi.BalanceDesign.trim`), :math:`s_\\mathrm{ref} = (\\theta_a a, 0,
    v, \\omega)`, in full while :math:`|\\theta| \\le \\theta_\\mathrm{lim}` (the trim pitch
    limit), scaled by :math:`2 - |\\theta| / \\theta_\\mathrm{lim}` up to twice it, none beyond:

    - with a reference model (what :func:`~twr.control.lqi.design_balance` builds with
      integral action), ``(x_d, u_d)`` is the response of the proportional loop to the
      same commands, :math:`x_{d,k+1} = A x_{d,k} + B u_{d,k}`,
      :math:`u_{d,k} = \\operatorname{alloc}(\\tau_a a - K_\\mathrm{ref}(x_{d,k} -
      s_\\mathrm{ref}))`,
      started at the state of the first step. On the nominal model the robot
      follows it exactly and the integrator stays at zero: only a disturbance or a
      model error winds it, never the (non-minimum-phase) lag of the speed response,
      which the outer loop's position feedback already corrects;
    - without, :math:`x_d = s_\\mathrm{ref}`, :math:`u_d = \\tau_a a` (textbook LQI).

    Anti-windup: the integrator does not advance when that would drive a saturated
    wheel further into its limit (conditional integration), and it is clamped to
    +- the integral limit. Outputs are limited by :func:`allocate_torques`.

    Inputs are :attr:`BalanceController.kernel_inputs`, the state ``s`` in reduced-state
    order and the references (m/s, rad/s, m/s^2).
    """
    limit = params[_TORQUE_LIMIT]
    # Balance first: beyond the leans that ramps need, the robot is being righted.
    room = min(max(2.0 - abs(s0) / params[_TRIM_PITCH_LIMIT], 0.0), 1.0)
    lean, trim = params[_TRIM_PITCH] * a_ref * room, params[_TRIM_TORQUE] * a_ref * room
    if params[_HAS_MODEL] != 0.0:
        if state[_STARTED] == 0.0:
            state[_STARTED] = 1.0
            d0, d1, d2, d3 = s0, s1, s2, s3
        else:
            d0, d1 = state[_MODEL], state[_MODEL + 1]
            d2, d3 = state[_MODEL + 2], state[_MODEL + 3]
        m0, m1, m2, m3 = d0 - lean, d1, d2 - v_ref, d3 - w_ref  # x_d - s_ref
        k = model[N_STATE]
        ul = trim - (k[0] * m0 + k[1] * m1 + k[2] * m2 + k[3] * m3)
        k = model[N_STATE + 1]
        ur = trim - (k[0] * m0 + k[1] * m1 + k[2] * m2 + k[3] * m3)
        ul, ur = allocate_torques(ul, ur, limit)
        for i in range(N_STATE):
            a = model[i]
            state[_MODEL + i] = (
                a[0] * d0 + a[1] * d1 + a[2] * d2 + a[3] * d3 + a[4] * ul + a[5] * ur
            )
    else:
        d0, d1, d2, d3, ul, ur = lean, 0.0, v_ref, w_ref, trim, trim
    e0, e1, e2, e3 = s0 - d0, s1 - d1, s2 - d2, s3 - d3
    k, j = gains[0], gains[1]
    xi = state[_INTEGRAL]
    left = ul - (k[0] * e0 + k[1] * e1 + k[2] * e2 + k[3] * e3)
    right = ur - (j[0] * e0 + j[1] * e1 + j[2] * e2 + j[3] * e3)
    if params[_HAS_INTEGRAL] != 0.0:
        i0, i1 = k[N_STATE], j[N_STATE]
        left -= i0 * xi
        right -= i1 * xi
        # Anti-windup: no integration that would push a saturated wheel further.
        d = params[_DT] * e2
        pl, pr = -i0 * d, -i1 * d
        if not (
            (left >= limit and pl > 0.0)
            or (left <= -limit and pl < 0.0)
            or (right >= limit and pr > 0.0)
            or (right <= -limit and pr < 0.0)
        ):
            lim = params[_INTEGRAL_LIMIT]
            state[_INTEGRAL] = min(max(xi + d, -lim), lim)
    saturated = abs(left) >= limit or abs(right) >= limit
    state[_SATURATED] = 1.0 if saturated else 0.0
    return allocate_torques(left, right, limit)

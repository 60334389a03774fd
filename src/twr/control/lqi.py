"""Design of the balance loop: the LQR, optionally with integral action on the speed (LQI).

:func:`design_balance` takes the discrete reduced model ``s+ = A s + B tau`` (from
whatever MJCF model the robot loaded, :func:`balance_design_for`) and returns a
:class:`BalanceDesign`: the gains, the Riccati solution, the closed-loop poles, the
acceleration trim and the limits the runtime (:class:`twr.control.balance.BalanceController`)
needs. The law itself is written down in :mod:`twr.control.balance`.

Integral action: a slope, a drag or a mismatched model needs a steady torque, which a
proportional law gives only out of a steady speed error. With ``integral_weight > 0``
the design augments the model with the integral of the forward-speed error
(:func:`augment_integral`) and the LQR weighs it like any other state; the proportional
design on ``(A, B)`` is kept as the reference model whose command response the robot is
held to, so that the nominal command response is the proportional one.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import scipy.linalg

from twr.control.discrete import dlqr, positive, weight
from twr.control.pendulum import N_INPUT, N_STATE, VELOCITY, acceleration_trim
from twr.core.errors import ConfigError
from twr.core.timing import rate_steps

DEFAULT_Q = (200.0, 1.0, 50.0, 10.0)
"""Default diagonal state weight: (1/rad^2, s^2/rad^2, s^2/m^2, s^2/rad^2).

Bryson-style: about 0.07 rad of pitch, 1 rad/s of pitch rate, 0.14 m/s of speed
error and 0.3 rad/s of yaw-rate error cost as much as 1 N m of torque (``R``).
"""
DEFAULT_R = (1.0, 1.0)
"""Default diagonal torque weight, 1/(N m)^2."""
DEFAULT_RATE_HZ = 500.0
"""Default inner-loop rate, Hz."""
N_AUGMENTED = N_STATE + 1
"""Design state with integral action: the reduced state, then the integral of the speed
error, m (x_i, positive when the robot has run ahead of its speed reference)."""


def _array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Returns a read-only float copy of ``value``, checked to be finite and of ``shape``."""
    a = np.array(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ConfigError(name, f"must be a finite array of shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class BalanceDesign:
    """A designed balance loop (:func:`design_balance`); checked at construction.

    Attributes
    ----------
    A, B : arrays (4, 4), (4, 2)
        The discrete reduced model it was designed on, over one hold of ``dt``.
    dt : float
        The hold (update period) of the model and of the law, s.
    K : array (2, 4)
        State-feedback gain, N m per unit of each reduced state.
    P : array
        The Riccati solution (4x4, or 5x5 on the augmented model with integral action).
    poles : array
        The discrete closed-loop eigenvalues (4, or 5 with integral action).
    trim : (float, float)
        Pitch (rad) and torque per wheel (N m) per m/s^2 of commanded acceleration
        (:func:`twr.control.pendulum.acceleration_trim`); (0, 0) ignores the acceleration.
    torque_limit : float
        Per-wheel torque limit, N m.
    Q, R : arrays (4, 4), (2, 2)
        The weights of the design.
    K_i : array (2,) or None
        Gain on the integral of the speed error, N m per m; None without integrator.
    K_ref : array (2, 4) or None
        With ``K_i``: the gain of the proportional reference loop on ``(A, B)`` whose
        command response the integrator compares the robot with; None compares with the
        command directly (textbook LQI).
    integral_limit : float
        Clamp of the integrator state, m (+-).
    integral_weight : float
        The weight of the speed-error integral, 1/m^2 (0: none).
    """

    A: np.ndarray
    B: np.ndarray
    dt: float
    K: np.ndarray
    P: np.ndarray
    poles: np.ndarray
    trim: tuple[float, float]
    torque_limit: float
    Q: np.ndarray
    R: np.ndarray
    K_i: np.ndarray | None = None
    K_ref: np.ndarray | None = None
    integral_limit: float = math.inf
    integral_weight: float = 0.0

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        put("A", _array(self.A, (N_STATE, N_STATE), "A"))
        put("B", _array(self.B, (N_STATE, N_INPUT), "B"))
        put("K", _array(self.K, (N_INPUT, N_STATE), "K"))
        put("Q", _array(self.Q, (N_STATE, N_STATE), "Q"))
        put("R", _array(self.R, (N_INPUT, N_INPUT), "R"))
        put("dt", positive(self.dt, "dt"))
        put("torque_limit", positive(self.torque_limit, "torque_limit"))
        try:
            trim = np.asarray(self.trim, dtype=float).ravel()
        except (TypeError, ValueError):
            trim = np.zeros(0)
        if trim.shape != (2,) or not np.all(np.isfinite(trim)):
            raise ConfigError("trim", f"must be two finite numbers, got {self.trim!r}")
        put("trim", (float(trim[0]), float(trim[1])))
        if self.K_i is not None:
            put("K_i", _array(self.K_i, (N_INPUT,), "K_i"))
        if self.K_ref is not None:
            if self.K_i is None:
                raise ConfigError("K_ref", "needs the integral gain K_i")
            put("K_ref", _array(self.K_ref, (N_INPUT, N_STATE), "K_ref"))
        if not float(self.integral_limit) > 0.0:
            raise ConfigError("integral_limit", f"must be > 0 m, got {self.integral_limit!r}")

    @property
    def command_gain(self) -> np.ndarray:
        """Returns the gain (2, 4) that shapes the response to the commands (v_ref, w_ref).

        With a reference model that is its proportional gain: on the nominal model the
        robot follows the model exactly and the integrator stays at zero, so small-signal
        command responses are those of the proportional design.
        """
        return self.K if self.K_ref is None else self.K_ref


def augment_integral(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns the reduced model augmented with the integral of the speed error.

    State (s, x_i) in :data:`N_AUGMENTED` order, input the wheel torques; the
    reference enters the integrator only (it is zero in the regulator design):

    .. math::

        \\begin{bmatrix} s \\\\ x_i \\end{bmatrix}_{k+1} =
        \\begin{bmatrix} A & 0 \\\\ \\Delta t\\, e_v^T & 1 \\end{bmatrix}
        \\begin{bmatrix} s \\\\ x_i \\end{bmatrix}_k +
        \\begin{bmatrix} B \\\\ 0 \\end{bmatrix} \\tau_k
        - \\begin{bmatrix} 0 \\\\ \\Delta t \\end{bmatrix} v_{\\mathrm{ref},k},

    with :math:`e_v` picking the forward velocity out of ``s``.
    """
    n, m = B.shape
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = A
    a[n, VELOCITY] = dt
    a[n, n] = 1.0
    b = np.zeros((n + 1, m))
    b[:n] = B
    return a, b


def design_balance(
    A: np.ndarray,
    B: np.ndarray,
    dt: float,
    *,
    Q: Sequence[float] | np.ndarray = DEFAULT_Q,
    R: Sequence[float] | np.ndarray = DEFAULT_R,
    torque_limit: float,
    integral_weight: float = 0.0,
    integral_torque: float | None = None,
) -> BalanceDesign:
    """Returns the LQR (or LQI) balance loop of the discrete model ``s+ = A s + B tau``.

    Parameters
    ----------
    A : array (4, 4)
        Reduced discrete state matrix over one hold of ``dt`` s.
    B : array (4, 2)
        Reduced discrete input matrix, per N m of (left, right) torque.
    dt : float
        Hold (update period) of the model, s.
    Q : array (4,) or (4, 4), keyword-only
        State weight, diagonal or full, positive semidefinite.
    R : array (2,) or (2, 2), keyword-only
        Torque weight, positive definite.
    torque_limit : float, keyword-only
        Per-wheel torque limit, N m.
    integral_weight : float, keyword-only
        Weight of the integral of the speed error x_i, 1/m^2 (same scale as ``Q``:
        1/sqrt(weight) m of accumulated speed error costs as much as 1 N m of torque).
        0 (the default) designs the proportional law on ``(A, B)`` alone. > 0 designs
        ``(K, K_i)`` on :func:`augment_integral` with ``Q_aug = diag(Q, integral_weight)``
        (``P`` is then 5x5) and keeps the proportional law as the reference model.
    integral_torque : float or None, keyword-only
        Largest torque the integrator may command per wheel, N m (clamps the integral at
        ``integral_torque / max |K_i|``); None (the default) for no clamp. A clamp cannot
        tell a slope from a push: both wind the integrator by torques of the same order.

    Raises
    ------
    ConfigError
        Bad shapes or weights.
    DesignError
        No stabilizing gain (see :func:`twr.control.discrete.dlqr`).
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float)
    if a.shape != (N_STATE, N_STATE) or b.shape != (N_STATE, N_INPUT):
        raise ConfigError("A, B", f"must be 4x4 and 4x2, got {a.shape} and {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError("A, B", "must be finite")
    dt = positive(dt, "dt")
    q = weight(Q, N_STATE, "Q", definite=False)
    r = weight(R, N_INPUT, "R", definite=True)
    w = float(integral_weight)
    if not np.isfinite(w) or w < 0.0:
        raise ConfigError(
            "integral_weight", f"must be a finite number >= 0 (1/m^2), got {integral_weight!r}"
        )
    common = {"A": a, "B": b, "dt": dt, "Q": q, "R": r, "torque_limit": torque_limit,
              "integral_weight": w}  # fmt: skip
    if w == 0.0:
        K, P, poles = dlqr(a, b, q, r)
        return BalanceDesign(K=K, P=P, poles=poles, trim=acceleration_trim(a, b, dt), **common)
    clamp = math.inf if integral_torque is None else positive(integral_torque, "integral_torque")
    K_ref, _, _ = dlqr(a, b, q, r)
    a_aug, b_aug = augment_integral(a, b, dt)
    K, P, poles = dlqr(a_aug, b_aug, scipy.linalg.block_diag(q, w), r)
    k_i = K[:, N_STATE]
    return BalanceDesign(
        K=K[:, :N_STATE], P=P, poles=poles, K_i=k_i, K_ref=K_ref,
        integral_limit=clamp / float(np.max(np.abs(k_i))), trim=acceleration_trim(a, b, dt),
        **common,
    )  # fmt: skip


class _Linearizable(Protocol):
    torque_limit: float
    timestep: float

    def linearize(self, dt: float, speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]: ...


def balance_design_for(
    robot: _Linearizable,
    rate_hz: float = DEFAULT_RATE_HZ,
    *,
    speed: float = 0.0,
    integral_weight: float = 0.0,
    **kw: Any,
) -> BalanceDesign:
    """Returns the balance loop designed on ``robot``'s own model.

    Parameters
    ----------
    robot : twr.model.robot.Robot (duck-typed)
        Anything with ``linearize(dt, speed) -> (A, B)``, ``timestep`` and ``torque_limit``.
    rate_hz : float
        Inner-loop rate, Hz; its period must be a whole number of physics steps
        (:func:`twr.core.timing.rate_steps`), and is that number of steps.
    speed : float, keyword-only
        Forward speed of the linearization point, m/s.
    integral_weight : float, keyword-only
        Weight of the speed-error integral, 1/m^2; 0 (the default) for no integrator.
    **kw
        ``Q``, ``R``, ``integral_torque`` (and ``torque_limit`` to override the
        actuator's) for :func:`design_balance`; anything else is an error.
    """
    unknown = set(kw) - {"Q", "R", "torque_limit", "integral_torque"}
    if unknown:
        raise TypeError(f"unknown keyword argument(s): {sorted(unknown)}")
    dt = rate_steps(rate_hz, robot.timestep) * robot.timestep
    A, B = robot.linearize(dt, speed)
    kw.setdefault("torque_limit", robot.torque_limit)
    return design_balance(A, B, dt, integral_weight=integral_weight, **kw)

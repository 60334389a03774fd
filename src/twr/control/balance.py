"""Inner loop: LQR balance and velocity controller of the balancing robot.

The controller works on the reduced state ``s`` of :data:`twr.model.robot.BALANCE_STATE`
= (pitch rad, pitch rate rad/s, forward velocity m/s, yaw rate rad/s) and returns
the (left, right) wheel torques in N m. It never imports MuJoCo: it is designed
from a discrete linear model (A, B), which :func:`balance_controller_for` obtains
from whatever MJCF model the robot loaded, so the gains follow the model.

The law is the two-degree-of-freedom form (python-control ``statefbk`` style)

.. math::

    \\tau = \\operatorname{clip}\\big(-K (s - s_\\mathrm{ref}(v, \\omega)),
    \\ -\\tau_\\max, \\ \\tau_\\max\\big), \\qquad
    s_\\mathrm{ref} = (0, 0, v, \\omega),

where ``(v, omega)`` is the commanded forward velocity and yaw rate (the outer
loop's (v_a, w_a)). Driving straight at constant ``v`` upright needs no torque in
the model (no rolling resistance), so ``s_ref`` is an equilibrium and the law has
no steady-state error on level ground.

A slope, a drag or a mismatched model does need a steady torque, which the
proportional law can only give out of a steady speed error. With
``integral_weight > 0`` the design adds the integral of the forward-speed error
(LQI, a servo LQR) and the LQR weighs it like any other state:

.. math::

    x_{i,k+1} = x_{i,k} + \\Delta t\\,(v_k - v_{\\mathrm{ref},k}), \\qquad
    \\tau = \\operatorname{clip}\\big(-K (s - s_\\mathrm{ref}) - k_i\\,x_i\\big),

with ``(K, k_i)`` the LQR gain of the augmented model ``(s, x_i)``. The integrator
is frozen while a wheel saturates (anti-windup by conditional integration).

A commanded acceleration ``a`` (the shaper's, :mod:`twr.control.shaping`) adds the trim of a
steady acceleration on the same model (:func:`acceleration_trim`): the reference
leans by :math:`\\theta_a a` and each wheel adds :math:`\\tau_a a`, so that a speed
ramp is followed without the lag a proportional law needs to build its lean:

.. math::

    s_\\mathrm{ref} = (\\theta_a a, \\ 0, \\ v, \\ \\omega), \\qquad
    \\tau = \\tau_a a - K (s - s_\\mathrm{ref}) .

Balance comes first: the trim applies in full while the pitch is within
:attr:`BalanceController.trim_pitch_limit` and fades out by twice it. Beyond the
largest lean a commanded ramp needs, the robot is recovering from a disturbance (a
push), and a lean reference would only take the torque that rights it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import scipy.linalg

from twr.core.errors import ConfigError, DesignError
from twr.core.jit import njit

N_STATE = 4  # (pitch, pitch_rate, forward_velocity, yaw_rate), twr.model.robot.BALANCE_STATE
N_INPUT = 2  # (left, right) wheel torques, N m

DEFAULT_Q = (200.0, 1.0, 50.0, 10.0)
"""Default diagonal state weight: (1/rad^2, s^2/rad^2, s^2/m^2, s^2/rad^2).

Bryson-style: about 0.07 rad of pitch, 1 rad/s of pitch rate, 0.14 m/s of speed
error and 0.3 rad/s of yaw-rate error cost as much as 1 N m of torque (``R``).
"""
DEFAULT_R = (1.0, 1.0)
"""Default diagonal torque weight, 1/(N m)^2."""
DEFAULT_RATE_HZ = 500.0
N_AUGMENTED = N_STATE + 1
"""Design state with integral action: ``BALANCE_STATE`` then the integral of the speed
error, m (x_i, positive when the robot has run ahead of its speed reference)."""
_VELOCITY = 2  # index of forward_velocity in BALANCE_STATE


def _weight(value: Any, n: int, name: str, *, definite: bool) -> np.ndarray:
    """Returns a validated (n, n) weight from a diagonal (n,) or a full (n, n) array."""
    w = np.asarray(value, dtype=float)
    if w.shape == (n,):
        w = np.diag(w)
    if w.shape != (n, n):
        raise ConfigError(name, f"must be {n} diagonal entries or an {n}x{n} matrix, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ConfigError(name, f"must be finite, got {w.tolist()}")
    if not np.allclose(w, w.T):
        raise ConfigError(name, "must be symmetric")
    low = float(np.min(np.linalg.eigvalsh(w)))
    if definite and low <= 0.0:
        raise ConfigError(name, f"must be positive definite, got {w.tolist()}")
    if not definite and low < -1e-12 * max(1.0, float(np.max(np.abs(w)))):
        raise ConfigError(name, f"must be positive semidefinite, got {w.tolist()}")
    return w


def _positive(value: float, name: str) -> float:
    x = float(value)
    if not np.isfinite(x) or x <= 0.0:
        raise ConfigError(name, f"must be a positive finite number, got {value!r}")
    return x


def dlqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Returns the discrete LQR gain ``K`` and the Riccati solution ``P``.

    Minimizes :math:`\\sum_k s_k^T Q s_k + u_k^T R u_k` subject to
    :math:`s_{k+1} = A s_k + B u_k` with :math:`u = -K s`,

    .. math:: K = (R + B^T P B)^{-1} B^T P A .

    Raises
    ------
    DesignError
        The pair (A, B) is not stabilizable or the closed loop is not stable.
    """
    try:
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise DesignError(
            f"discrete Riccati equation has no stabilizing solution ({exc}); check that the "
            "model is linearized on a reduced state without cyclic coordinates and that the "
            "torques act on every state (stabilizable)"
        ) from None
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    rho = float(np.max(np.abs(np.linalg.eigvals(A - B @ K))))
    if not rho < 1.0:
        raise DesignError(
            f"closed loop unstable (spectral radius {rho:.6f} >= 1); increase the state weight Q "
            "or the inner-loop rate, or check the linearization"
        )
    return K, P


def acceleration_trim(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[float, float]:
    """Returns the trim (pitch rad, torque N m per wheel) per m/s^2 of steady acceleration.

    On the discrete model ``s+ = A s + B tau`` with equal wheel torques: the state
    whose pitch and pitch rate hold while the speed grows by ``a dt`` per step,
    :math:`(A - I)\\,s + B\\,(\\tau, \\tau)^T = (0, 0, \\Delta t, \\cdot)^T` per unit of
    ``a``, solved for (pitch, pitch rate, tau) at zero speed and yaw rate. For the
    planar wheeled inverted pendulum of :func:`wip_model` it is
    :math:`\\theta = a\\,(M h + r M_w) / (M g h)` with
    :math:`M_w = M + 2 m_w + 2 I_w / r^2` (the wheels' torque is :math:`r M_w a`):
    0.16 rad per m/s^2 for models/twr.xml.
    """
    a = np.asarray(A, dtype=float)
    b = np.asarray(B, dtype=float).sum(axis=1)
    step = a - np.eye(a.shape[0])
    lhs = np.column_stack([step[:3, 0], step[:3, 1], b[:3]])
    try:
        pitch, _, torque = np.linalg.solve(lhs, np.array([0.0, 0.0, dt]))
    except np.linalg.LinAlgError:
        message = "the model has no steady acceleration: is it a wheeled pendulum?"
        raise DesignError(message) from None
    return float(pitch), float(torque)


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
    a[n, _VELOCITY] = dt
    a[n, n] = 1.0
    b = np.zeros((n + 1, m))
    b[:n] = B
    return a, b


class BalanceController:
    """LQR inner loop: reduced state and (v, w) commands in, wheel torques out.

    Build it with :meth:`design` (or :func:`balance_controller_for`); the
    constructor takes a gain directly.

    Parameters
    ----------
    K : array (2, 4)
        State-feedback gain, N m per unit of each state of ``BALANCE_STATE``.
    rate_hz : float
        Update rate the gain was designed for, Hz (the caller holds the torques
        for ``1 / rate_hz`` s).
    torque_limit : float
        Per-wheel torque limit, N m; outputs are clipped to +-this.
    K_i : array (2,) or None, keyword-only
        Gain on the integral of the speed error, N m per m; None (the default)
        for the proportional law without integrator.
    reference_model : (A, B, K_ref) or None, keyword-only
        With ``K_i``: the discrete model (4x4, 4x2) and the gain (2x4) of the
        proportional loop whose response to the commands the integrator
        compares the robot with (see :meth:`step`); None compares with
        ``s_ref`` directly (textbook LQI).
    integral_limit : float, keyword-only
        Clamp of the integrator state, m (+-); infinite by default.
    trim : (float, float), keyword-only
        Pitch (rad) and torque per wheel (N m) per m/s^2 of commanded acceleration
        (:func:`acceleration_trim`); (0, 0), the default, ignores the acceleration.
    trim_pitch_limit : float, keyword-only
        Pitch, rad, up to which the trim applies in full (none from twice it on);
        infinite by default. The balancing plant sets the lean of its largest
        commanded acceleration.
    """

    def __init__(
        self,
        K: np.ndarray,
        *,
        rate_hz: float,
        torque_limit: float,
        K_i: np.ndarray | None = None,
        reference_model: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
        integral_limit: float = math.inf,
        trim: tuple[float, float] = (0.0, 0.0),
        trim_pitch_limit: float = math.inf,
    ):
        # The compiled law's inputs (lqi_torques): gains [K | K_i], the reference model
        # [[A | B], [K_ref | 0]], the scalars and the state. The properties below write
        # through to them, so a changed gain or limit takes effect at the next step.
        self._gains = np.zeros((N_INPUT, N_AUGMENTED))
        self._model_matrix = np.zeros((N_STATE + N_INPUT, N_STATE + N_INPUT))
        self._params = np.zeros(8)
        self._state = np.zeros(_N_LQI_STATE)
        self.K = K
        self.K_i = K_i
        self.integral_limit = integral_limit
        self.trim = trim
        self.trim_pitch_limit = trim_pitch_limit
        self._model: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if reference_model is not None:
            if K_i is None:
                raise ConfigError("reference_model", "needs the integral gain K_i")
            am, bm, km = (np.array(x, dtype=float) for x in reference_model)
            if am.shape != (N_STATE, N_STATE) or bm.shape != (N_STATE, N_INPUT):
                raise ConfigError("reference_model", f"A, B must be 4x4 and 4x2, got {am.shape}")
            if km.shape != (N_INPUT, N_STATE):
                raise ConfigError("reference_model", f"K_ref must be 2x4, got {km.shape}")
            self._model = (am, bm, km)
            self._model_matrix[:N_STATE] = np.hstack([am, bm])
            self._model_matrix[N_STATE:, :N_STATE] = km
        self.rate_hz = _positive(rate_hz, "rate_hz")
        self.torque_limit = torque_limit
        self._params[_DT] = 1.0 / self.rate_hz
        self._params[_HAS_MODEL] = float(self._model is not None)
        self.A: np.ndarray | None = None
        self.B: np.ndarray | None = None
        self.Q: np.ndarray | None = None
        self.R: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.integral_weight = 0.0

    @classmethod
    def design(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        dt: float,
        *,
        Q: Sequence[float] | np.ndarray = DEFAULT_Q,
        R: Sequence[float] | np.ndarray = DEFAULT_R,
        torque_limit: float,
        integral_weight: float = 0.0,
        integral_torque: float | None = None,
    ) -> BalanceController:
        """Returns the LQR controller of the discrete model ``s+ = A s + B tau``.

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
            Weight of the integral of the speed error x_i, 1/m^2 (same scale as
            ``Q``: 1/sqrt(weight) m of accumulated speed error costs as much as
            1 N m of torque). 0 (the default) designs the proportional law on
            ``(A, B)`` alone. > 0 designs ``(K, K_i)`` on :func:`augment_integral`
            with ``Q_aug = diag(Q, integral_weight)`` (:attr:`P` is then 5x5) and
            keeps the proportional law as the reference model (see :meth:`step`).
        integral_torque : float or None, keyword-only
            Largest torque the integrator may command per wheel, N m (clamps
            :attr:`integral` at ``integral_torque / max |K_i|``); None (the
            default) for no clamp. A clamp does not separate a slope from a push:
            on a 5 deg slope the integrator settles at 2.5 N m (it cancels the
            proportional reaction to the 7.7 deg lean the slope needs, and the net
            torque is 0.18 N m), while a half-maximum push winds it to 2.8 N m.

        Raises
        ------
        ConfigError
            Bad shapes or weights.
        DesignError
            No stabilizing gain (see :func:`dlqr`).
        """
        a = np.asarray(A, dtype=float)
        b = np.asarray(B, dtype=float)
        if a.shape != (N_STATE, N_STATE) or b.shape != (N_STATE, N_INPUT):
            raise ConfigError("A, B", f"must be 4x4 and 4x2, got {a.shape} and {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ConfigError("A, B", "must be finite")
        dt = _positive(dt, "dt")
        q = _weight(Q, N_STATE, "Q", definite=False)
        r = _weight(R, N_INPUT, "R", definite=True)
        w = float(integral_weight)
        if not np.isfinite(w) or w < 0.0:
            raise ConfigError(
                "integral_weight", f"must be a finite number >= 0 (1/m^2), got {integral_weight!r}"
            )
        if w == 0.0:
            K, P = dlqr(a, b, q, r)
            ctrl = cls(K, rate_hz=1.0 / dt, torque_limit=torque_limit)
        else:
            clamp = math.inf
            if integral_torque is not None:
                clamp = _positive(integral_torque, "integral_torque")
            K_ref, _ = dlqr(a, b, q, r)
            a_aug, b_aug = augment_integral(a, b, dt)
            K, P = dlqr(a_aug, b_aug, scipy.linalg.block_diag(q, w), r)
            ctrl = cls(
                K[:, :N_STATE],
                rate_hz=1.0 / dt,
                torque_limit=torque_limit,
                K_i=K[:, N_STATE],
                reference_model=(a, b, K_ref),
                integral_limit=clamp / float(np.max(np.abs(K[:, N_STATE]))),
            )
        ctrl.trim = acceleration_trim(a, b, dt)
        ctrl.A, ctrl.B, ctrl.Q, ctrl.R, ctrl.P = a, b, q, r, P
        ctrl.integral_weight = w
        return ctrl

    @property
    def K(self) -> np.ndarray:
        """Returns the state-feedback gain (2, 4), N m per unit of each state (read-only)."""
        return self._K

    @K.setter
    def K(self, value: np.ndarray) -> None:
        gain = np.array(value, dtype=float)
        if gain.shape != (N_INPUT, N_STATE) or not np.all(np.isfinite(gain)):
            raise ConfigError("K", f"must be a finite {N_INPUT}x{N_STATE} array, got {gain.shape}")
        # Read-only, so the compiled law's copy cannot go stale.
        gain.setflags(write=False)
        self._K = gain
        self._gains[:, :N_STATE] = gain

    @property
    def command_gain(self) -> np.ndarray:
        """Returns the gain (2, 4) that shapes the response to (v_ref, w_ref).

        With integral action that is the reference model's proportional gain: on the
        nominal model the robot follows the model exactly and the integrator stays at
        zero, so small-signal command responses are those of the proportional design.
        """
        return self._K if self._model is None else self._model[2]

    @property
    def reference_model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Returns the reference model (A, B, K_ref) of the integral law, or None."""
        return self._model

    @property
    def K_i(self) -> np.ndarray | None:
        """Returns the integral gain (2,), N m per m of speed-error integral, or None."""
        return self._K_i

    @K_i.setter
    def K_i(self, value: np.ndarray | None) -> None:
        if value is None:
            self._K_i = None
            self._gains[:, N_STATE] = 0.0
            self._params[_HAS_INTEGRAL] = 0.0
            return
        gain = np.array(value, dtype=float)
        if gain.shape != (N_INPUT,) or not np.all(np.isfinite(gain)):
            raise ConfigError("K_i", f"must be a finite array of {N_INPUT}, got {gain.shape}")
        gain.setflags(write=False)
        self._K_i = gain
        self._gains[:, N_STATE] = gain
        self._params[_HAS_INTEGRAL] = 1.0

    @property
    def trim(self) -> tuple[float, float]:
        """Returns the pitch (rad) and wheel torque (N m) per m/s^2 of commanded acceleration."""
        return float(self._params[_TRIM_PITCH]), float(self._params[_TRIM_TORQUE])

    @trim.setter
    def trim(self, value: tuple[float, float]) -> None:
        try:
            values = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            values = np.zeros(0)
        if values.shape != (2,) or not np.all(np.isfinite(values)):
            raise ConfigError("trim", f"must be two finite numbers, got {value!r}")
        self._params[_TRIM_PITCH], self._params[_TRIM_TORQUE] = values

    @property
    def trim_pitch_limit(self) -> float:
        """Returns the pitch, rad, up to which the trim applies in full."""
        return float(self._params[_TRIM_PITCH_LIMIT])

    @trim_pitch_limit.setter
    def trim_pitch_limit(self, value: float) -> None:
        limit = float(value)
        if not limit > 0.0:
            raise ConfigError("trim_pitch_limit", f"must be > 0 rad, got {value!r}")
        self._params[_TRIM_PITCH_LIMIT] = limit

    @property
    def torque_limit(self) -> float:
        """Returns the per-wheel torque limit, N m."""
        return float(self._params[_TORQUE_LIMIT])

    @torque_limit.setter
    def torque_limit(self, value: float) -> None:
        self._params[_TORQUE_LIMIT] = _positive(value, "torque_limit")

    @property
    def integral_limit(self) -> float:
        """Returns the clamp of the integrator state, m (+-)."""
        return float(self._params[_INTEGRAL_LIMIT])

    @integral_limit.setter
    def integral_limit(self, value: float) -> None:
        limit = float(value)
        if not limit > 0.0:
            raise ConfigError("integral_limit", f"must be > 0 m, got {value!r}")
        self._params[_INTEGRAL_LIMIT] = limit

    @property
    def dt(self) -> float:
        """Returns the update period, s."""
        return float(self._params[_DT])

    def closed_loop_poles(self) -> np.ndarray:
        """Returns the discrete closed-loop eigenvalues (needs a designed controller).

        Those of A - B K, or of the augmented loop (5 of them) with an integrator.
        """
        if self.A is None or self.B is None:
            raise DesignError("controller was built from a gain, not designed from (A, B)")
        if self._K_i is None:
            return np.linalg.eigvals(self.A - self.B @ self.K)
        a, b = augment_integral(self.A, self.B, self.dt)
        return np.linalg.eigvals(a - b @ np.column_stack([self.K, self._K_i]))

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
        """Returns the reference model's state (``BALANCE_STATE`` order), None before a step."""
        if not self._state[_STARTED]:
            return None
        return self._state[_MODEL : _MODEL + N_STATE].tolist()

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns the arrays :func:`lqi_torques` takes: gains, model, scalars and state."""
        return self._gains, self._model_matrix, self._params, self._state

    @staticmethod
    def reference(v_ref: float | np.ndarray, w_ref: float | np.ndarray) -> np.ndarray:
        """Returns s_ref = (0, 0, v_ref, w_ref), shape (..., 4)."""
        v = np.asarray(v_ref, dtype=float)
        w = np.asarray(w_ref, dtype=float)
        v, w = np.broadcast_arrays(v, w)
        zero = np.zeros_like(v)
        return np.stack([zero, zero, v, w], axis=-1)

    def step(
        self, s: Sequence[float], v_ref: float, w_ref: float, a_ref: float = 0.0
    ) -> np.ndarray:
        """Returns the (left, right) wheel torques, N m, for the reduced state ``s``.

        The law is :func:`lqi_torques`; ``s`` is in ``BALANCE_STATE`` order, ``v_ref``
        in m/s, ``w_ref`` in rad/s and the commanded acceleration ``a_ref`` in m/s^2.
        :attr:`saturated` then tells whether a wheel hit the limit.
        """
        s0, s1, s2, s3 = (float(x) for x in s)
        v, w, a = float(v_ref), float(w_ref), float(a_ref)
        left, right = lqi_torques(*self.kernel_inputs, s0, s1, s2, s3, v, w, a)
        return np.array([left, right])


# Layout of the LQI's scalar and state arrays (the compiled function's inputs).
_DT, _TORQUE_LIMIT, _INTEGRAL_LIMIT, _HAS_INTEGRAL, _HAS_MODEL = range(5)
_TRIM_PITCH, _TRIM_TORQUE, _TRIM_PITCH_LIMIT = 5, 6, 7
_INTEGRAL, _STARTED, _MODEL, _SATURATED = 0, 1, 2, 6
_N_LQI_STATE = 7
LQI_SATURATED = _SATURATED
"""Index of the saturation flag (1.0 when a wheel hit its limit) in the LQI's state array."""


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
    (:attr:`BalanceController.trim`), :math:`s_\\mathrm{ref} = (\\theta_a a, 0, v, \\omega)`,
    in full while :math:`|\\theta| \\le \\theta_\\mathrm{lim}` (the trim pitch limit),
    scaled by :math:`2 - |\\theta| / \\theta_\\mathrm{lim}` up to twice it, none beyond:

    - with a reference model (what :meth:`BalanceController.design` builds),
      ``(x_d, u_d)`` is the response of the proportional loop to the same commands,
      :math:`x_{d,k+1} = A x_{d,k} + B u_{d,k}`,
      :math:`u_{d,k} = \\operatorname{clip}(\\tau_a a - K_\\mathrm{ref}(x_{d,k} -
      s_\\mathrm{ref}))`,
      started at the state of the first step. On the nominal model the robot
      follows it exactly and the integrator stays at zero: only a disturbance or a
      model error winds it, never the (non-minimum-phase) lag of the speed response,
      which the outer loop's position feedback already corrects;
    - without, :math:`x_d = s_\\mathrm{ref}`, :math:`u_d = \\tau_a a` (textbook LQI).

    Anti-windup: the integrator does not advance when that would drive a saturated
    wheel further into its limit (conditional integration), and it is clamped to
    +- the integral limit. Outputs are limited by :func:`allocate_torques`.

    Inputs are :attr:`BalanceController.kernel_inputs`, the state ``s`` in
    ``BALANCE_STATE`` order and the references (m/s, rad/s, m/s^2).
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


class _Linearizable(Protocol):
    torque_limit: float

    def linearize(self, dt: float, speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]: ...


def balance_controller_for(
    robot: _Linearizable,
    rate_hz: float = DEFAULT_RATE_HZ,
    *,
    speed: float = 0.0,
    integral_weight: float = 0.0,
    **kw: Any,
) -> BalanceController:
    """Returns the LQR balance controller designed on ``robot``'s own model.

    Parameters
    ----------
    robot : twr.model.robot.Robot (duck-typed)
        Anything with ``linearize(dt, speed) -> (A, B)`` and ``torque_limit``.
    rate_hz : float
        Inner-loop rate, Hz; ``1 / rate_hz`` must be a multiple of the physics step.
    speed : float, keyword-only
        Forward speed of the linearization point, m/s.
    integral_weight : float, keyword-only
        Weight of the speed-error integral, 1/m^2; 0 (the default) for no integrator.
    **kw
        ``Q``, ``R``, ``integral_torque`` (and ``torque_limit`` to override the
        actuator's) for :meth:`BalanceController.design`; anything else is an error.
    """
    unknown = set(kw) - {"Q", "R", "torque_limit", "integral_torque"}
    if unknown:
        raise TypeError(f"unknown keyword argument(s): {sorted(unknown)}")
    rate = _positive(rate_hz, "rate_hz")
    dt = 1.0 / rate
    try:
        A, B = robot.linearize(dt, speed)
    except ValueError as exc:
        raise ConfigError("rate_hz", str(exc)) from None
    kw.setdefault("torque_limit", robot.torque_limit)
    return BalanceController.design(A, B, dt, integral_weight=integral_weight, **kw)


def wip_model(
    *,
    body_mass: float,
    body_com_height: float,
    body_pitch_inertia: float,
    body_yaw_inertia: float,
    wheel_mass: float,
    wheel_radius: float,
    wheel_spin_inertia: float,
    wheel_yaw_inertia: float,
    track_width: float,
    gravity: float = 9.81,
) -> tuple[np.ndarray, np.ndarray]:
    """Returns the continuous linear wheeled-inverted-pendulum model (A_c, B_c).

    Planar Lagrangian model (Grasser et al. 2002 "JOE"; Kim & Kwon 2015) with rigid
    rolling wheels, linearized upright, in ``BALANCE_STATE`` order and per N m of
    (left, right) wheel torque. With ``h`` the body COM height above the axle, ``x``
    the axle travel, ``theta`` the pitch and ``tau = tau_l + tau_r`` (torque on the
    wheels, reaction on the body):

    .. math::

        \\begin{bmatrix} M + 2 m_w + 2 I_w / r^2 & M h \\\\ M h & I_b + M h^2 \\end{bmatrix}
        \\begin{bmatrix} \\ddot x \\\\ \\ddot\\theta \\end{bmatrix}
        = \\begin{bmatrix} \\tau / r \\\\ M g h \\theta - \\tau \\end{bmatrix},
        \\qquad
        J \\ddot\\psi = \\frac{b}{2 r} (\\tau_r - \\tau_l),

    with :math:`J = I_{b,z} + 2 (I_{w,z} + m_w b^2 / 4) + 2 I_w b^2 / (4 r^2)`.

    Parameters are SI: masses kg, lengths m (``body_com_height`` above the axle),
    inertias kg m^2 about the respective centres of mass.
    """
    M, h, r, b = body_mass, body_com_height, wheel_radius, track_width
    mass = np.array(
        [
            [M + 2 * wheel_mass + 2 * wheel_spin_inertia / r**2, M * h],
            [M * h, body_pitch_inertia + M * h**2],
        ]
    )
    inv = np.linalg.inv(mass)
    gravity_col = inv @ np.array([0.0, M * gravity * h])  # d(xdd, thdd) / d theta
    torque_col = inv @ np.array([1.0 / r, -1.0])  # d(xdd, thdd) / d tau
    J = (
        body_yaw_inertia
        + 2 * (wheel_yaw_inertia + wheel_mass * b**2 / 4)
        + 2 * wheel_spin_inertia * b**2 / (4 * r**2)
    )
    yaw_gain = b / (2 * r * J)
    A = np.zeros((N_STATE, N_STATE))
    A[0, 1] = 1.0
    A[1, 0] = gravity_col[1]
    A[2, 0] = gravity_col[0]
    B = np.zeros((N_STATE, N_INPUT))
    B[1, :] = torque_col[1]
    B[2, :] = torque_col[0]
    B[3, :] = (-yaw_gain, yaw_gain)
    return A, B


def discretize_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Returns the zero-order-hold discretization of ``x' = A x + B u`` over ``dt`` s.

    .. math:: A_d = e^{A\\,dt}, \\qquad B_d = \\int_0^{dt} e^{A t} dt \\, B,

    computed together as the exponential of the block matrix [[A, B], [0, 0]] dt.
    """
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    e = scipy.linalg.expm(block * dt)
    return e[:n, :n], e[:n, n:]

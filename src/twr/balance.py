"""Inner loop: LQR balance and velocity controller of the balancing robot.

The controller works on the reduced state ``s`` of :data:`twr.robot.BALANCE_STATE`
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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import scipy.linalg

from twr.errors import ConfigError, DesignError

N_STATE = 4  # (pitch, pitch_rate, forward_velocity, yaw_rate), twr.robot.BALANCE_STATE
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

_SCALARS = (float, int)  # one command (numpy float64 and bool are subclasses), not a batch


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
    ):
        self.K = K
        self.K_i = K_i
        self.integral_limit = float(integral_limit)
        if not self.integral_limit > 0.0:
            raise ConfigError("integral_limit", f"must be > 0 m, got {integral_limit!r}")
        self._model_rows: tuple[tuple[float, ...], ...] | None = None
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
            # Rows of [A | B] and of K_ref as floats, for the single-state path.
            self._model_rows = tuple(tuple(r) for r in np.hstack([am, bm]).tolist()) + tuple(
                tuple(r) for r in km.tolist()
            )
        self.rate_hz = _positive(rate_hz, "rate_hz")
        self.torque_limit = _positive(torque_limit, "torque_limit")
        self._dt = 1.0 / self.rate_hz
        self.A: np.ndarray | None = None
        self.B: np.ndarray | None = None
        self.Q: np.ndarray | None = None
        self.R: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.integral_weight = 0.0
        self.saturated: bool | np.ndarray = False
        self.integral: float | np.ndarray = 0.0
        """Integral of the speed error x_i, m: a float, or (N,) after batch steps."""
        self.model_state: list[float] | np.ndarray | None = None
        """State of the reference model, ``BALANCE_STATE`` order (None until the first step)."""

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
        # Read-only, so the float copy that the single-state path uses cannot go stale.
        gain.setflags(write=False)
        self._K = gain
        self._k_rows = tuple(tuple(row) for row in gain.tolist())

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
            self._K_i, self._ki_pair = None, None
            return
        gain = np.array(value, dtype=float)
        if gain.shape != (N_INPUT,) or not np.all(np.isfinite(gain)):
            raise ConfigError("K_i", f"must be a finite array of {N_INPUT}, got {gain.shape}")
        gain.setflags(write=False)
        self._K_i = gain
        self._ki_pair = tuple(gain.tolist())

    @property
    def dt(self) -> float:
        """Returns the update period, s."""
        return 1.0 / self.rate_hz

    def closed_loop_poles(self) -> np.ndarray:
        """Returns the discrete closed-loop eigenvalues (needs a designed controller).

        Those of A - B K, or of the augmented loop (5 of them) with an integrator.
        """
        if self.A is None or self.B is None:
            raise DesignError("controller was built from a gain, not designed from (A, B)")
        if self._K_i is None:
            return np.linalg.eigvals(self.A - self.B @ self.K)
        a, b = augment_integral(self.A, self.B, self._dt)
        return np.linalg.eigvals(a - b @ np.column_stack([self.K, self._K_i]))

    def reset(self) -> None:
        """Forgets the saturation flag, zeroes the integrator and restarts the reference model."""
        self.saturated = False
        self.integral = 0.0
        self.model_state = None

    @staticmethod
    def reference(v_ref: float | np.ndarray, w_ref: float | np.ndarray) -> np.ndarray:
        """Returns s_ref = (0, 0, v_ref, w_ref), shape (..., 4)."""
        v = np.asarray(v_ref, dtype=float)
        w = np.asarray(w_ref, dtype=float)
        v, w = np.broadcast_arrays(v, w)
        zero = np.zeros_like(v)
        return np.stack([zero, zero, v, w], axis=-1)

    def step(
        self, s: np.ndarray, v_ref: float | np.ndarray, w_ref: float | np.ndarray
    ) -> np.ndarray:
        """Returns the (left, right) wheel torques, N m, for state(s) ``s``.

        Without integrator, :math:`\\tau = -K (s - s_\\mathrm{ref})`. With one, the
        law is the two-degree-of-freedom form :math:`\\tau = u_d - K (s - x_d) - k_i x_i`
        about a desired trajectory ``(x_d, u_d)``, and the integrator advances by
        :math:`\\Delta t\\,(v - v_d)`, ``v_d`` the forward velocity of ``x_d``:

        - with a reference model (what :meth:`design` builds), ``(x_d, u_d)`` is the
          response of the proportional loop to the same commands,
          :math:`x_{d,k+1} = A x_{d,k} + B u_{d,k}`,
          :math:`u_{d,k} = \\operatorname{clip}(-K_\\mathrm{ref}(x_{d,k} - s_\\mathrm{ref}))`,
          started at the state of the first step. On the nominal model the robot
          follows it exactly and the integrator stays at zero: only a disturbance
          or a model error winds it, never the (non-minimum-phase) lag of the speed
          response, which the outer loop's position feedback already corrects;
        - without, :math:`x_d = s_\\mathrm{ref}`, :math:`u_d = 0` (textbook LQI).

        Anti-windup: the integrator does not advance when that would drive a
        saturated wheel further into its limit (conditional integration), and it
        is clamped to +-:attr:`integral_limit` (infinite unless ``integral_torque`` is given).

        Parameters
        ----------
        s : array (4,) or (N, 4)
            Reduced state(s) in ``BALANCE_STATE`` order.
        v_ref, w_ref : float or array (N,)
            Commanded forward velocity, m/s, and yaw rate, rad/s.

        Returns
        -------
        array (2,) or (N, 2)
            Torques clipped to +-``torque_limit``; :attr:`saturated` is a bool
            (or an (N,) bool array) telling whether a wheel hit the limit.

        Raises
        ------
        ValueError
            With an integrator, the batch size changed without :meth:`reset`.
        """
        if (
            type(s) is np.ndarray
            and s.shape == (N_STATE,)
            and isinstance(v_ref, _SCALARS)
            and isinstance(w_ref, _SCALARS)
            and type(self.integral) is float
        ):
            return np.array(self.step_one(s.tolist(), float(v_ref), float(w_ref)))
        state = np.asarray(s, dtype=float)
        s_ref = self.reference(v_ref, w_ref)
        limit = self.torque_limit
        if self._K_i is None:
            error = state - s_ref
            raw = -error @ self.K.T  # tau = -K (s - s_ref)
            sat = np.any(np.abs(raw) >= limit, axis=-1)
            self.saturated = bool(sat) if sat.ndim == 0 else sat
            return np.clip(raw, -limit, limit)
        batch = np.broadcast_shapes(state.shape, s_ref.shape)[:-1]
        xi = np.asarray(self.integral, dtype=float)
        if xi.shape not in ((), batch):
            raise ValueError(
                f"integrator holds {xi.shape} states, step got {batch}; "
                "call reset() before changing the batch"
            )
        if self._model is None:
            x_d, u_d = s_ref, 0.0
        else:
            am, bm, km = self._model
            x_d = np.broadcast_to(
                state if self.model_state is None else self.model_state, batch + (N_STATE,)
            )
            u_d = np.clip(-(x_d - s_ref) @ km.T, -limit, limit)
            self.model_state = x_d @ am.T + u_d @ bm.T
        error = state - x_d
        raw = u_d - error @ self.K.T - xi[..., None] * self._K_i
        d = self._dt * error[..., _VELOCITY]
        push = -d[..., None] * self._K_i  # torque change the increment would bring
        windup = np.any(((raw >= limit) & (push > 0)) | ((raw <= -limit) & (push < 0)), axis=-1)
        lim = self.integral_limit
        new = np.where(windup, xi, np.clip(xi + d, -lim, lim))
        self.integral = float(new) if new.ndim == 0 else new
        sat = np.any(np.abs(raw) >= limit, axis=-1)
        self.saturated = bool(sat) if sat.ndim == 0 else sat
        return np.clip(raw, -limit, limit)

    def step_one(self, s: Sequence[float], v_ref: float, w_ref: float) -> tuple[float, float]:
        """Returns :meth:`step` for one state as (left, right) floats, in float arithmetic.

        The inner loop calls this 500 times per simulated second; numpy's
        per-call overhead on (4,) arrays cost more than the physics (issue 6).
        """
        if self._ki_pair is not None:
            return self._step_one_integral(s, v_ref, w_ref)
        e = (s[0], s[1], s[2] - v_ref, s[3] - w_ref)  # s - s_ref, s_ref = (0, 0, v, w)
        (k0, k1, k2, k3), (j0, j1, j2, j3) = self._k_rows
        left = -(k0 * e[0] + k1 * e[1] + k2 * e[2] + k3 * e[3])
        right = -(j0 * e[0] + j1 * e[1] + j2 * e[2] + j3 * e[3])
        limit = self.torque_limit
        self.saturated = abs(left) >= limit or abs(right) >= limit
        return min(max(left, -limit), limit), min(max(right, -limit), limit)

    def _step_one_integral(
        self, s: Sequence[float], v_ref: float, w_ref: float
    ) -> tuple[float, float]:
        """Returns :meth:`step` for one state with the integrator, in float arithmetic."""
        limit = self.torque_limit
        rows = self._model_rows
        if rows is None:
            x_d, ul, ur = (0.0, 0.0, v_ref, w_ref), 0.0, 0.0
        else:
            x_d = s if self.model_state is None else self.model_state
            m = (x_d[0], x_d[1], x_d[2] - v_ref, x_d[3] - w_ref)  # x_d - s_ref
            (k0, k1, k2, k3), (j0, j1, j2, j3) = rows[4], rows[5]
            ul = -(k0 * m[0] + k1 * m[1] + k2 * m[2] + k3 * m[3])
            ur = -(j0 * m[0] + j1 * m[1] + j2 * m[2] + j3 * m[3])
            ul = min(max(ul, -limit), limit)
            ur = min(max(ur, -limit), limit)
            self.model_state = [
                a0 * x_d[0] + a1 * x_d[1] + a2 * x_d[2] + a3 * x_d[3] + b0 * ul + b1 * ur
                for a0, a1, a2, a3, b0, b1 in rows[:4]
            ]
        e = (s[0] - x_d[0], s[1] - x_d[1], s[2] - x_d[2], s[3] - x_d[3])
        (k0, k1, k2, k3), (j0, j1, j2, j3) = self._k_rows
        i0, i1 = self._ki_pair
        xi = self.integral
        left = ul - (k0 * e[0] + k1 * e[1] + k2 * e[2] + k3 * e[3]) - i0 * xi
        right = ur - (j0 * e[0] + j1 * e[1] + j2 * e[2] + j3 * e[3]) - i1 * xi
        # Anti-windup: no integration that would push a saturated wheel further.
        d = self._dt * e[2]
        pl, pr = -i0 * d, -i1 * d
        if not (
            (left >= limit and pl > 0.0)
            or (left <= -limit and pl < 0.0)
            or (right >= limit and pr > 0.0)
            or (right <= -limit and pr < 0.0)
        ):
            lim = self.integral_limit
            self.integral = min(max(xi + d, -lim), lim)
        self.saturated = abs(left) >= limit or abs(right) >= limit
        return min(max(left, -limit), limit), min(max(right, -limit), limit)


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
    robot : twr.robot.Robot (duck-typed)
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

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
no steady-state error.
"""

from __future__ import annotations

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
    """

    def __init__(self, K: np.ndarray, *, rate_hz: float, torque_limit: float):
        self.K = K
        self.rate_hz = _positive(rate_hz, "rate_hz")
        self.torque_limit = _positive(torque_limit, "torque_limit")
        self.A: np.ndarray | None = None
        self.B: np.ndarray | None = None
        self.Q: np.ndarray | None = None
        self.R: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.saturated: bool | np.ndarray = False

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
        K, P = dlqr(a, b, q, r)
        ctrl = cls(K, rate_hz=1.0 / dt, torque_limit=torque_limit)
        ctrl.A, ctrl.B, ctrl.Q, ctrl.R, ctrl.P = a, b, q, r, P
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
    def dt(self) -> float:
        """Returns the update period, s."""
        return 1.0 / self.rate_hz

    def closed_loop_poles(self) -> np.ndarray:
        """Returns the discrete closed-loop eigenvalues of A - B K (needs a designed controller)."""
        if self.A is None or self.B is None:
            raise DesignError("controller was built from a gain, not designed from (A, B)")
        return np.linalg.eigvals(self.A - self.B @ self.K)

    def reset(self) -> None:
        """Forgets the saturation flag (the law itself has no memory)."""
        self.saturated = False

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
        """
        if (
            type(s) is np.ndarray
            and s.shape == (N_STATE,)
            and isinstance(v_ref, _SCALARS)
            and isinstance(w_ref, _SCALARS)
        ):
            return self._step_single(s.tolist(), float(v_ref), float(w_ref))
        state = np.asarray(s, dtype=float)
        error = state - self.reference(v_ref, w_ref)
        raw = -error @ self.K.T  # tau = -K (s - s_ref)
        sat = np.any(np.abs(raw) >= self.torque_limit, axis=-1)
        self.saturated = bool(sat) if sat.ndim == 0 else sat
        return np.clip(raw, -self.torque_limit, self.torque_limit)

    def _step_single(self, s: list[float], v_ref: float, w_ref: float) -> np.ndarray:
        """Returns :meth:`step` for one state, in float arithmetic.

        The inner loop calls this 500 times per simulated second; numpy's
        per-call overhead on (4,) arrays cost more than the physics (issue 6).
        """
        e = (s[0], s[1], s[2] - v_ref, s[3] - w_ref)  # s - s_ref, s_ref = (0, 0, v, w)
        (k0, k1, k2, k3), (j0, j1, j2, j3) = self._k_rows
        left = -(k0 * e[0] + k1 * e[1] + k2 * e[2] + k3 * e[3])
        right = -(j0 * e[0] + j1 * e[1] + j2 * e[2] + j3 * e[3])
        limit = self.torque_limit
        self.saturated = abs(left) >= limit or abs(right) >= limit
        return np.array([min(max(left, -limit), limit), min(max(right, -limit), limit)])


class _Linearizable(Protocol):
    torque_limit: float

    def linearize(self, dt: float, speed: float = 0.0) -> tuple[np.ndarray, np.ndarray]: ...


def balance_controller_for(
    robot: _Linearizable,
    rate_hz: float = DEFAULT_RATE_HZ,
    *,
    speed: float = 0.0,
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
    **kw
        ``Q``, ``R`` (and ``torque_limit`` to override the actuator's) for
        :meth:`BalanceController.design`; anything else is an error.
    """
    unknown = set(kw) - {"Q", "R", "torque_limit"}
    if unknown:
        raise TypeError(f"unknown keyword argument(s): {sorted(unknown)}")
    rate = _positive(rate_hz, "rate_hz")
    dt = 1.0 / rate
    try:
        A, B = robot.linearize(dt, speed)
    except ValueError as exc:
        raise ConfigError("rate_hz", str(exc)) from None
    kw.setdefault("torque_limit", robot.torque_limit)
    return BalanceController.design(A, B, dt, **kw)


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

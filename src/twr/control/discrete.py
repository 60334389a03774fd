"""Discrete-time LQR design and zero-order-hold discretisation.

python-control's ``dlqr`` and ``c2d(..., "zoh")`` on numpy and scipy, with the checks of
a design: weights of the right shape and sign, a stabilizing gain or a
:class:`~twr.core.errors.DesignError` that says what to change.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from twr.core.errors import ConfigError, DesignError


def weight(value: Any, n: int, name: str, *, definite: bool) -> np.ndarray:
    """Returns a validated (n, n) weight from a diagonal (n,) or a full (n, n) array.

    Raises
    ------
    ConfigError
        Naming ``name``: a wrong shape, a non-finite or asymmetric matrix, or one that
        is not positive definite (``definite``) or semidefinite (otherwise).
    """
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


def positive(value: float, name: str) -> float:
    """Returns ``value`` as a float, or raises a :class:`ConfigError` naming ``name`` if it
    is not a positive finite number."""
    x = float(value)
    if not np.isfinite(x) or x <= 0.0:
        raise ConfigError(name, f"must be a positive finite number, got {value!r}")
    return x


def dlqr(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Returns the discrete LQR gain ``K``, the Riccati solution ``P`` and the closed-loop
    eigenvalues of ``A - B K``.

    Minimizes :math:`\\sum_k s_k^T Q s_k + u_k^T R u_k` subject to
    :math:`s_{k+1} = A s_k + B u_k` with :math:`u = -K s`,

    .. math:: K = (R + B^T P B)^{-1} B^T P A ,

    and the cost from :math:`s_0` is :math:`s_0^T P s_0`.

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
    poles = np.linalg.eigvals(A - B @ K)
    rho = float(np.max(np.abs(poles)))
    if not rho < 1.0:
        raise DesignError(
            f"closed loop unstable (spectral radius {rho:.6f} >= 1); increase the state weight Q "
            "or the inner-loop rate, or check the linearization"
        )
    return K, P, poles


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

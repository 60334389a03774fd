"""The LQR tracking law of the paper: its gain, and u = u_q - K z as a kernel.

The law is the two-degree-of-freedom form of eq. (32),

.. math:: u = u_q - K z,\\qquad z = R_{AI} (\\xi_b - \\xi_a),

with ``K = R^{-1} B^T P`` from the algebraic Riccati equation (45)-(47) of the error
dynamics (27)-(31) linearized at z_q = 0, u_q = (v_q, w_q), v_b = v_q. :func:`lqr_gain`
designs K with scipy at any such point; at a point (v, 0) the gain has a closed form
(:func:`speed_gain`), which the scheduled law evaluates at every call.

:func:`lqr_law` is the arithmetic of the paper, feedforward and scheduled laws, on the
packed array of :func:`pack_gains`: floats and a float64 array in, a command out, no
scipy and no Python objects, so that a compiled loop can call it.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from twr.core.errors import ConfigError, DesignError
from twr.core.jit import njit
from twr.core.kinematics import Array, error_jacobians

PAPER_Q = (300.0, 500.0, 100.0)
"""Diagonal of the state weight Q of eq. (53)."""

PAPER_R = (10.0, 1.0)
"""Diagonal of the input weight R of eq. (53)."""

PAPER_DESIGN_POINT = (1.0, 0.0)
"""The design point (v_q m/s, w_q rad/s) of eq. (52)."""

SCHEDULE_MIN_SPEED = 0.1
"""Speed, m/s, below which the scheduled gain is designed at this speed (with the sign
of v_b): at v = 0 the lateral error has no input and the gain would vanish."""

# Layout of the array pack_gains returns: the design point (v_q, w_q), K and the gain
# for driving backwards (each row-major, 2 x 3), the diagonals of Q and R.
_V_Q, _W_Q, _K, _K_REVERSE, _Q, _R = 0, 1, 2, 8, 14, 17
_N_GAINS = 19


def check_weights(q: Sequence[float], r: Sequence[float]) -> tuple[tuple, tuple]:
    """Returns the LQR weights Q (3 finite values >= 0) and R (2 finite values > 0) as
    tuples of floats; a bad one is a ConfigError naming ``controller.Q`` or ``controller.R``."""
    q = tuple(float(x) for x in q)
    r = tuple(float(x) for x in r)
    if len(q) != 3 or not all(math.isfinite(x) and x >= 0.0 for x in q):
        raise ConfigError("controller.Q", f"needs 3 finite values >= 0, got {list(q)}")
    if len(r) != 2 or not all(math.isfinite(x) and x > 0.0 for x in r):
        raise ConfigError(
            "controller.R", f"must be positive definite: 2 finite values > 0, got {list(r)}"
        )
    return q, r


def lqr_gain(
    v_q: float, w_q: float, q: Sequence[float] = PAPER_Q, r: Sequence[float] = PAPER_R
) -> tuple[Array, Array]:
    """Returns the LQR gain K and closed-loop eigenvalues of the linearized error dynamics.

    The linearization (27)-(28) is taken at z_q = 0, u_q = (v_q, w_q), v_b = v_q.

    Raises
    ------
    DesignError
        If the pair (A, B) is not stabilizable at this point (v_q = w_q = 0) or
        the closed loop is not stable.
    """
    # scipy's Riccati solver, called as python-control's lqr calls it without slycot
    # (tests/test_tracking.py compares the gains with control.lqr). Not control.lqr
    # itself: importing python-control is slow, and with slycot installed its result
    # would depend on that optional package.
    a, b = error_jacobians(np.zeros(3), np.array([v_q, w_q]), v_q)
    if np.linalg.matrix_rank(np.hstack([b, a @ b, a @ (a @ b)])) < 3:  # as control.ctrb
        raise DesignError(
            f"error dynamics uncontrollable at (v, w) = ({v_q:g} m/s, {w_q:g} rad/s): "
            "the lateral error cannot be corrected without forward or turning motion"
        )
    try:
        q_mat, r_mat = (np.diag(np.asarray(w, dtype=float)) for w in (q, r))
        # Weights far apart in scale leave the solver on the edge of its precision: its
        # numpy warnings become this error, never lines of their own.
        with warnings.catch_warnings(), np.errstate(all="raise"):
            warnings.simplefilter("error", RuntimeWarning)
            x = scipy.linalg.solve_continuous_are(a, b, q_mat, r_mat)
            k = np.linalg.solve(r_mat, b.T @ x)
            eig, _ = np.linalg.eig(a - b @ k)
    except (TypeError, ValueError, ArithmeticError, RuntimeWarning,
            np.linalg.LinAlgError) as exc:  # fmt: skip
        text = " ".join(str(exc).split())
        raise DesignError(f"LQR failed at ({v_q:g} m/s, {w_q:g} rad/s): {text}") from exc
    if not np.all(np.isfinite(k)) or not np.all(eig.real < 0.0):
        shown = ", ".join(f"{e:.4g}" for e in eig)
        raise DesignError(f"closed loop not stable at ({v_q:g}, {w_q:g}): eigenvalues {shown}")
    return k, eig


@njit
def speed_gain(v: float, q1: float, q2: float, q3: float, r1: float, r2: float):
    r"""Returns the nonzero entries ``(K_11, K_22, K_23)`` of the LQR gain at (v, 0).

    At (v, 0) the error dynamics decouple: the along-track error is an integrator of the
    speed command, :math:`\dot z_1 = -u_1`, whose Riccati solution is
    :math:`\sqrt{q_1 r_1}`; the lateral and heading errors are a double integrator
    scaled by v, :math:`\dot z_2 = v z_3,\ \dot z_3 = -u_2`. Its Riccati equation,
    solved entry by entry with P positive definite, gives

    .. math::
        K_{11} = -\sqrt{q_1 / r_1},\qquad
        K_{22} = -\operatorname{sign}(v) \sqrt{q_2 / r_2},\qquad
        K_{23} = -\sqrt{(q_3 + 2 |v| \sqrt{q_2 r_2}) / r_2},

    and the other three entries are 0. Backwards (v < 0) the lateral gain changes sign,
    as the lateral error's dependence on the heading does; the heading gain does not.
    The closed loop's poles are :math:`K_{11}` and the roots of
    :math:`s^2 - K_{23} s + |v K_{22}|`: stable for q_1, q_2 > 0 and v != 0.
    """
    root = math.sqrt(q2 * r2)
    return (
        -math.sqrt(q1 / r1),
        -math.copysign(math.sqrt(q2 / r2), v),
        -math.sqrt((q3 + 2.0 * abs(v) * root) / r2),
    )


def pack_gains(
    design_point: Sequence[float],
    k: Array,
    k_reverse: Array,
    q: Sequence[float],
    r: Sequence[float],
) -> np.ndarray:
    """Returns the array :func:`lqr_law` reads: the design point ``(v_q m/s, w_q
    rad/s)``, the gain ``k`` (2, 3), the gain ``k_reverse`` used when v_b < 0 and the
    diagonals of Q (3) and R (2)."""
    gains = np.empty(_N_GAINS)
    gains[_V_Q], gains[_W_Q] = design_point
    gains[_K:_K_REVERSE] = np.asarray(k, dtype=float).ravel()
    gains[_K_REVERSE:_Q] = np.asarray(k_reverse, dtype=float).ravel()
    gains[_Q:_R] = q
    gains[_R:] = r
    return gains


@njit
def lqr_law(
    gains: np.ndarray,
    feedforward: bool,
    scheduled: bool,
    z1: float,
    z2: float,
    z3: float,
    v_b: float,
    w_b: float,
):
    """Returns ``u = u_q - K z`` of eq. (32), ``(v_a m/s, w_a rad/s)``, for the body-frame
    error ``z`` and TWR-B's ``(v_b m/s, w_b rad/s)``.

    ``u_q`` is ``(v_b, w_b)`` with ``feedforward``, otherwise the packed design point.
    ``K`` is :func:`speed_gain` at v_b (at least :data:`SCHEDULE_MIN_SPEED` in size)
    when ``scheduled``, otherwise the packed gain, or its backward twin when v_b < 0.
    """
    if feedforward:
        v_q, w_q = v_b, w_b
    else:
        v_q, w_q = gains[_V_Q], gains[_W_Q]
    if scheduled:
        v = v_b if abs(v_b) >= SCHEDULE_MIN_SPEED else math.copysign(SCHEDULE_MIN_SPEED, v_b)
        q, r = gains[_Q : _Q + 3], gains[_R : _R + 2]
        k0, j1, j2 = speed_gain(v, q[0], q[1], q[2], r[0], r[1])
        k1 = k2 = j0 = 0.0
    else:
        at = _K if v_b >= 0.0 else _K_REVERSE
        k0, k1, k2 = gains[at], gains[at + 1], gains[at + 2]
        j0, j1, j2 = gains[at + 3], gains[at + 4], gains[at + 5]
    return v_q - (k0 * z1 + k1 * z2 + k2 * z3), w_q - (j0 * z1 + j1 * z2 + j2 * z3)


@functools.lru_cache(maxsize=256)
def _gain_cached(v_q: float, w_q: float, q: tuple, r: tuple) -> tuple[Array, Array]:
    return lqr_gain(v_q, w_q, q, r)


def design_gain(v_q: float, w_q: float, q: tuple, r: tuple) -> tuple[Array, Array]:
    """Returns :func:`lqr_gain` at ``(v_q, w_q)`` for the weights ``q``, ``r`` (tuples):
    solved once per process for each, then copied (a law of every run designs it)."""
    k, eig = _gain_cached(float(v_q), float(w_q), tuple(q), tuple(r))
    return k.copy(), eig.copy()

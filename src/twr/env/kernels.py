"""What the agent gets at an outer update, compiled: the observation, the errors, the
reward.

One source for one environment (:class:`twr.env.tracking.TrackingEnv`, which calls these
from Python) and for many (:class:`twr.env.vector.TrackingVectorEnv`, which calls them
for every sub-environment inside one compiled loop): the same machine code either way,
so that a sub-environment's signals are its single environment's, bit for bit.
"""

from __future__ import annotations

import math

from twr.core.jit import njit
from twr.core.kinematics import body_error, posture_error
from twr.model.state import balance_state_of
from twr.sim.metrics import SETTLING_HEADING_DEG, SETTLING_POSITION_M

_POS_SCALE = 1.0 / SETTLING_POSITION_M**2  # 1/m^2: a second at the settling radius costs 1
_HEAD_SCALE = 1.0 / math.radians(SETTLING_HEADING_DEG) ** 2  # 1/rad^2, likewise


@njit
def observe(obs, pa, seen, pb, v_b, w_b, xmat, qvel) -> tuple[float, float, float]:
    """Fills the observation ``obs`` (:data:`twr.env.tracking.OBSERVATION`) from what the
    agent sees of TWR-A (``seen``: x m, y m, psi rad), TWR-B's posture ``pb`` and velocities
    (m/s, rad/s) and the chassis rotation ``xmat`` and free-joint velocity ``qvel``; returns
    the true errors of TWR-A's posture ``pa``: (|e_xy| m, e_psi rad, e_psi deg)."""
    e1, e2, e3 = body_error(seen, pb)
    pitch, pitch_rate, v_a, w_a = balance_state_of(xmat, qvel)
    obs[0], obs[1], obs[2], obs[3], obs[4] = e1, e2, e3, v_b, w_b
    obs[5], obs[6], obs[7], obs[8] = pitch, pitch_rate, v_a, w_a
    ex, ey, e_psi = posture_error(pa, pb)
    return math.sqrt(ex * ex + ey * ey), e_psi, math.degrees(e_psi)


@njit
def reward(period, position_error, heading_error, a0, a1, effort_weight) -> float:
    """Returns the reward of one outer period of ``period`` s ending at the errors (m, rad)
    with the action ``(a0, a1)``: ``-period (|e_xy|^2 / d^2 + e_psi^2 / h^2 + effort_weight
    |a|^2)``, ``d`` and ``h`` the settling bounds."""
    return -period * (
        position_error * position_error * _POS_SCALE
        + heading_error * heading_error * _HEAD_SCALE
        + effort_weight * (a0 * a0 + a1 * a1)
    )

"""Kanayama et al. (1990), the paper's ref. [1]: the nonlinear tracking law, as a kernel.

.. math::
    v_a = v_b \\cos z_3 + K_x z_1,\\qquad
    w_a = w_b + v_b K_y z_2 + |v_b| K_\\theta \\sin z_3

(Kanayama's law has v_b where this has |v_b|; the two agree driving forwards, and
backwards the heading term keeps its sign of correction.)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from twr.core.errors import ConfigError
from twr.core.jit import njit

KANAYAMA_GAINS = (10.0, 25.0, 10.0)
"""Default (K_x 1/s, K_y 1/m^2, K_theta 1/m) of the Kanayama law.

With K_theta = 2 sqrt(K_y) the linearized lateral error is critically damped at every
reference speed v_r, with a double pole at -v_r sqrt(K_y).
"""

_KX, _KY, _KTHETA = 0, 1, 2  # layout of the gains array kanayama_law reads


def pack_kanayama(gains: Sequence[float]) -> np.ndarray:
    """Returns ``(K_x 1/s, K_y 1/m^2, K_theta 1/m)`` as the array :func:`kanayama_law`
    reads; gains that are not 3 finite values > 0 are a ConfigError naming
    ``controller.gains``."""
    gains = tuple(float(g) for g in gains)
    if len(gains) != 3 or not all(math.isfinite(g) and g > 0.0 for g in gains):
        raise ConfigError("controller.gains", f"needs 3 finite values > 0, got {list(gains)}")
    return np.array(gains)


@njit
def kanayama_law(gains: np.ndarray, z1: float, z2: float, z3: float, v_b: float, w_b: float):
    """Returns Kanayama's command ``(v_a m/s, w_a rad/s)`` for the body-frame error ``z``
    and TWR-B's ``(v_b m/s, w_b rad/s)``."""
    v = v_b * math.cos(z3) + gains[_KX] * z1
    # |v_b| on the heading term: backwards, v_b K_theta sin z_3 would turn the robot round.
    w = w_b + v_b * gains[_KY] * z2 + abs(v_b) * gains[_KTHETA] * math.sin(z3)
    return v, w

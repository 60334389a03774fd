r"""Preview: feedforward of what the reference is about to do, for a robot that lags and leans.

A balancing robot cannot step its speed: it leans first, and its speed follows the
reference after a delay :math:`D` (the mean delay of its closed-loop speed response,
from the same linearization as the inner loop). Along the path this law therefore
plans a speed the robot can follow, the reference's speed averaged over a window
:math:`T` centred :math:`D` ahead, and measures the along-track error to the point
that plan puts the robot at now. With :math:`d_b(t) = \int_0^t v_b` the reference's
signed distance travelled and :math:`\bar d_b(t) = \frac1T \int_{t-T/2}^{t+T/2} d_b`,

.. math::

    v_p(t) = \frac{d_b(t + D + T/2) - d_b(t + D - T/2)}{T}, \qquad
    \tilde z = (z_1 - (d_b(t) - \bar d_b(t)),\ z_2,\ z_3),

    u = (v_p(t),\ w_b(t + D_\omega)) - K \tilde z,

with :math:`K` the paper's gain designed at the sign of :math:`v_p` (as ``feedforward``)
and :math:`D_\omega` the yaw loop's own delay. A speed step :math:`\Delta v` becomes a
ramp of slope :math:`\Delta v / T` centred on it, the plan with the least along-track
error for that slope: :math:`|\Delta v| T / 8` at the most.

The plan reads the reference's future (``obs.reference`` at ``obs.t``) in Python, at
the outer rate (:meth:`PreviewController.plan`); the feedforward law's kernel turns the
plan's values into the command, as for every built-in law.
"""

from __future__ import annotations

import math

from twr.control.laws.base import Plan
from twr.control.laws.controllers import FeedforwardController
from twr.control.observation import ReferenceView
from twr.core.errors import ConfigError


class PreviewController(FeedforwardController):
    """Feedforward of the reference's coming speed, planned for the robot's delay
    (:mod:`twr.control.laws.preview`).

    Parameters
    ----------
    window
        :math:`T`, s. Choose it at least :math:`|\\Delta v| / a` for the steps expected,
        ``a`` the robot's acceleration limit.
    speed_delay
        :math:`D`, s: the mean delay of the robot's speed response.
    yaw_delay
        :math:`D_\\omega`, s: the mean delay of its yaw-rate response.
    Q, R, braking_accel, heading_gain_max
        As :class:`~twr.control.laws.controllers.FeedforwardController`.

    On a plant without an acceleration limit (the kinematic one) :math:`T = D =
    D_\\omega = 0` and the law is ``feedforward``.
    """

    kind = "preview"

    def __init__(
        self,
        *,
        window: float = 0.0,
        speed_delay: float = 0.0,
        yaw_delay: float = 0.0,
        **kw,
    ):
        super().__init__(**kw)
        for name, value in (("window", window), ("speed_delay", speed_delay),
                            ("yaw_delay", yaw_delay)):  # fmt: skip
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(
                    f"controller.{name}", f"must be a finite number >= 0 s, got {value}"
                )
        self.window, self.speed_delay, self.yaw_delay = window, speed_delay, yaw_delay

    def speed_plan(self, ref: ReferenceView, t: float) -> tuple[float, float]:
        """Returns the planned speed v_p (m/s) and the along-track offset d_b - bar d_b (m)
        at time ``t`` s along the reference ``ref``."""
        half = 0.5 * self.window
        if half == 0.0:
            return ref.velocity(t + self.speed_delay)[0], 0.0
        ahead = t + self.speed_delay
        v_p = (ref.distance(ahead + half)[0] - ref.distance(ahead - half)[0]) / self.window
        mean = (ref.distance(t + half)[1] - ref.distance(t - half)[1]) / self.window
        return v_p, ref.distance(t)[0] - mean

    def plan(self, reference: ReferenceView, t: float, v_b: float, w_b: float) -> Plan:
        """Returns the plan at ``t``: (v_p m/s, the yaw rate ``yaw_delay`` ahead, the offset,
        no acceleration: the robot leans for the plan's speed changes as its speed
        command asks, through the plant's shaper)."""
        v_p, offset = self.speed_plan(reference, t)
        w_p = reference.velocity(t + self.yaw_delay)[1]
        return float(v_p), float(w_p), float(offset), 0.0

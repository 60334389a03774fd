"""The built-in laws as objects: their arguments checked, their gains designed and packed.

=========== =========================================== ==============================
kind        u_q                                         K designed at
=========== =========================================== ==============================
paper       fixed (v_q, w_q) = (1 m/s, 0 rad/s), eq. 52 the same fixed point
feedforward (v_b(t), w_b(t)) of the reference           the fixed point, at the sign of
                                                        v_b
scheduled   (v_b(t), w_b(t))                            (v_b(t), 0), in closed form
kanayama    Kanayama's nonlinear law (:mod:`twr.control.laws.kanayama`)
=========== =========================================== ==============================

``preview`` (:mod:`twr.control.laws.preview`) and ``lean`` (:mod:`twr.control.laws.lean`)
are ``feedforward`` of a planned speed.
Each class packs its parameters once; its ``command`` is
:func:`~twr.control.laws.base.bounded_command` of its code.
"""

from __future__ import annotations

from collections.abc import Sequence

from twr.control.laws.base import (
    FEEDFORWARD,
    KANAYAMA,
    PAPER,
    SCHEDULED,
    TrackingController,
)
from twr.control.laws.kanayama import KANAYAMA_GAINS, pack_kanayama
from twr.control.laws.lqr import (
    PAPER_DESIGN_POINT,
    PAPER_Q,
    PAPER_R,
    check_weights,
    design_gain,
    pack_gains,
)
from twr.core.errors import ConfigError, DesignError
from twr.core.kinematics import Array

__all__ = [
    "FeedforwardController",
    "KanayamaController",
    "PaperController",
    "ScheduledController",
]


class PaperController(TrackingController):
    """The published law: u = u_q - K z with K and u_q at the fixed point (1 m/s, 0), eq. (32).

    Without reference feedforward the robot tracks a turn only through the error
    it builds up: this is where the paper's Fig. 5 errors come from.

    Parameters
    ----------
    Q, R
        Diagonals of the LQR weights (:func:`~twr.control.laws.lqr.check_weights`).
    design_point
        ``(v_q m/s, w_q rad/s)`` of the linearization and of u_q.
    braking_accel, heading_gain_max
        The bounds of :class:`~twr.control.laws.base.TrackingController`.
    """

    kind = "paper"
    code = PAPER

    def __init__(
        self,
        *,
        Q: Sequence[float] = PAPER_Q,  # noqa: N803 (the paper's names)
        R: Sequence[float] = PAPER_R,  # noqa: N803
        design_point: Sequence[float] = PAPER_DESIGN_POINT,
        **bounds: float,
    ):
        self.Q, self.R = check_weights(Q, R)
        self.design_point = (float(design_point[0]), float(design_point[1]))
        self.K, self.eigenvalues = self._design(*self.design_point)
        packed = pack_gains(self.design_point, self.K, self._reverse_gain(), self.Q, self.R)
        super().__init__(packed, **bounds)

    def _design(self, v_q: float, w_q: float) -> tuple[Array, Array]:
        try:
            return design_gain(v_q, w_q, self.Q, self.R)
        except DesignError as exc:
            raise ConfigError("controller", f"Q and R give no stabilizing gain: {exc}") from exc

    def _reverse_gain(self) -> Array:
        """Returns the gain used when v_b < 0: the paper's law does not look at v_b."""
        return self.K


class FeedforwardController(PaperController):
    """The paper's K with u_q = (v_b(t), w_b(t)), the equilibrium input of eqs. (23)-(25).

    K is designed at the design point's speed with the sign of v_b: driving backwards
    flips the sign of the lateral error dynamics (eq. 28, the v_b cos z_3 term), and the
    forward gain would then turn the robot round.
    """

    kind = "feedforward"
    code = FEEDFORWARD

    def _reverse_gain(self) -> Array:
        """Returns K designed at the design point driven backwards."""
        v_q, w_q = self.design_point
        return self._design(-v_q, w_q)[0]


class ScheduledController(FeedforwardController):
    """Feedforward with K designed at the reference's speed (gain scheduling on v_b).

    The design point is (v_b(t), 0): the speed along the reference, not its turn rate,
    where the gain has a closed form (:func:`~twr.control.laws.lqr.speed_gain`).
    Designed at the turn rate too, the linearization's rotating-frame terms would
    couple the speed command to the lateral error, where the speed-only gain has no
    such term. A balancing robot's speed follows its command far later than its yaw
    rate (:func:`twr.control.shaping.response_delays`): on a slow, tight circle that
    coupling makes a limit cycle, which the speed-only gain, steering with the yaw
    channel, does not have (tests/test_references.py).

    At v_b = 0 the linearization is uncontrollable (the lateral error has no input).
    There, and wherever |v_b| is below
    :data:`~twr.control.laws.lqr.SCHEDULE_MIN_SPEED`, the gain is designed at that
    speed with the sign of v_b (forward when v_b = 0): a finite gain, continuous
    through zero speed from the forward side. :attr:`K` is the gain at the design point.
    """

    kind = "scheduled"
    code = SCHEDULED


class KanayamaController(TrackingController):
    """Kanayama et al. (1990), the paper's ref. [1], as a baseline
    (:mod:`twr.control.laws.kanayama`).

    Parameters
    ----------
    gains
        ``(K_x 1/s, K_y 1/m^2, K_theta 1/m)``, all > 0 for stability.
    braking_accel, heading_gain_max
        The bounds of :class:`~twr.control.laws.base.TrackingController`.
    """

    kind = "kanayama"
    code = KANAYAMA

    def __init__(self, *, gains: Sequence[float] = KANAYAMA_GAINS, **bounds: float):
        super().__init__(pack_kanayama(gains), **bounds)

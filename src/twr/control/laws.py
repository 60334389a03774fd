"""Trajectory tracking controllers (the outer loop), paper section III.

Each controller maps an observation of both robots
(:class:`twr.control.observation.Observation`: the time, the postures ``(x m, y m, psi
rad)`` of TWR-A and TWR-B, TWR-B's velocities in m/s and rad/s and its whole
trajectory) to a velocity command ``(v_a, w_a)`` for TWR-A, through one method,

    ``command(obs) -> (v_a, w_a)``.

That method is the whole interface the simulation loop uses, so any object that has
it (and, optionally, ``reset()``) is a tracking controller. None of them knows about MuJoCo;
they run at the outer rate (100 Hz), in plain Python on floats.

The LQR laws are the two-degree-of-freedom form of eq. (32),

.. math:: u = u_q - K z,\\qquad z = R_{AI} (\\xi_b - \\xi_a),

with ``K = R^{-1} B^T P`` from the algebraic Riccati equation (45)-(47) of the
linearized error dynamics (27)-(31). They differ in ``u_q`` and in where ``K``
is designed:

=========== =========================================== ==============================
kind        u_q                                         K designed at
=========== =========================================== ==============================
paper       fixed (v_q, w_q) = (1 m/s, 0 rad/s), eq. 52 the same fixed point
feedforward (v_b(t), w_b(t)) of the reference           the fixed point, at the sign of
                                                        v_b
scheduled   (v_b(t), w_b(t))                            (v_b(t), 0)
preview     the reference's coming speed, planned for   as feedforward
            the robot's delay (:class:`PreviewController`)
=========== =========================================== ==============================

``kanayama`` is the nonlinear law of Kanayama et al. (1990), the paper's ref. [1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
import scipy.linalg

from twr.control.observation import Observation, ReferenceView
from twr.core.errors import ConfigError, DesignError
from twr.core.kinematics import Array, error_jacobians

KINDS = ("paper", "feedforward", "scheduled", "kanayama", "preview")
"""Names of the tracking controllers."""

PAPER_Q = (300.0, 500.0, 100.0)
"""Diagonal of the state weight Q of eq. (53)."""

PAPER_R = (10.0, 1.0)
"""Diagonal of the input weight R of eq. (53)."""

PAPER_DESIGN_POINT = (1.0, 0.0)
"""The design point (v_q m/s, w_q rad/s) of eq. (52)."""

KANAYAMA_GAINS = (10.0, 25.0, 10.0)
"""Default (K_x 1/s, K_y 1/m^2, K_theta 1/m) of the Kanayama law.

With K_theta = 2 sqrt(K_y) the linearized lateral error is critically damped at
every reference speed, with a double pole at -v_r sqrt(K_y) (-5 1/s at 1 m/s).
"""

_SCHEDULE_MIN_SPEED = 0.1  # m/s; below it the scheduled design uses this speed

_HEADING_STEP = 1e-4  # rad: the heading change of the finite-difference sensitivity
_HEADING_PHASE_MARGIN = math.pi / 3  # rad (60 deg) kept by heading_gain_limit


def heading_gain_limit(period: float, yaw_delay: float) -> float:
    """Returns the largest heading-loop gain, 1/s, that a robot's yaw response holds.

    The heading loop is an integrator (the robot's heading follows the commanded yaw
    rate) behind a delay: half the outer period ``period`` (s) of the held command
    plus the mean delay ``yaw_delay`` (s) of the robot's yaw-rate response. A gain G
    crosses over at G rad/s with a phase margin of pi/2 - G T; the limit keeps 60 deg.
    """
    delay = 0.5 * float(period) + float(yaw_delay)
    if not delay > 0.0:
        return math.inf
    return (0.5 * math.pi - _HEADING_PHASE_MARGIN) / delay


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
    # itself: importing python-control costs about a second per process, and with
    # slycot installed its result would depend on that optional package.
    a, b = error_jacobians(np.zeros(3), np.array([v_q, w_q]), v_q)
    if np.linalg.matrix_rank(np.hstack([b, a @ b, a @ (a @ b)])) < 3:  # as control.ctrb
        raise DesignError(
            f"error dynamics uncontrollable at (v, w) = ({v_q:g} m/s, {w_q:g} rad/s): "
            "the lateral error cannot be corrected without forward or turning motion"
        )
    try:
        q_mat, r_mat = (np.diag(np.asarray(w, dtype=float)) for w in (q, r))
        x = scipy.linalg.solve_continuous_are(a, b, q_mat, r_mat)
        k = np.linalg.solve(r_mat, b.T @ x)
        eig, _ = np.linalg.eig(a - b @ k)
    except (TypeError, ValueError, np.linalg.LinAlgError) as exc:  # bad weights, no solution
        raise DesignError(f"LQR failed at ({v_q:g} m/s, {w_q:g} rad/s): {exc}") from exc
    if not np.all(eig.real < 0.0):
        raise DesignError(f"closed loop not stable at ({v_q:g}, {w_q:g}): eigenvalues {eig}")
    return k, eig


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


def _check_limit(name: str, value: float) -> float:
    value = float(value)
    if math.isnan(value) or value <= 0.0:
        raise ConfigError(f"controller.{name}", f"must be > 0 (inf allowed), got {value}")
    return value


class TrackingController:
    """Base of the tracking controllers: limits, reset, and the common call.

    Parameters
    ----------
    v_max
        Limit on |v_a|, m/s (``inf`` for none).
    w_max
        Limit on |w_a|, rad/s (``inf`` for none).
    accel_max
        Deceleration the robot can achieve, m/s^2 (``inf`` for an ideal unicycle).
        When finite, the along-track correction ``v_a - v_ff`` is bounded by
        ``sqrt(2 accel_max |z_1|)``: the speed from which the robot can still stop
        at the reference within the remaining distance. Below
        ``|z_1| = 2 accel_max / K_x^2`` (4.6 cm for the paper's gain at the 0.69
        m/s^2 the balancing robot plans to brake with)
        the law is untouched. Without the bound a balancing robot, whose speed
        reference is slew-limited, overshoots and falls into a limit cycle.
    heading_gain_max
        Largest gain of the heading loop, dw_a/dpsi_a in 1/s, that the robot's yaw
        response holds (:func:`heading_gain_limit`; ``inf`` for an ideal unicycle).
        The LQR laws' heading gain grows with the distance to the reference (the
        lateral gain times the along-track error: 22 1/(m s) for the paper's
        weights). Where it would pass the limit, the position error (z_1, z_2) the
        law sees is scaled down, its direction kept, to the distance at which the
        gain meets the limit (1.6 m for the paper's weights on models/twr.xml); the
        braking bound still uses the true z_1. Without it, a balancing robot started
        several metres away chatters between +-w_max, its wheels saturate in
        opposition, and some such starts tip it over.
    """

    kind = ""

    def __init__(
        self,
        *,
        v_max: float = math.inf,
        w_max: float = math.inf,
        accel_max: float = math.inf,
        heading_gain_max: float = math.inf,
    ):
        self.v_max = _check_limit("v_max", v_max)
        self.w_max = _check_limit("w_max", w_max)
        self.accel_max = _check_limit("accel_max", accel_max)
        self.heading_gain_max = _check_limit("heading_gain_max", heading_gain_max)

    def reset(self) -> None:
        """Forgets any internal state (the laws here have none)."""

    def command(self, obs: Observation) -> tuple[float, float]:
        """Returns the limited command ``(v_a m/s, w_a rad/s)`` for TWR-A."""
        return self._limited(obs.body_error(), obs.v_b, obs.w_b)

    def _limited(
        self, z: tuple[float, float, float], v_b: float, w_b: float
    ) -> tuple[float, float]:
        """Returns :meth:`law` for the body-frame error ``z``, bounded and clipped."""
        seen = self._heading_bounded(z, v_b, w_b)
        v, w = self.law(seen, v_b, w_b)
        if math.isfinite(self.accel_max):
            # The part of v_a not due to z_1: the same law with the along-track error removed.
            v_ff = self.law((0.0, seen[1], seen[2]), v_b, w_b)[0]
            bound = math.sqrt(2.0 * self.accel_max * abs(z[0]))
            v = v_ff + min(max(v - v_ff, -bound), bound)
        v = min(max(v, -self.v_max), self.v_max)
        w = min(max(w, -self.w_max), self.w_max)
        return v, w

    def law(self, z: tuple[float, float, float], v_b: float, w_b: float) -> tuple[float, float]:
        """Returns the unlimited command ``(v_a, w_a)`` for the body-frame error ``z``."""
        raise NotImplementedError

    def heading_gain(self, z: tuple[float, float, float], v_b: float, w_b: float) -> float:
        """Returns dw_a/dpsi_a of :meth:`law` at ``z``, 1/s (a central difference).

        Turning TWR-A by d rotates the body-frame position error by -d and lowers the
        heading error z_3 by d.
        """
        d = _HEADING_STEP
        c, s = math.cos(d), math.sin(d)
        left = (c * z[0] + s * z[1], c * z[1] - s * z[0], z[2] - d)
        right = (c * z[0] - s * z[1], c * z[1] + s * z[0], z[2] + d)
        return (self.law(left, v_b, w_b)[1] - self.law(right, v_b, w_b)[1]) / (2.0 * d)

    def _heading_bounded(
        self, z: tuple[float, float, float], v_b: float, w_b: float
    ) -> tuple[float, float, float]:
        """Returns ``z`` with (z_1, z_2) scaled so the heading gain stays within its limit."""
        limit = self.heading_gain_max
        if not math.isfinite(limit) or (z[0] == 0.0 and z[1] == 0.0):
            return z
        full = self.heading_gain(z, v_b, w_b)
        if abs(full) <= limit:
            return z
        near = self.heading_gain((0.0, 0.0, z[2]), v_b, w_b)
        if abs(near) >= limit:
            return z  # the heading term alone passes the limit: scaling cannot help
        # The laws are linear in (z_1, z_2), so the gain is affine in their scale.
        scale = (math.copysign(limit, full) - near) / (full - near)
        return (scale * z[0], scale * z[1], z[2])


class PaperController(TrackingController):
    """The published law: u = u_q - K z with K and u_q at the fixed point (1 m/s, 0), eq. (32).

    Without reference feedforward the robot tracks a turn only through the error
    it builds up: this is where the paper's Fig. 5 errors come from.
    """

    kind = "paper"

    def __init__(
        self,
        *,
        Q: Sequence[float] = PAPER_Q,  # noqa: N803 (the paper's names)
        R: Sequence[float] = PAPER_R,  # noqa: N803
        design_point: Sequence[float] = PAPER_DESIGN_POINT,
        **limits: float,
    ):
        super().__init__(**limits)
        self.Q, self.R = check_weights(Q, R)
        self.design_point = (float(design_point[0]), float(design_point[1]))
        try:
            self.K, self.eigenvalues = lqr_gain(*self.design_point, self.Q, self.R)
        except DesignError as exc:
            raise ConfigError("controller.Q", f"gives no stabilizing gain: {exc}") from exc

    def feedforward(self, v_b: float, w_b: float) -> tuple[float, float]:
        """Returns u_q of eq. (32): the fixed design point."""
        return self.design_point

    def gain(self, v_b: float, w_b: float) -> Array:
        """Returns K of eq. (32), (2, 3): the gain at the fixed design point."""
        return self.K

    def law(self, z: tuple[float, float, float], v_b: float, w_b: float) -> tuple[float, float]:
        # u = u_q - K z, eq. (32)
        v_q, w_q = self.feedforward(v_b, w_b)
        (k0, k1, k2), (j0, j1, j2) = self.gain(v_b, w_b).tolist()
        return v_q - (k0 * z[0] + k1 * z[1] + k2 * z[2]), w_q - (j0 * z[0] + j1 * z[1] + j2 * z[2])


class FeedforwardController(PaperController):
    """The paper's K with u_q = (v_b(t), w_b(t)), the equilibrium input of eqs. (23)-(25).

    K is designed at the design point's speed with the sign of v_b: driving backwards
    flips the sign of the lateral error dynamics (eq. 28, the v_b cos z_3 term), and the
    forward gain would then turn the robot round.
    """

    kind = "feedforward"

    def gain(self, v_b: float, w_b: float) -> Array:
        """Returns K at the design point, mirrored to backwards when v_b < 0."""
        if v_b >= 0.0:
            return self.K
        if not hasattr(self, "_K_reverse"):
            v_q, w_q = self.design_point
            self._K_reverse, _ = lqr_gain(-v_q, w_q, self.Q, self.R)
        return self._K_reverse

    def feedforward(self, v_b: float, w_b: float) -> tuple[float, float]:
        """Returns u_q = (v_b, w_b): the reference's own velocities."""
        return v_b, w_b


class ScheduledController(FeedforwardController):
    """Feedforward with K re-solved at the reference's speed (gain scheduling on v_b).

    The design point is (v_b(t), 0): the speed along the reference, not its turn rate.
    Designed at the turn rate too, the linearization's rotating-frame terms couple the
    speed command to the lateral error (-4.6 1/s at 0.3 m/s and -0.6 rad/s, where the
    speed-only gain has none), and a balancing robot's speed follows its command about
    0.45 s late (:func:`twr.control.shaping.response_delays`) while its yaw rate follows in
    6 ms: on a 0.3 m/s, 0.5 m radius circle that coupling makes a 1-3 m limit cycle,
    which the speed-only gain, steering with the yaw channel, does not have
    (tests/test_references.py).

    At v_b = 0 the linearization is uncontrollable (the lateral error has no input).
    There, and wherever |v_b| is below 0.1 m/s, the gain is designed at v = 0.1 m/s
    with the sign of v_b (forward when v_b = 0): a finite gain that is continuous
    through zero speed from the forward side. Gains are cached per design point, as
    references are piecewise constant.
    """

    kind = "scheduled"

    def gain(self, v_b: float, w_b: float) -> Array:
        """Returns K re-solved at (v_b, 0), below 0.1 m/s at 0.1 m/s."""
        v = v_b if abs(v_b) >= _SCHEDULE_MIN_SPEED else math.copysign(_SCHEDULE_MIN_SPEED, v_b)
        return _cached_gain(v, 0.0, self.Q, self.R)


class PreviewController(FeedforwardController):
    r"""Feedforward of what the reference is about to do, for a robot that lags and leans.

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

    with :math:`K` the paper's gain designed at the sign of :math:`v_p` (as
    ``feedforward``) and :math:`D_\omega` the yaw loop's own delay. A speed step
    :math:`\Delta v` becomes a ramp of slope :math:`\Delta v / T` centred on it, the
    plan with the least along-track error for that slope: :math:`|\Delta v| T / 8` at
    the most. Choose :math:`T` (``controller.preview_s``) at least :math:`|\Delta v| /
    a` for the steps expected, ``a`` the robot's acceleration limit. On a plant
    without an acceleration limit (the kinematic one) :math:`T = D = D_\omega = 0`
    and the law is ``feedforward``.

    The law looks :math:`D + T/2` s into the reference's future, which the observation
    carries whole (``obs.reference``), at the observation's time ``obs.t``.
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

    def plan(self, ref: ReferenceView, t: float) -> tuple[float, float]:
        """Returns the planned speed v_p (m/s) and the along-track offset d_b - bar d_b (m)
        at time ``t`` s along the reference ``ref``."""
        half = 0.5 * self.window
        if half == 0.0:
            return ref.velocity(t + self.speed_delay)[0], 0.0
        ahead = t + self.speed_delay
        v_p = (ref.distance(ahead + half)[0] - ref.distance(ahead - half)[0]) / self.window
        mean = (ref.distance(t + half)[1] - ref.distance(t - half)[1]) / self.window
        return v_p, ref.distance(t)[0] - mean

    def command(self, obs: Observation) -> tuple[float, float]:
        v_p, offset = self.plan(obs.reference, obs.t)
        w_p = obs.reference.velocity(obs.t + self.yaw_delay)[1]
        z1, z2, z3 = obs.body_error()
        return self._limited((z1 - offset, z2, z3), v_p, w_p)


@lru_cache(maxsize=4096)
def _cached_gain(v: float, w: float, q: tuple, r: tuple) -> Array:
    k, _ = lqr_gain(v, w, q, r)
    k.setflags(write=False)
    return k


class KanayamaController(TrackingController):
    """Kanayama et al. (1990), the paper's ref. [1], as a baseline.

    .. math::
        v_a = v_b \\cos z_3 + K_x z_1,\\qquad
        w_a = w_b + v_b K_y z_2 + |v_b| K_\\theta \\sin z_3

    (Kanayama's law has v_b where this has |v_b|; the two agree driving forwards, and
    backwards the heading term keeps its sign of correction.)

    Parameters
    ----------
    gains
        ``(K_x 1/s, K_y 1/m^2, K_theta 1/m)``, all > 0 for stability.
    """

    kind = "kanayama"

    def __init__(self, *, gains: Sequence[float] = KANAYAMA_GAINS, **limits: float):
        super().__init__(**limits)
        gains = tuple(float(g) for g in gains)
        if len(gains) != 3 or not all(math.isfinite(g) and g > 0.0 for g in gains):
            raise ConfigError("controller.gains", f"needs 3 finite values > 0, got {list(gains)}")
        self.gains = gains

    def law(self, z: tuple[float, float, float], v_b: float, w_b: float) -> tuple[float, float]:
        kx, ky, kth = self.gains
        v = v_b * math.cos(z[2]) + kx * z[0]
        # |v_b| on the heading term: backwards, v_b K_theta sin z_3 would turn the robot round.
        w = w_b + v_b * ky * z[1] + abs(v_b) * kth * math.sin(z[2])
        return v, w


_CLASSES = {
    "paper": PaperController,
    "feedforward": FeedforwardController,
    "scheduled": ScheduledController,
    "kanayama": KanayamaController,
    "preview": PreviewController,
}


def make_controller(
    kind: str,
    *,
    Q: Sequence[float] = PAPER_Q,  # noqa: N803
    R: Sequence[float] = PAPER_R,  # noqa: N803
    gains: Sequence[float] = KANAYAMA_GAINS,
    v_max: float = math.inf,
    w_max: float = math.inf,
    accel_max: float = math.inf,
    heading_gain_max: float = math.inf,
    **preview,
) -> TrackingController:
    """Returns the tracking controller named ``kind`` (one of :data:`KINDS`).

    ``preview`` holds :class:`PreviewController`'s own arguments (``window``,
    ``speed_delay``, ``yaw_delay``); other kinds ignore them.
    """
    if kind not in _CLASSES:
        raise ConfigError("controller.kind", f"unknown {kind!r}; allowed: {', '.join(KINDS)}")
    limits = {
        "v_max": v_max, "w_max": w_max, "accel_max": accel_max,
        "heading_gain_max": heading_gain_max,
    }  # fmt: skip
    if kind == "kanayama":
        # Q and R still validated: a bad value given is an error whatever the kind.
        check_weights(Q, R)
        return KanayamaController(gains=gains, **limits)
    if kind == "preview":
        return PreviewController(Q=Q, R=R, **limits, **preview)
    return _CLASSES[kind](Q=Q, R=R, **limits)

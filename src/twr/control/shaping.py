r"""Command shaping: what the balancing robot is asked to follow between the two loops.

The tracking law commands ``(v_a, w_a)`` at the outer rate. A balancing robot cannot
follow a speed step: it must lean before it accelerates. At every inner update
:class:`CommandShaper` turns the held command into a feasible reference for the
inner LQR. In order, on the speed: a lead compensator, the speed limit, the slew
limit, and the acceleration the slewed speed is committed to; on the yaw rate: the
rate limit, the rollover limit, the slew limit. The limits are the robot's
(:mod:`twr.control.limits`).

The lead, :math:`C(s) = (1 + s/\omega_z) / (1 + s/\omega_p)`, is loop shaping for
the cascade. A balancing robot must roll back before it rolls forward (its speed
response has a right-half-plane zero near its unstable pitch pole), and the tracking
law's along-track gain crosses over close to it: on the linearized cascade
(:func:`twr.control.cascade.along_track_damping`) the along-track mode is then barely
damped, and large transients end in a limit cycle of a few centimetres. A lead with its
zero at the pitch pole and its pole :data:`LEAD_RATIO` times higher damps it
(``tests/test_balancing_plant.py`` computes both dampings).

The acceleration reference is for large speed changes. While the slew limit ramps
the speed reference toward a target still :math:`\Delta v` away, the ramp goes on
for :math:`|\Delta v| / a_\max`; the inner loop given that acceleration leans for it
at once (:func:`twr.control.pendulum.acceleration_trim`) instead of waiting for a speed
error to build. The reference is

.. math::

    a_\mathrm{ref} = a_\max \operatorname{sign}(\Delta v)
    \operatorname{clip}\Big(\frac{|\Delta v|}{a_\max T} - 1, 0, 1\Big),
    \qquad T = 2 / p,

zero for a ramp with less than ``T`` left, the full slew for one with more than
``2 T``; the reference moves toward that value by at most :math:`a_\max / T` per
second, so that a lean builds over ``T`` and a ramp that turns round (the command
reversing mid-ramp) does not step the lean reference by twice the full lean, which
saturates the wheels and makes them slip. ``T`` is the delay of the balancing
robot's right-half-plane zero at its pitch pole ``p`` (the all-pass
:math:`(1 - s/p) / (1 + s/p)` delays by :math:`2 / p`): a shorter ramp is over before a
lean pays.

The reference stays zero while the gap is under :math:`a_\max T`. Near the path the
command changes by much less than that from one update to the next, so the linearized
cascade's along-track mode keeps the damping the lead gives it; a lean taken from every
change of the speed reference instead (its derivative, filtered) makes that mode
unstable well short of the model's full lean.

A tracking law may feed an acceleration forward with its command (the command ramps
at that rate on purpose, :class:`twr.control.observation.Controller`). The ramp that
acceleration integrates to passes the lead unadvanced: the lead's output less its
response to that ramp, exactly, so that a planned ramp is followed as planned, and the
lead shapes what the law adds to it. The inner loop leans for the acceleration itself.

No MuJoCo here: the shaping is a function of the limits and of the inner period only.
"""

from __future__ import annotations

import math

import numpy as np

from twr.control.limits import UNLIMITED, CommandLimits
from twr.core.errors import ConfigError
from twr.core.jit import njit

LEAD_RATIO = 5.0
"""Pole over zero of the speed channel's lead compensator."""

# Layout of the shaper's parameter and state arrays (the compiled function's inputs).
_DECAY, _GAIN, _V_MAX, _DV, _W_MAX, _LATERAL, _DW, _ACCEL, _PER_GAP, _JERK, _DT = range(11)
_N_PARAMS = 11
_LEAD, _V, _W, _A, _RAMP = range(5)
_N_STATE = 5
SHAPER_ACCEL = _A
"""Index of the acceleration reference, m/s^2, in the shaper's state array."""


def lead_coefficients(lead_zero: float, lead_ratio: float, dt: float) -> tuple[float, float]:
    r"""Returns the discrete lead's (decay per update, high-frequency gain).

    The lead :math:`(1 + s/\omega_z) / (1 + s/\omega_p)`, :math:`\omega_p = r \omega_z`,
    is a first-order lag ``q`` at the pole plus the command's excess over it scaled by
    ``r``: :math:`q_{k+1} = d\,q_k + (1 - d)\,u`, :math:`y = q + r (u - q)`, with
    :math:`d = e^{-\omega_p \Delta t}` (exact for a held command). An infinite zero is no
    lead: (0, 1), so that ``y = u``.
    """
    if not math.isfinite(lead_zero):
        return 0.0, 1.0
    return math.exp(-lead_ratio * lead_zero * dt), lead_ratio


@njit
def shape_command(
    params: np.ndarray, state: np.ndarray, v_cmd: float, w_cmd: float, a_cmd: float = 0.0
):
    """Advances the shaper ``state`` (lead, v, w, a, ramp lag) one inner update toward the
    held command, which ramps at ``a_cmd`` m/s^2 (the acceleration fed forward with it).

    Returns the new (v_ref m/s, w_ref rad/s); the acceleration reference (m/s^2) is
    left in ``state[SHAPER_ACCEL]``. ``params`` holds, in order: the lead's decay per
    update and high-frequency gain (:func:`lead_coefficients`), v_max, the speed slew per
    update, w_max, the lateral acceleration limit, the yaw-rate slew per update, the slew
    as an acceleration, one over the gap (m/s) the slew closes in the ramp time, the
    acceleration reference's change per update (both 0 for no acceleration reference)
    and the update period (s).
    """
    # Discrete lead: q tracks v_cmd through a first-order lag at the lead pole;
    # out = q + (v_cmd - q) * pole / zero. With no lead, decay 0 and gain 1: out = v_cmd.
    decay, gain = params[_DECAY], params[_GAIN]
    q = decay * state[_LEAD] + (1.0 - decay) * v_cmd
    state[_LEAD] = q
    # The ramp the command is said to follow passes unled: the lead's lag of the ramp
    # integrated from a_cmd, e' = decay (e + a dt), and its output's excess (gain - 1) e.
    state[_RAMP] = decay * (state[_RAMP] + a_cmd * params[_DT])
    v = q + (v_cmd - q) * gain - (gain - 1.0) * state[_RAMP]
    v = min(max(v, -params[_V_MAX]), params[_V_MAX])
    dv = params[_DV]
    state[_V] += min(max(v - state[_V], -dv), dv)
    # The ramp's acceleration, once what is left of it outlasts the ramp time, reached
    # over the ramp time.
    gap = v - state[_V]
    share = min(max(abs(gap) * params[_PER_GAP] - 1.0, 0.0), 1.0)
    target = math.copysign(params[_ACCEL] * share, gap) if share > 0.0 else 0.0
    jerk = params[_JERK]
    state[_A] += min(max(target - state[_A], -jerk), jerk)
    # Lateral acceleration v w bounded: the robot would roll over sideways first.
    w_lim = min(params[_W_MAX], params[_LATERAL] / max(abs(state[_V]), 1e-6))
    w = min(max(w_cmd, -w_lim), w_lim)
    dw = params[_DW]
    state[_W] += min(max(w - state[_W], -dw), dw)
    return state[_V], state[_W]


def _ramp(value: float) -> float:
    ramp = float(value)
    if not ramp > 0.0:
        raise ConfigError("ramp_time", f"must be > 0 s (inf for none), got {value!r}")
    return ramp


class CommandShaper:
    """Turns a held outer command into a feasible inner reference, one inner step at a time.

    The stock :class:`twr.control.observation.Shaper`. Its :meth:`step` is the compiled
    :func:`shape_command` on :attr:`kernel_inputs`, which a plant may run inside its own
    compiled kernel instead (:func:`runs_in_kernel`).

    Parameters
    ----------
    limits
        What the robot can follow (:func:`twr.control.limits.robot_limits`).
    dt
        Inner-loop period, s.
    lead_zero
        Zero of the speed lead, rad/s (the robot's pitch pole); ``inf`` for no lead.
    lead_ratio
        Pole over zero of the lead.
    ramp_time
        Shortest ramp left, s, that the acceleration reference commits to (it does in
        full from twice that), and the time it takes to reach the full slew; ``inf``
        for none. The plant uses 2 / pitch pole.

    ``limits``, ``lead_zero``, ``lead_ratio`` and ``ramp_time`` may be changed between
    calls and take effect at the next :meth:`step`.
    """

    def __init__(
        self,
        limits: CommandLimits,
        dt: float,
        *,
        lead_zero: float = math.inf,
        lead_ratio: float = LEAD_RATIO,
        ramp_time: float = math.inf,
    ):
        self._params = np.zeros(_N_PARAMS)
        self._state = np.zeros(_N_STATE)
        self._dt = float(dt)
        self._lead_zero = float(lead_zero)
        self._lead_ratio = float(lead_ratio)
        self._ramp_time = _ramp(ramp_time)
        self.limits = limits

    def _pack(self) -> None:
        lim, dt = self._limits, self._dt
        decay, gain = lead_coefficients(self._lead_zero, self._lead_ratio, dt)
        accel, ramp = lim.accel_max, self._ramp_time
        # No acceleration reference without a ramp time or a finite, non-zero slew.
        leans = math.isfinite(ramp) and math.isfinite(accel) and accel > 0.0
        per_gap, jerk = (1.0 / (accel * ramp), accel * dt / ramp) if leans else (0.0, 0.0)
        self._params[:] = (
            decay, gain, lim.v_max, accel * dt, lim.w_max, lim.lateral_accel_max,
            lim.yaw_accel_max * dt, accel, per_gap, jerk, dt,
        )  # fmt: skip

    @property
    def limits(self) -> CommandLimits:
        """Returns the limits the shaper enforces."""
        return self._limits

    @limits.setter
    def limits(self, value: CommandLimits) -> None:
        self._limits = value
        self._pack()

    @property
    def dt(self) -> float:
        """Returns the inner-loop period, s."""
        return self._dt

    @property
    def lead_zero(self) -> float:
        """Returns the zero of the speed lead, rad/s (``inf``: no lead)."""
        return self._lead_zero

    @lead_zero.setter
    def lead_zero(self, value: float) -> None:
        self._lead_zero = float(value)
        self._pack()

    @property
    def lead_ratio(self) -> float:
        """Returns the pole over zero of the speed lead."""
        return self._lead_ratio

    @lead_ratio.setter
    def lead_ratio(self, value: float) -> None:
        self._lead_ratio = float(value)
        self._pack()

    @property
    def ramp_time(self) -> float:
        """Returns the shortest ramp left, s, that the acceleration reference commits to."""
        return self._ramp_time

    @ramp_time.setter
    def ramp_time(self, value: float) -> None:
        self._ramp_time = _ramp(value)
        self._pack()

    @property
    def v(self) -> float:
        """Returns the shaped speed reference, m/s."""
        return float(self._state[_V])

    @property
    def w(self) -> float:
        """Returns the shaped yaw-rate reference, rad/s."""
        return float(self._state[_W])

    @property
    def accel(self) -> float:
        """Returns the acceleration reference of the last step, m/s^2 (0 for small signals)."""
        return float(self._state[_A])

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Starts the shaped reference at (v m/s, w rad/s), at rest in the lead."""
        self._state[:] = (v, v, w, 0.0, 0.0)

    def step(self, v_cmd: float, w_cmd: float, a_cmd: float = 0.0) -> tuple[float, float]:
        """Returns the next (v_ref m/s, w_ref rad/s) toward the command, which ramps at
        ``a_cmd`` m/s^2."""
        return shape_command(self._params, self._state, v_cmd, w_cmd, a_cmd)

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the arrays :func:`shape_command` takes: parameters and state."""
        return self._params, self._state


def runs_in_kernel(shaper: object) -> bool:
    """Returns whether ``shaper``'s step is :func:`shape_command` on its
    :attr:`~CommandShaper.kernel_inputs`, so that a compiled kernel may run it in place.

    That is a :class:`CommandShaper` whose ``step`` and ``accel`` are the stock ones. A
    subclass that overrides either, like a shaper of one's own, has to be called from
    Python for what it overrides to take effect.
    """
    cls = type(shaper)
    return (
        isinstance(shaper, CommandShaper)
        and cls.step is CommandShaper.step
        and cls.accel is CommandShaper.accel
    )


class PassThrough:
    """A shaper that hands the held command to the inner loop as it is: no lead, no limit,
    no acceleration reference. On the balancing plant the inner loop's own response to
    the command is then what is measured (``twr balance``)."""

    accel = 0.0
    """The acceleration reference, m/s^2: none."""

    limits = UNLIMITED
    """The limits it holds the command to: none."""

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Does nothing: there is no state to start."""

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """Returns the command ``(v_cmd m/s, w_cmd rad/s)`` unchanged."""
        return v_cmd, w_cmd

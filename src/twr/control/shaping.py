r"""Command shaping: what the balancing robot is asked to follow between the two loops.

The tracking law commands ``(v_a, w_a)`` at the outer rate. A balancing robot cannot
follow a speed step: it must lean before it accelerates. At every inner update
:class:`CommandShaper` turns the held command into a feasible reference for the
inner LQR. In order, on the speed: a lead compensator, the speed limit, the slew
limit, and the acceleration the slewed speed is committed to; on the yaw rate: the
rate limit, the rollover limit, the slew limit.

The lead, :math:`C(s) = (1 + s/\omega_z) / (1 + s/\omega_p)`, is loop shaping for
the cascade. A balancing robot must roll back before it rolls forward (its speed
response has a right-half-plane zero near its unstable pitch pole), and the tracking
law's along-track gain (5.5 1/s for the paper's weights) crosses over close to it:
on the linearized cascade (:func:`along_track_damping`) the along-track mode has a
damping ratio of 0.03 without the lead, and large transients end in a
few-centimetre limit cycle. A lead with its zero at the pitch pole and its pole five
times higher raises that damping to 0.31.

The acceleration reference is for large speed changes. While the slew limit ramps
the speed reference toward a target still :math:`\Delta v` away, the ramp goes on
for :math:`|\Delta v| / a_\max`; the inner loop given that acceleration leans for it
at once (:func:`twr.control.balance.acceleration_trim`) instead of waiting for a speed error
to build. The reference is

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
:math:`(1 - s/p) / (1 + s/p)` delays by :math:`2 / p`, 0.22 s for models/twr.xml):
a shorter ramp is over before a lean pays.

The reference stays zero while the gap is under :math:`a_\max T` (0.30 m/s here):
near the path, where the command changes by less than that over the lead's gain
(0.06 m/s per update), the linearized cascade's along-track mode keeps its damping
(0.31, :func:`along_track_damping`). A lean taken from every change of the speed
reference instead (its derivative, filtered over 0.05-0.3 s) makes that mode
unstable at 0.6 of the model's lean (``scripts/bench_lean_derivative.py``).

No MuJoCo here: the limits come from the robot's geometry (:func:`robot_limits`)
and the shaping is a function of the inner period only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from twr.core.errors import ConfigError
from twr.core.jit import njit

GRAVITY = 9.81  # m/s^2

_ACCEL_LEAN = math.radians(8.0)
"""Angle whose tangent sets the sustained acceleration limit, g tan(8 deg), rad.

A point-mass pendulum accelerating at a leans by atan(a / g): 8 deg at 1.38 m/s^2.
The shipped robot, whose wheels' inertia and axle offset add to the lean, leans about
13 deg at that acceleration (12.9 deg by :func:`twr.control.balance.acceleration_trim` on its
linearization; tan(theta) = a (M l + r M_eff) / (M g l), models/README.md), which
leaves pitch and torque headroom for balance."""

LEAN_ACCEL = GRAVITY * math.tan(_ACCEL_LEAN)
"""The sustained forward acceleration the lean allows, m/s^2 (1.38)."""

_ROLLOVER_MARGIN = 0.5
"""Fraction of the static rollover acceleration g (track / 2) / h allowed in turns."""

_YAW_ACCEL = 200.0
"""Slew limit on the yaw-rate reference, rad/s^2: a 1 rad/s step takes 5 ms, under the
inner yaw loop's own rise (14 ms). It only clips torque spikes: a slew limit inside the
heading loop adds lag that grows with amplitude, and at 40 rad/s^2 the paper's heading
gain (12 1/s) chatters between +-w_max while paper-2 turns toward its reference."""

LEAD_RATIO = 5.0
"""Pole over zero of the speed channel's lead compensator."""

_BRAKING_SHARE = 0.5
"""Share of the slew-limited acceleration that the tracking law may plan to brake with.

The speed loop lags its reference (0.8 s rise, ``twr balance``), so a robot planned
to stop with the whole slew limit overshoots; with half it does not."""


@dataclass(frozen=True)
class CommandLimits:
    """What the robot can follow: |v| <= v_max, |v w| <= a_lat, |dv/dt| <= a_max, |dw/dt|."""

    v_max: float  # m/s
    w_max: float  # rad/s
    accel_max: float  # m/s^2
    braking_accel: float  # m/s^2, what the tracking law may count on to stop
    lateral_accel_max: float  # m/s^2
    yaw_accel_max: float  # rad/s^2


class _Geometry(Protocol):
    track_width: float

    def com_height(self) -> float: ...


def robot_limits(robot: _Geometry, v_max: float, w_max: float) -> CommandLimits:
    """Returns the command limits of ``robot``, within the scenario's ``v_max`` and ``w_max``."""
    return CommandLimits(
        v_max=v_max,
        w_max=w_max,
        accel_max=LEAN_ACCEL,
        braking_accel=_BRAKING_SHARE * LEAN_ACCEL,
        lateral_accel_max=_ROLLOVER_MARGIN * GRAVITY * 0.5 * robot.track_width / robot.com_height(),
        yaw_accel_max=_YAW_ACCEL,
    )


# Layout of the shaper's parameter and state arrays (the compiled function's inputs).
_DECAY, _GAIN, _V_MAX, _DV, _W_MAX, _LATERAL, _DW, _ACCEL, _PER_GAP, _JERK = range(10)
_LEAD, _V, _W, _A = range(4)
SHAPER_ACCEL = _A
"""Index of the acceleration reference, m/s^2, in the shaper's state array."""


@njit
def shape_command(params: np.ndarray, state: np.ndarray, v_cmd: float, w_cmd: float):
    """Advances the shaper ``state`` (lead, v, w, a) one inner update toward the held command.

    Returns the new (v_ref m/s, w_ref rad/s); the acceleration reference (m/s^2) is
    left in ``state[SHAPER_ACCEL]``. ``params`` holds, in order: the lead's decay per
    update and high-frequency gain, v_max, the speed slew per update, w_max, the
    lateral acceleration limit, the yaw-rate slew per update, the slew as an
    acceleration, one over the gap (m/s) the slew closes in the ramp time and the
    acceleration reference's change per update (both 0 for no acceleration reference).
    """
    # Discrete lead: q tracks v_cmd through a first-order lag at the lead pole;
    # out = q + (v_cmd - q) * pole / zero. With no lead, decay 0 and gain 1: out = v_cmd.
    decay = params[_DECAY]
    q = decay * state[_LEAD] + (1.0 - decay) * v_cmd
    state[_LEAD] = q
    v = q + (v_cmd - q) * params[_GAIN]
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

    Parameters
    ----------
    limits
        What the robot can follow (:func:`robot_limits`).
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

    Every attribute may be changed between calls and takes effect at the next
    :meth:`step`; a subclass may override :meth:`step`, which the plant calls at
    every inner update.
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
        self._params = np.zeros(10)
        self._state = np.zeros(4)
        self._dt = float(dt)
        self._lead_zero = float(lead_zero)
        self._lead_ratio = float(lead_ratio)
        self._ramp_time = _ramp(ramp_time)
        self.limits = limits

    def _pack(self) -> None:
        lim, dt = self._limits, self._dt
        if math.isfinite(self._lead_zero):
            decay, gain = math.exp(-self._lead_ratio * self._lead_zero * dt), self._lead_ratio
        else:
            decay, gain = 0.0, 1.0
        accel, ramp = lim.accel_max, self._ramp_time
        # No acceleration reference without a ramp time or a finite, non-zero slew.
        leans = math.isfinite(ramp) and math.isfinite(accel) and accel > 0.0
        per_gap, jerk = (1.0 / (accel * ramp), accel * dt / ramp) if leans else (0.0, 0.0)
        self._params[:] = (
            decay, gain, lim.v_max, accel * dt, lim.w_max, lim.lateral_accel_max,
            lim.yaw_accel_max * dt, accel, per_gap, jerk,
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
        self._state[:] = (v, v, w, 0.0)

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """Returns the next (v_ref m/s, w_ref rad/s) toward the command."""
        return shape_command(self._params, self._state, v_cmd, w_cmd)

    @property
    def kernel_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Returns the arrays :func:`shape_command` takes: parameters and state."""
        return self._params, self._state


def reference_violations(
    segments, duration: float, limits: CommandLimits, *, periodic: bool = False
) -> list[str]:
    """Returns what of a piecewise-constant reference the robot cannot follow, one line each.

    A reference is feasible when, over the first ``duration`` s, every segment keeps
    |v| <= v_max, |w| <= w_max and |v w| <= the rollover limit, and every speed change
    Δv can be made at the lean-limited acceleration before the next change:
    |Δv| / accel_max <= the duration of the segment it leads into (the last one is
    taken to last to the end). ``segments`` are :class:`twr.core.reference.Segment`.
    """
    found: list[str] = []
    t, i, previous = 0.0, 0, None
    n = len(segments)
    while t < duration and i < (10 * n + 1000 if periodic else n):
        seg = segments[i % n]
        last = not periodic and i == n - 1
        length = duration - t if last else seg.duration
        where = f"at {t:g} s"
        if abs(seg.v) > limits.v_max:
            found.append(f"{where}: speed {abs(seg.v):g} m/s beyond v_max {limits.v_max:g} m/s")
        if abs(seg.w) > limits.w_max:
            found.append(f"{where}: yaw rate {abs(seg.w):g} rad/s beyond w_max {limits.w_max:g}")
        if abs(seg.v * seg.w) > limits.lateral_accel_max:
            found.append(
                f"{where}: lateral acceleration {abs(seg.v * seg.w):.3g} m/s^2 beyond the "
                f"rollover limit {limits.lateral_accel_max:.3g} m/s^2"
            )
        if previous is not None and math.isfinite(limits.accel_max):
            dv = abs(seg.v - previous)
            if dv / limits.accel_max > length:
                found.append(
                    f"{where}: a speed change of {dv:g} m/s needs {dv / limits.accel_max:.2g} s "
                    f"at the lean-limited {limits.accel_max:.3g} m/s^2, the segment lasts "
                    f"{length:g} s"
                )
        previous = seg.v
        t += seg.duration if not last else length
        i += 1
    return found


_MIN_PITCH_POLE = 1e-3  # rad/s


def unstable_pole(a_discrete: np.ndarray, dt: float) -> float:
    """Returns the fastest unstable open-loop pole, rad/s, of a discrete model sampled at ``dt``.

    For the reduced model of the balancing robot this is its falling pitch mode,
    sqrt(g / l) for a point-mass pendulum (9.1 rad/s for models/twr.xml).
    """
    poles = np.log(np.linalg.eigvals(a_discrete).astype(complex)) / dt
    fastest = float(np.max(poles.real))
    # Rounding leaves the cyclic modes of a hanging (stable) pendulum near +1e-8 rad/s;
    # a real pitch pole is sqrt(g / l), above 1 rad/s for any l under 10 m.
    if fastest <= _MIN_PITCH_POLE:
        raise ConfigError("model", "the reduced model has no unstable pitch pole: is it inverted?")
    return fastest


class _Loop(Protocol):
    A: np.ndarray
    B: np.ndarray
    command_gain: np.ndarray
    dt: float


def along_track_damping(
    balance: _Loop,
    gain: float,
    *,
    lead_zero: float = math.inf,
    lead_ratio: float = LEAD_RATIO,
) -> float:
    """Returns the smallest damping ratio of the linearized along-track cascade.

    The loop: the tracking law's speed correction ``v_ref = gain z_1`` (1/s), through
    the lead of :class:`CommandShaper` (if ``lead_zero`` is finite), into the inner
    LQR closed loop on the reduced model, whose speed closes ``z_1' = -v``. Slew and
    speed limits are left out: this is the small-signal loop near the path. With
    integral action the command response is the reference model's (the integrator
    stays at zero on the nominal model), so its gain is the one used.
    """
    a, b, k = balance.A, balance.B, balance.command_gain
    dt = balance.dt
    closed = a - b @ k
    drive = (b @ k)[:, 2]  # response of the state to v_ref (s_ref = (0, 0, v_ref, 0))
    lead = math.isfinite(lead_zero)
    decay = math.exp(-lead_ratio * lead_zero * dt) if lead else 0.0
    g = lead_ratio if lead else 1.0
    n = closed.shape[0]
    m = np.zeros((n + 2, n + 2))  # state: (reduced state, z_1, lead state q)
    m[:n, :n] = closed
    m[:n, n] = drive * gain * g  # v_ref = q + (u - q) g with u = gain z_1
    m[:n, n + 1] = drive * (1.0 - g)
    m[n, 2] = -dt
    m[n, n] = 1.0
    m[n + 1, n] = (1.0 - decay) * gain
    m[n + 1, n + 1] = decay
    eig = np.linalg.eigvals(m)
    eig = eig[np.abs(eig) > 1e-12]  # without a lead its state is a pole at z = 0
    poles = np.log(eig.astype(complex)) / dt
    poles = poles[np.abs(poles) > 1e-9]  # the integrators of the cyclic states
    return float(np.min(-poles.real / np.abs(poles)))


def response_delays(
    balance: _Loop, shaper: CommandShaper, horizon_s: float = 10.0
) -> tuple[float, float]:
    r"""Returns the mean delays (s) of the robot's speed and yaw-rate responses to a step.

    The linearized cascade of :func:`along_track_damping` without the outer loop: a
    unit step of the command through the shaper's lead (speed only) into the inner
    closed loop. The mean delay of a response y to a unit step is the area between
    them, :math:`\int_0^\infty (1 - y)\,dt`: the time shift of the best matching
    delayed step (an undershoot, the balancing robot rolling back first, counts as
    delay). Slew limits are left out.
    """
    a, b, k, dt = balance.A, balance.B, balance.command_gain, balance.dt
    closed, drive = a - b @ k, b @ k
    decay, gain = shaper._params[_DECAY], shaper._params[_GAIN]
    n, steps = closed.shape[0], round(horizon_s / dt)
    delays = []
    for channel, lead in ((2, True), (3, False)):
        # The step through the lead, q' = decay q + (1 - decay), r = gain + (1 - gain) q',
        # and the loop, x' = closed x + drive r, as one linear system z' = M z + u from
        # rest; the sum of its first ``steps`` states in closed form.
        d, g = (decay, gain) if lead else (0.0, 1.0)
        col = drive[:, channel]
        m = np.zeros((n + 1, n + 1))
        m[:n, :n] = closed
        m[:n, n] = col * (1.0 - g) * d
        m[n, n] = d
        u = np.append(col * (g + (1.0 - g) * (1.0 - d)), 1.0 - d)
        inverse = np.linalg.inv(np.eye(n + 1) - m)
        tail = m @ inverse @ (np.eye(n + 1) - np.linalg.matrix_power(m, steps)) @ u
        total = inverse @ (steps * u - tail)  # z_1 + ... + z_steps
        delays.append(float((steps - total[channel]) * dt))
    return delays[0], delays[1]

"""The balancing robot as a plant of the tracking loop: MuJoCo physics plus the inner loop.

This is where the balance controller (:mod:`twr.balance`, no MuJoCo) meets the
physics wrapper (:mod:`twr.robot`, no control decisions). Within each outer
period it

1. shapes the held command ``(v_a, w_a)`` into one the robot can follow
   (:class:`CommandShaper`: limits derived from the robot, a slew limit on v so
   that the robot is never asked for an acceleration it cannot lean into),
2. runs the inner LQR at ``simulation.inner_rate_hz``, holding torques between
   updates, and the physics at ``simulation.timestep``,
3. watches for a fall: pitch beyond ``simulation.pitch_limit_deg``, a
   non-finite state, or a MuJoCo warning (which means the physics is no longer
   trustworthy). A fall stops the plant; it is reported, never raised.

Robustness (issue 5): the balance gains, command limits and estimator are always
designed on the NOMINAL robot; the simulated robot may differ (``[mismatch]``,
``[ground]``, :mod:`twr.faults`). Pushes and estimation from noisy sensors
(:mod:`twr.estimator`) run in a second inner loop, chosen once at construction,
so an ideal scenario runs the plain loop with no per-step cost. All randomness
comes from a generator seeded with ``scenario.seed`` at every :meth:`reset`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from twr import compiled, faults
from twr.balance import BalanceController, balance_controller_for
from twr.errors import ConfigError
from twr.kinematics import Array, wrap_angle
from twr.robot import DEFAULT_SCENE, Robot
from twr.scenario import Scenario

GRAVITY = 9.81  # m/s^2

_ACCEL_LEAN = math.radians(8.0)
"""Lean angle that a sustained forward acceleration may need, rad.

A wheeled pendulum accelerating at a leans by atan(a / g); 8 deg gives
a = g tan(8 deg) = 1.38 m/s^2, leaving pitch and torque headroom for balance."""

_ROLLOVER_MARGIN = 0.5
"""Fraction of the static rollover acceleration g (track / 2) / h allowed in turns."""

_YAW_ACCEL = 200.0
"""Slew limit on the yaw-rate reference, rad/s^2: a 1 rad/s step takes 5 ms, under the
inner yaw loop's own rise (14 ms). It only clips torque spikes: a slew limit inside the
heading loop adds lag that grows with amplitude, and at 40 rad/s^2 the paper's heading
gain (12 1/s) chattered between +-w_max while paper-2 turned toward its reference."""

_LEAD_RATIO = 5.0
"""Pole over zero of the speed channel's lead compensator (CommandShaper)."""

_BRAKING_SHARE = 0.5
"""Share of the slew-limited acceleration that the tracking law may plan to brake with.

The speed loop lags its reference (0.8 s rise, BENCHMARKS.md), so a robot planned to
stop with the whole slew limit overshoots; with half it does not (paper-2 settles)."""


@dataclass(frozen=True)
class CommandLimits:
    """What the robot can follow: |v| <= v_max, |v w| <= a_lat, |dv/dt| <= a_max, |dw/dt|."""

    v_max: float  # m/s
    w_max: float  # rad/s
    accel_max: float  # m/s^2
    braking_accel: float  # m/s^2, what the tracking law may count on to stop
    lateral_accel_max: float  # m/s^2
    yaw_accel_max: float  # rad/s^2


class CommandShaper:
    r"""Turns a held outer command into a feasible inner reference, one inner step at a time.

    In order, on the speed: a lead compensator, the speed limit, the slew limit; on
    the yaw rate: the rate limit, the rollover limit, the slew limit.

    The lead, :math:`C(s) = (1 + s/\omega_z) / (1 + s/\omega_p)`, is loop shaping
    for the cascade. A balancing robot must roll back before it rolls forward (its
    speed response has a right-half-plane zero near its unstable pitch pole), and the
    tracking law's along-track gain (5.5 1/s for the paper's weights) crosses over
    close to it: on the linearized cascade the along-track mode has a damping ratio
    of 0.03, and large transients end in a few-centimetre limit cycle. A lead with
    its zero at the pitch pole and its pole five times higher raises that damping to
    0.31 (BENCHMARKS.md). ``lead_zero = inf`` turns it off.

    Pure arithmetic on floats, a function of ``dt`` only (no MuJoCo).
    """

    def __init__(
        self,
        limits: CommandLimits,
        dt: float,
        *,
        lead_zero: float = math.inf,
        lead_ratio: float = _LEAD_RATIO,
    ):
        self.limits = limits
        self._dv = limits.accel_max * dt
        self._dw = limits.yaw_accel_max * dt
        # Discrete lead: q tracks v_cmd through a first-order lag at the lead pole;
        # out = q + (v_cmd - q) * pole / zero. With an infinite zero, out = q = v_cmd.
        if math.isfinite(lead_zero):
            self._lead_decay = math.exp(-lead_ratio * lead_zero * dt)
            self._lead_gain = lead_ratio
        else:
            self._lead_decay, self._lead_gain = 0.0, 1.0
        self._lead_state = 0.0
        self.v = 0.0
        self.w = 0.0

    @property
    def steps(self) -> tuple[float, float]:
        """Returns the slew limits per update: (m/s on v, rad/s on w)."""
        return self._dv, self._dw

    @property
    def lead(self) -> tuple[float, float]:
        """Returns the discrete lead as (decay of its state per update, high-frequency gain)."""
        return self._lead_decay, self._lead_gain

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Starts the shaped reference at (v m/s, w rad/s), at rest in the lead."""
        self.v, self.w = v, w
        self._lead_state = v

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """Returns the next (v_ref m/s, w_ref rad/s) toward the command."""
        lim = self.limits
        q = self._lead_state = (
            self._lead_decay * self._lead_state + (1.0 - self._lead_decay) * v_cmd
        )
        v_cmd = q + (v_cmd - q) * self._lead_gain
        v_cmd = min(max(v_cmd, -lim.v_max), lim.v_max)
        self.v += min(max(v_cmd - self.v, -self._dv), self._dv)
        # Lateral acceleration v w bounded: the robot would roll over sideways first.
        w_turn = lim.lateral_accel_max / max(abs(self.v), 1e-6)
        w_lim = min(lim.w_max, w_turn)
        w_cmd = min(max(w_cmd, -w_lim), w_lim)
        self.w += min(max(w_cmd - self.w, -self._dw), self._dw)
        return self.v, self.w


def robot_limits(robot: Robot, v_max: float, w_max: float) -> CommandLimits:
    """Returns the command limits of ``robot``, within the scenario's ``v_max`` and ``w_max``."""
    height = robot.com_height()
    accel = GRAVITY * math.tan(_ACCEL_LEAN)
    return CommandLimits(
        v_max=v_max,
        w_max=w_max,
        accel_max=accel,
        braking_accel=_BRAKING_SHARE * accel,
        lateral_accel_max=_ROLLOVER_MARGIN * GRAVITY * 0.5 * robot.track_width / height,
        yaw_accel_max=_YAW_ACCEL,
    )


def unstable_pole(a_discrete: Array, dt: float) -> float:
    """Returns the fastest unstable open-loop pole, rad/s, of a discrete model sampled at ``dt``.

    For the reduced model of the balancing robot this is its falling pitch mode,
    sqrt(g / l) for a point-mass pendulum (9.1 rad/s for models/twr.xml).
    """
    poles = np.log(np.linalg.eigvals(a_discrete).astype(complex)) / dt
    fastest = float(np.max(poles.real))
    if fastest <= 0.0:
        raise ConfigError("model", "the reduced model has no unstable pitch pole: is it inverted?")
    return fastest


def along_track_damping(
    balance: BalanceController,
    gain: float,
    *,
    lead_zero: float = math.inf,
    lead_ratio: float = _LEAD_RATIO,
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


INNER_LOOPS = ("auto", "python")
"""``inner_loop`` of :class:`BalancingPlant`: ``auto`` runs the plain loop compiled
where a C compiler is (:mod:`twr.compiled`), ``python`` keeps it in Python."""


class BalancingPlant:
    """TWR-A as the balancing robot in MuJoCo, driven by (v_a, w_a) commands.

    ``inner_loop`` is one of :data:`INNER_LOOPS`; :attr:`inner_loop` then tells
    which one runs (``"compiled"`` or ``"python"``). Both give the same run.
    """

    name = "mujoco"

    def __init__(self, scenario: Scenario, *, robot: Robot | None = None, inner_loop: str = "auto"):
        sim = scenario.simulation
        c = scenario.controller
        if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
            raise ConfigError(
                "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
                "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
            )
        # The controllers' robot: the balance gains and limits are designed on it.
        self.nominal = robot if robot is not None else Robot()
        self._configure(self.nominal, scenario)
        # LQI: the integral of the speed error holds slopes and model error (BENCHMARKS.md).
        self.balance: BalanceController = balance_controller_for(
            self.nominal, sim.inner_rate_hz, integral_weight=scenario.balance.integral_weight
        )
        self._steps_per_inner = round(1.0 / (sim.inner_rate_hz * sim.timestep))
        self.limits = robot_limits(self.nominal, c.v_max, c.w_max)
        # The simulated robot: the nominal one unless the scenario changes the world.
        self.robot = self.nominal
        if not (scenario.mismatch.nominal and scenario.ground.flat):
            if robot is not None:
                raise ConfigError(
                    "mismatch" if not scenario.mismatch.nominal else "ground",
                    "needs the plant to build the simulated robot from models/scene.xml; "
                    "a robot passed in cannot be edited",
                )
            model = faults.simulated_model(DEFAULT_SCENE, scenario.mismatch, scenario.ground)
            self.robot = Robot(model)
            self._configure(self.robot, scenario)
        dt_inner = self._steps_per_inner * sim.timestep
        self.shaper = CommandShaper(
            self.limits, dt_inner, lead_zero=unstable_pole(self.balance.A, dt_inner)
        )
        self._pitch_limit = math.radians(sim.pitch_limit_deg)
        self._timestep = sim.timestep
        self._torques = (0.0, 0.0)  # (left, right) N m, held between inner updates
        self._steps_until_inner = 0
        self.fell = False
        self.fall_time: float | None = None
        self.fall_reason = ""
        self.peak_pitch = 0.0  # rad, largest |pitch| seen by the inner loop
        self.peak_torque = 0.0  # N m, largest |wheel torque| commanded
        self._physics_steps = 0
        self._inner_updates = 0
        self._saturated_updates = 0
        if inner_loop not in INNER_LOOPS:
            raise ConfigError("inner_loop", f"unknown {inner_loop!r}; allowed: {INNER_LOOPS}")
        self._init_robustness(scenario, compiled_ok=inner_loop == "auto")

    @staticmethod
    def _configure(robot: Robot, scenario: Scenario) -> None:
        robot.model.opt.timestep = scenario.simulation.timestep
        if scenario.robot.torque_limit is not None:
            robot.set_torque_limit(scenario.robot.torque_limit)

    def _init_robustness(self, scenario: Scenario, *, compiled_ok: bool) -> None:
        """Sets up pushes, sensors, estimator and pose noise; picks the inner loop once."""
        from twr.estimator import SensorReader, make_estimator

        self._seed = scenario.seed
        self.rng = np.random.default_rng(self._seed)
        dt_inner = self._steps_per_inner * self._timestep
        self._pushes = faults.PushSchedule(scenario.pushes, self._timestep)
        self._has_pushes = bool(self._pushes.events)
        self.estimator = None
        self.sensors = None
        if scenario.estimator.kind != "true":
            self.sensors = SensorReader(
                self.robot.model, self.robot.data, scenario.sensors, dt_inner, self.rng
            )
            self.estimator = make_estimator(
                scenario.estimator,
                scenario.sensors,
                A=self.balance.A,
                B=self.balance.B,
                dt=dt_inner,
                wheel_radius=self.nominal.rolling_radius,
                track_width=self.nominal.track_width,
                imu_height=self.nominal.imu_height,
            )
        sen = scenario.sensors
        self._pose_std = np.array(
            [sen.pose_noise_m, sen.pose_noise_m, math.radians(sen.pose_noise_deg)]
        )
        self._compiled: compiled.InnerLoop | None = None
        self.robust = self._has_pushes or self.estimator is not None
        """True if the plant runs its second inner loop (pushes or an estimator)."""
        if self.robust:
            self.advance = self._advance_robust  # type: ignore[method-assign]
        elif compiled_ok:
            self._compiled = self._compiled_loop()
            if self._compiled is not None:
                self.advance = self._advance_compiled  # type: ignore[method-assign]
        self.inner_loop = "compiled" if self._compiled is not None else "python"
        self._step = 0
        self._next_event: float = math.inf

    def rebuild_inner_loop(self) -> None:
        """Packs the compiled loop's constants again (after ``balance``, ``shaper`` or
        ``limits`` were changed); the Python loop reads them live and needs nothing."""
        if self._compiled is not None:
            self._compiled = self._compiled_loop()

    def _compiled_loop(self) -> compiled.InnerLoop | None:
        """Returns the C twin of :meth:`advance` for this plant, or None without a compiler."""
        library = compiled.load()
        if library is None:
            return None
        return compiled.InnerLoop(
            self.inner_loop_params(), self.robot.model, self.robot.data, library
        )

    def inner_loop_params(self) -> dict[str, object]:
        """Returns the constants of the inner loop, by the names of :mod:`twr.compiled`."""
        robot, balance, shaper, lim = self.robot, self.balance, self.shaper, self.limits
        (ctrl_left, gear_left), (ctrl_right, gear_right) = robot.motor_controls
        (decay, lead_gain), (dv, dw) = shaper.lead, shaper.steps
        model = balance.reference_model
        return {
            "steps_per_inner": self._steps_per_inner,
            "xmat_adr": 9 * robot.chassis_body,
            "qpos_adr": robot.root_qposadr,
            "qvel_adr": robot.root_dofadr,
            "ctrl_left": ctrl_left,
            "ctrl_right": ctrl_right,
            "gear_left": gear_left,
            "gear_right": gear_right,
            "pitch_limit": self._pitch_limit,
            "lead_decay": decay,
            "lead_gain": lead_gain,
            "v_max": lim.v_max,
            "w_max": lim.w_max,
            "dv": dv,
            "dw": dw,
            "lateral_accel_max": lim.lateral_accel_max,
            "torque_limit": balance.torque_limit,
            "has_integral": balance.K_i is not None,
            "has_model": model is not None,
            "dt": balance.dt,
            "integral_limit": balance.integral_limit,
            "k": balance.K,
            "ki": balance.K_i if balance.K_i is not None else np.zeros(2),
            "model": np.hstack(model[:2]) if model is not None else np.zeros(24),
            "model_k": model[2] if model is not None else np.zeros(8),
        }

    @property
    def steps_per_inner(self) -> int:
        """Returns the physics steps per inner-loop update."""
        return self._steps_per_inner

    def reset(self, posture: Array, speed: float) -> None:
        x, y, heading = (float(p) for p in posture)
        self.robot.reset(x=x, y=y, heading=heading, speed=speed)
        # A fresh generator per run: the same scenario and seed give the same run.
        self.rng = np.random.default_rng(self._seed)
        if self.sensors is not None:
            self.sensors.reset(self.rng)
            self.estimator.reset(speed)
        self._step = 0
        self._pushes.reset()
        self._next_event = self._pushes.events[0] if self._has_pushes else math.inf
        self.robot.data.xfrc_applied[:] = 0.0
        self.balance.reset()
        self.shaper.reset(speed, 0.0)
        self._torques = (0.0, 0.0)  # (left, right) N m, held between inner updates
        self._steps_until_inner = 0
        self.fell = False
        self.fall_time = None
        self.fall_reason = ""
        self.peak_pitch = self.peak_torque = 0.0
        self._physics_steps = 0
        self._inner_updates = self._saturated_updates = 0
        if self._compiled is not None:
            self._compiled.set_state(shaper_v=speed, lead_state=speed)

    def posture(self) -> Array:
        return self.robot.posture()

    def advance(self, v: float, w: float, steps: int) -> None:
        """Runs ``steps`` physics steps with the outer command (v m/s, w rad/s) held."""
        robot = self.robot
        while steps > 0 and not self.fell:
            if self._steps_until_inner == 0:
                s = robot.balance_floats()  # floats, not an array: this runs at 500 Hz
                if self._fallen(s, "state"):
                    return
                self._drive(s, v, w)
            n = min(steps, self._steps_until_inner)
            robot.step(n)
            self._physics_steps += n
            steps -= n
            self._steps_until_inner -= n
            if robot.has_warning():
                self._fall_warned()
                return

    def _advance_compiled(self, v: float, w: float, steps: int) -> None:
        """:meth:`advance` in C (:mod:`twr.compiled`): the same arithmetic, one call."""
        if self.fell:
            return
        self._take_state(*self._compiled.advance(v, w, steps))

    @property
    def closed_loop_ready(self) -> bool:
        """True if :meth:`run_closed` can run: the compiled inner loop, no pose noise, and
        :meth:`advance` not replaced (code that wraps it wants the Python loop)."""
        return (
            self._compiled is not None
            and not self._pose_std.any()
            and self.advance == self._advance_compiled
        )

    def run_closed(
        self,
        law: dict[str, object],
        table: np.ndarray,
        updates: tuple[int, int],
        steps_per_update: int,
        total_steps: int,
        log: Array,
    ) -> int:
        """Runs outer updates ``updates[0] <= k < updates[1]`` of the whole closed loop in C.

        For :func:`twr.sim.simulate`: the tracking law (``law``, ``table``: see
        :meth:`twr.compiled.InnerLoop.run_closed`) and this plant's inner loop, with
        the same results as the Python outer loop calling :meth:`advance`. Fills the
        rows of ``log`` (all columns but ``t``); returns the index of the last row if
        the run ended (at its end, or one row after a fall), else -1.
        """
        if not self.closed_loop_ready:
            raise RuntimeError("run_closed needs the compiled inner loop and no pose noise")
        status = compiled.FELL_PITCH if self.fell else 0  # a fall of an earlier call
        status, end, state = self._compiled.run_closed(
            law, table, updates, steps_per_update, total_steps, log, status
        )
        if not self.fell:
            self._take_state(status, state)
        return end

    def _take_state(self, status: int, state: list[float]) -> None:
        """Copies the compiled loop's state into the Python objects; records a fall or
        raises ``mujoco.FatalError`` (the state is where the error left it)."""
        # In the order of compiled.STATE_FIELDS:
        (
            shaper_v, shaper_w, lead_state, integral, model_started, m0, m1, m2, m3,
            saturated, left, right, peak_pitch, peak_torque, until_inner, physics_steps,
            inner_updates, saturated_updates, fall_pitch,
        ) = state  # fmt: skip
        shaper, balance = self.shaper, self.balance
        shaper.v, shaper.w, shaper._lead_state = shaper_v, shaper_w, lead_state
        balance.integral, balance.saturated = integral, saturated != 0.0
        if model_started:
            balance.model_state = [m0, m1, m2, m3]
        self._torques = (left, right)
        self.peak_pitch, self.peak_torque = peak_pitch, peak_torque
        self._steps_until_inner = int(until_inner)
        self._physics_steps = int(physics_steps)
        self._inner_updates = int(inner_updates)
        self._saturated_updates = int(saturated_updates)
        if status == compiled.MUJOCO_ERROR:  # the state is where the error left it
            raise mujoco.FatalError(self._compiled.error_message())
        if status == compiled.FELL_WARNING:
            self._fall_warned()
        elif status:
            self._fall(compiled.fall_reason(status, fall_pitch))

    def _advance_robust(self, v: float, w: float, steps: int) -> None:
        """:meth:`advance` with pushes and/or an estimator in the loop."""
        robot, estimator = self.robot, self.estimator
        while steps > 0 and not self.fell:
            if self._step == self._next_event:
                self._switch_pushes()
            if self._steps_until_inner == 0:
                truth = robot.balance_floats()  # the fall is the simulator's verdict
                if self._fallen(truth, "state"):
                    return
                if estimator is None:
                    s = truth
                else:
                    s = estimator.update(self.sensors.read(), self._torques).tolist()
                    if not math.isfinite(sum(s)):
                        self._fall("non-finite state estimate")
                        return
                self._drive(s, v, w)
            n = min(steps, self._steps_until_inner)
            if self._next_event < self._step + n:
                n = int(self._next_event) - self._step
            robot.step(n)
            self._physics_steps += n
            steps -= n
            self._step += n
            self._steps_until_inner -= n
            if self._step == self._next_event:  # a push ends (or starts) right here
                self._switch_pushes()
            if robot.has_warning():
                self._fall_warned()
                return

    def _fallen(self, s: tuple[float, ...], what: str) -> bool:
        """Returns True (and records the fall) if the state is non-finite or tipped over."""
        pitch, pitch_rate, speed, yaw_rate = s
        # One float sum is non-finite if any term is: cheaper than np.isfinite(s).all(),
        # which cost as much as the physics step here (issue 6).
        if not math.isfinite(pitch + pitch_rate + speed + yaw_rate):
            self._fall(f"non-finite {what}")
            return True
        if abs(pitch) > self._pitch_limit:
            self._fall(compiled.fall_reason(compiled.FELL_PITCH, pitch))
            return True
        if abs(pitch) > self.peak_pitch:
            self.peak_pitch = abs(pitch)
        return False

    def _drive(self, s: Sequence[float], v: float, w: float) -> None:
        """One inner-loop update: shape the held command, set the LQR torques."""
        v_ref, w_ref = self.shaper.step(v, w)
        balance = self.balance
        left, right = self._torques = balance.step_one(s, v_ref, w_ref)
        peak = max(abs(left), abs(right))
        if peak > self.peak_torque:
            self.peak_torque = peak
        self._inner_updates += 1
        self._saturated_updates += balance.saturated
        self.robot.set_torques(left, right)
        self._steps_until_inner = self._steps_per_inner

    def _switch_pushes(self) -> None:
        """Sets the chassis force of the pushes active from this step on."""
        robot = self.robot
        force = self._pushes.force(self._step, float(robot.posture()[2]))
        robot.data.xfrc_applied[robot.chassis_body, :3] = force
        nxt = self._pushes.next_event(self._step)
        self._next_event = math.inf if nxt is None else nxt

    def measured_posture(self, true: Array | None = None) -> Array:
        """Returns the posture the tracking law sees: the true one (``true``, if the
        caller has just read it) plus the pose noise."""
        p = self.robot.posture() if true is None else true
        if self._pose_std.any():
            p = p + self._pose_std * self.rng.standard_normal(3)
            p[2] = wrap_angle(p[2])
        return p

    def _fall_warned(self) -> None:
        self._fall(compiled.fall_reason(compiled.FELL_WARNING, warnings=self.robot.warnings()))

    def _fall(self, reason: str) -> None:
        self.fell = True
        # The plant's own clock: MuJoCo may have reset data.time with the state.
        self.fall_time = round(self._physics_steps * self._timestep, 9)
        self.fall_reason = reason

    def readings(self) -> tuple[float, float, float, float, float]:
        pitch, _, speed, yaw_rate = self.robot.balance_floats()
        left, right = self._torques
        return speed, yaw_rate, pitch, left, right

    def saturation_fraction(self) -> float:
        return self._saturated_updates / self._inner_updates if self._inner_updates else 0.0

"""The balancing robot as a plant of the tracking loop: MuJoCo physics plus the inner loop.

This is where the balance controller (:mod:`twr.control.balance`, no MuJoCo) meets the
physics wrapper (:mod:`twr.model.robot`, no control decisions). Within each outer
period it

1. shapes the held command ``(v_a, w_a)`` into one the robot can follow
   (:class:`twr.control.shaping.CommandShaper`),
2. runs the inner LQR at ``simulation.inner_rate_hz``, holding torques between
   updates, and the physics at ``simulation.timestep``,
3. watches for a fall: pitch beyond ``simulation.pitch_limit_deg``, a
   non-finite state, or a MuJoCo warning (which means the physics is no longer
   trustworthy). A fall stops the plant; it is reported, never raised.

The loop is Python: it calls ``mujoco.mj_step`` once per inner period and one compiled
function, :func:`inner_update`, which reads the state, checks for a fall, shapes the
command (:func:`twr.control.shaping.shape_command`) and sets the torques of
:func:`twr.control.balance.lqi_torques`. A shaper of another class than
:class:`~twr.control.shaping.CommandShaper` (a subclass, say) is called as Python instead, so
whatever it overrides takes effect. Pushes
split the physics steps at their start and end; a state estimator replaces the true
state the LQR sees (never the one the fall check sees).

The balance gains, command limits and estimator are designed on the NOMINAL robot;
the simulated robot may differ (``[mismatch]``, ``[ground]``, :mod:`twr.sim.world`).
All randomness comes from a generator seeded with ``scenario.seed`` at every
:meth:`BalancingPlant.reset`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from twr.config import Scenario
from twr.control.balance import (
    LQI_SATURATED,
    BalanceController,
    balance_controller_for,
    lqi_torques,
)
from twr.control.shaping import (
    SHAPER_ACCEL,
    CommandLimits,
    CommandShaper,
    response_delays,
    robot_limits,
    shape_command,
    unstable_pole,
)
from twr.core import jit
from twr.core.errors import ConfigError
from twr.core.jit import njit
from twr.core.kinematics import Array, wrap_angle
from twr.model.robot import Robot, balance_state_of, load_robot, scene_spec
from twr.sim import world as faults
from twr.sim.plant import Plant

OK, FELL_NONFINITE, FELL_PITCH, FELL_WARNING, FELL_ESTIMATE = range(5)
"""Status of :func:`inner_update`: running, or why the robot is taken to have fallen."""

# Layout of the plant's array for inner_update: constants, the estimate, the statistics.
_CTRL_LEFT, _CTRL_RIGHT, _GEAR_LEFT, _GEAR_RIGHT, _PITCH_LIMIT, _USE_MEASURED, _SHAPED = range(7)
_MEASURED = 7  # 4 entries: the estimated BALANCE_STATE
_PEAK_PITCH, _PEAK_TORQUE, _UPDATES, _SATURATED, _LEFT, _RIGHT, _FALL_PITCH = range(11, 18)
_N_IO = 18


@njit
def inner_update(
    xmat, qvel, warnings, ctrl, io, shaper, shaper_state, gains, model, params, state, v, w, a
):
    """One inner-loop update: checks for a fall, shapes the command, sets the LQR torques.

    Reads the true state (:func:`twr.model.robot.balance_state_of`); the LQR sees it, or the
    estimate in ``io`` when ``io`` says so. ``(v, w)`` is the held outer command, shaped
    here by :func:`twr.control.shaping.shape_command` (``shaper``, ``shaper_state``) into the
    references (v, w, a); or ``(v, w, a)`` are already shaped when ``io`` says so (a
    shaper of the user's own, called in Python).
    Returns :data:`OK` or the reason of a fall, with the fallen pitch in ``io``.
    ``gains`` to ``state`` are the LQI's (:attr:`twr.control.balance.BalanceController.
    kernel_inputs`); ``io`` also collects the peaks and the saturation count.
    """
    for n in warnings:
        if n > 0:
            return FELL_WARNING
    s0, s1, s2, s3 = balance_state_of(xmat, qvel)
    # One float sum is non-finite if any term is.
    if not math.isfinite(s0 + s1 + s2 + s3):
        return FELL_NONFINITE
    if abs(s0) > io[_PITCH_LIMIT]:
        io[_FALL_PITCH] = s0
        return FELL_PITCH
    io[_PEAK_PITCH] = max(io[_PEAK_PITCH], abs(s0))
    if io[_USE_MEASURED] != 0.0:
        s0, s1, s2, s3 = io[_MEASURED], io[_MEASURED + 1], io[_MEASURED + 2], io[_MEASURED + 3]
        if not math.isfinite(s0 + s1 + s2 + s3):
            return FELL_ESTIMATE
    if io[_SHAPED] == 0.0:
        v, w = shape_command(shaper, shaper_state, v, w)
        a = shaper_state[SHAPER_ACCEL]
    left, right = lqi_torques(gains, model, params, state, s0, s1, s2, s3, v, w, a)
    io[_PEAK_TORQUE] = max(io[_PEAK_TORQUE], abs(left), abs(right))
    io[_UPDATES] += 1.0
    io[_SATURATED] += state[LQI_SATURATED]
    io[_LEFT], io[_RIGHT] = left, right
    ctrl[int(io[_CTRL_LEFT])] = left / io[_GEAR_LEFT]
    ctrl[int(io[_CTRL_RIGHT])] = right / io[_GEAR_RIGHT]
    return OK


def fall_reason(status: int, pitch: float = math.nan, warnings: tuple[str, ...] = ()) -> str:
    """Returns the message of a fall status of :func:`inner_update`."""
    if status == FELL_NONFINITE:
        return "non-finite state"
    if status == FELL_ESTIMATE:
        return "non-finite state estimate"
    if status == FELL_PITCH:
        return f"pitch {math.degrees(pitch):.1f} deg beyond the limit"
    if status == FELL_WARNING:
        return "MuJoCo warning: " + ", ".join(warnings)
    return f"status {status}"


class BalancingPlant(Plant):
    """TWR-A as the balancing robot in MuJoCo, driven by (v_a, w_a) commands.

    Parameters
    ----------
    scenario
        The run's scenario: its robot, simulation, balance and fault tables.
    robot
        The nominal robot to design on (default: the scenario's ``[robot] model`` on
        twr's stage, :func:`twr.model.robot.load_robot`; without one, ``models/scene.xml``).

    The plant reads :attr:`shaper`, :attr:`balance` and their parameters at every
    :meth:`advance`, so replacing or editing them between calls takes effect; a shaper
    that is not a plain :class:`~twr.control.shaping.CommandShaper` has its ``step`` called.
    :attr:`engine` tells whether the inner control functions run compiled
    (``"jit"``) or as Python (``"python"``, under ``NUMBA_DISABLE_JIT=1``).
    """

    name = "mujoco"

    def __init__(self, scenario: Scenario, *, robot: Robot | None = None):
        super().__init__()
        sim = scenario.simulation
        c = scenario.controller
        if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
            raise ConfigError(
                "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
                "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
            )
        # The controllers' robot: the balance gains and limits are designed on it.
        self.nominal = robot if robot is not None else load_robot(scenario.robot.model)
        self._configure(self.nominal, scenario)
        # LQI: the integral of the speed error holds slopes and model error.
        self.balance: BalanceController = balance_controller_for(
            self.nominal, sim.inner_rate_hz, integral_weight=scenario.balance.integral_weight
        )
        self._steps_per_inner = round(1.0 / (sim.inner_rate_hz * sim.timestep))
        limits = robot_limits(self.nominal, c.v_max, c.w_max)
        # The simulated robot: the nominal one unless the scenario changes the world.
        self._robot = self.nominal
        if not (scenario.mismatch.nominal and scenario.ground.flat):
            if robot is not None:
                raise ConfigError(
                    "mismatch" if not scenario.mismatch.nominal else "ground",
                    "needs the plant to build the simulated robot from the scenario's robot "
                    "model; a robot passed in cannot be edited",
                )
            spec = scene_spec(scenario.robot.model)
            model = faults.simulated_model(spec, scenario.mismatch, scenario.ground)
            self._robot = Robot(model)
            self._configure(self._robot, scenario)
        dt_inner = self._steps_per_inner * sim.timestep
        pitch_pole = unstable_pole(self.balance.A, dt_inner)
        self.shaper = CommandShaper(
            limits, dt_inner, lead_zero=pitch_pole, ramp_time=2.0 / pitch_pole
        )
        # The trim leans in full up to the lean of the largest acceleration commanded
        # (set here, from the limits the plant starts with).
        largest = abs(self.balance.trim[0]) * limits.accel_max
        self.balance.trim_pitch_limit = largest if largest > 0.0 else math.inf
        self.engine = jit.ENGINE
        self._pitch_limit = math.radians(sim.pitch_limit_deg)
        self._timestep = sim.timestep
        self._io = np.zeros(_N_IO)
        self._steps_until_inner = 0
        self._physics_steps = 0
        self._step = 0
        self._init_faults(scenario, dt_inner)
        self._set_constants()
        jit.warm_up(self._warm_up)

    @staticmethod
    def _configure(robot: Robot, scenario: Scenario) -> None:
        robot.model.opt.timestep = scenario.simulation.timestep
        if scenario.robot.torque_limit is not None:
            robot.set_torque_limit(scenario.robot.torque_limit)

    def _init_faults(self, scenario: Scenario, dt_inner: float) -> None:
        """Sets up pushes, sensors, estimator and pose noise."""
        from twr.control.estimator import make_estimator
        from twr.sim.sensors import SensorReader

        self._seed = scenario.seed
        self.rng = np.random.default_rng(self._seed)
        self._pushes = faults.PushSchedule(scenario.pushes, self._timestep)
        self._next_event: float = math.inf
        self.estimator = None
        self.sensors = None
        if scenario.estimator.kind != "true":
            self.sensors = SensorReader(
                self.robot.model, self.robot.data, scenario.sensors, dt_inner, self.rng
            )
            sen = scenario.sensors
            self.estimator = make_estimator(
                scenario.estimator.kind,
                tau=scenario.estimator.tau_s,
                gyro_noise=sen.gyro_noise,
                accel_noise=sen.accel_noise,
                encoder_counts=sen.encoder_counts,
                A=self.balance.A,
                B=self.balance.B,
                dt=dt_inner,
                wheel_radius=self.nominal.rolling_radius,
                track_width=self.nominal.track_width,
                imu_height=self.nominal.imu_height,
                gravity=self.nominal.gravity,
            )
        sen = scenario.sensors
        self._pose_std = np.array(
            [sen.pose_noise_m, sen.pose_noise_m, math.radians(sen.pose_noise_deg)]
        )
        self._pose_noise = bool(self._pose_std.any())

    def _warm_up(self) -> None:
        """Calls each compiled function once, on scratch copies, so that the first run
        does not pay for compiling (or loading) them."""
        gains, model, params, state = (a.copy() for a in self.balance.kernel_inputs)
        shaper, shaper_state = (a.copy() for a in self.shaper.kernel_inputs)
        data = self.robot.data
        inner_update(
            *self.robot.state_views, data.warning.number, np.zeros_like(data.ctrl),
            self._io.copy(), shaper, shaper_state, gains, model, params, state, 0.0, 0.0, 0.0,
        )  # fmt: skip
        CommandShaper(self.limits, self.shaper.dt).step(0.0, 0.0)

    def _set_constants(self) -> None:
        """Writes the plant's constants of :func:`inner_update` into its ``io`` array: the
        robot's motor controls (read at every reset), the pitch limit and whether the
        LQR sees an estimate."""
        (ctrl_left, gear_left), (ctrl_right, gear_right) = self.robot.motor_controls
        self._io[:_USE_MEASURED + 1] = (
            ctrl_left, ctrl_right, gear_left, gear_right, self._pitch_limit,
            float(self.estimator is not None),
        )  # fmt: skip

    def response_delays(self) -> tuple[float, float]:
        """Returns the mean delays of the robot's speed and yaw-rate responses, s
        (:func:`twr.control.shaping.response_delays` of the nominal design)."""
        return response_delays(self.balance, self.shaper)

    @property
    def timestep(self) -> float:
        return self._timestep

    @property
    def limits(self) -> CommandLimits:
        """Returns the limits of the plant's shaper (:attr:`shaper`)."""
        return self.shaper.limits

    @property
    def robot(self) -> Robot:
        """Returns the simulated robot (the nominal one, unless the scenario changes it)."""
        return self._robot

    @property
    def pose_noisy(self) -> bool:
        """Returns whether the tracking law sees a noisy posture (:meth:`measured_posture`)."""
        return self._pose_noise

    def pitch_rate(self) -> float:
        return self._robot.balance_floats()[1]

    @property
    def steps_per_inner(self) -> int:
        """Returns the physics steps per inner-loop update."""
        return self._steps_per_inner

    @property
    def peak_pitch(self) -> float:
        """Returns the largest |pitch| seen by the inner loop, rad."""
        return float(self._io[_PEAK_PITCH])

    @property
    def peak_torque(self) -> float:
        """Returns the largest |wheel torque| commanded, N m."""
        return float(self._io[_PEAK_TORQUE])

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
        self._next_event = self._pushes.events[0] if self._pushes.events else math.inf
        self.robot.data.xfrc_applied[:] = 0.0
        self.balance.reset()
        self.shaper.reset(speed, 0.0)
        self._io[:] = 0.0
        self._set_constants()
        self._steps_until_inner = 0
        self._physics_steps = 0
        self.fell = False
        self.fall_time = None
        self.fall_reason = ""

    def posture(self) -> Array:
        return self.robot.posture()

    def advance(self, v: float, w: float, steps: int) -> None:
        """Runs ``steps`` physics steps with the outer command (v m/s, w rad/s) held."""
        if self.fell:
            return
        robot = self.robot
        model, data = robot.model, robot.data
        xmat, qvel = robot.state_views
        warnings, ctrl, io = data.warning.number, data.ctrl, self._io
        gains, lqi_model, params, state = self.balance.kernel_inputs
        shaper = self.shaper
        shaper_params, shaper_state = shaper.kernel_inputs
        # The stock shaper runs inside the kernel; any other is called here, as Python.
        own_shaper = type(shaper) is not CommandShaper
        io[_SHAPED] = float(own_shaper)
        v_ref, w_ref, a_ref = v, w, 0.0
        estimator, sensors = self.estimator, self.sensors
        per_inner, step_fn = self._steps_per_inner, mujoco.mj_step
        # Counters in locals: this loop runs at the inner rate.
        until_inner, step, event = self._steps_until_inner, self._step, self._next_event
        start = step
        while steps > 0:
            if step == event:
                self._step = step
                self._switch_pushes()
                event = self._next_event
            if until_inner == 0:
                if estimator is not None:
                    torques = (io[_LEFT], io[_RIGHT])
                    io[_MEASURED : _MEASURED + 4] = estimator.update(sensors.read(), torques)
                if own_shaper:
                    v_ref, w_ref = shaper.step(v, w)
                    a_ref = getattr(shaper, "accel", 0.0)
                status = inner_update(
                    xmat, qvel, warnings, ctrl, io, shaper_params, shaper_state, gains,
                    lqi_model, params, state, v_ref, w_ref, a_ref,
                )  # fmt: skip
                if status != OK:
                    self._physics_steps += step - start
                    self._step, self._steps_until_inner = step, until_inner
                    self._fall_status(status)
                    return
                until_inner = per_inner
            n = steps if steps < until_inner else until_inner
            if event < step + n:
                n = int(event) - step
            step_fn(model, data, n)
            step += n
            steps -= n
            until_inner -= n
            if step == event:  # a push ends (or starts) right here
                self._step = step
                self._switch_pushes()
                event = self._next_event
        self._physics_steps += step - start
        self._step, self._steps_until_inner = step, until_inner
        if robot.has_warning():
            self._fall_status(FELL_WARNING)

    def _fall_status(self, status: int) -> None:
        self._fall(fall_reason(status, float(self._io[_FALL_PITCH]), tuple(self.robot.warnings())))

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
        if self._pose_noise:
            p = p + self._pose_std * self.rng.standard_normal(3)
            p[2] = wrap_angle(p[2])
        return p

    def _fall(self, reason: str) -> None:
        self.fell = True
        # The plant's own clock: MuJoCo may have reset data.time with the state.
        self.fall_time = round(self._physics_steps * self._timestep, 9)
        self.fall_reason = reason

    def readings(self) -> tuple[float, float, float, float, float]:
        """Returns (v_a m/s, w_a rad/s, pitch rad, torque_left N m, torque_right N m)."""
        pitch, _, speed, yaw_rate = self.robot.balance_floats()
        return speed, yaw_rate, pitch, float(self._io[_LEFT]), float(self._io[_RIGHT])

    def saturation_fraction(self) -> float:
        """Returns the share of inner updates in which a wheel hit its torque limit."""
        updates = self._io[_UPDATES]
        return float(self._io[_SATURATED] / updates) if updates else 0.0

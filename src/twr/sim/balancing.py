"""The balancing robot as a plant of the tracking loop: MuJoCo physics plus the inner loop.

This is where the balance law (:mod:`twr.control.balance`, no MuJoCo) meets the
physics (:mod:`twr.model.robot`, no control decisions). Within each outer period the
plant

1. shapes the held command ``(v_a, w_a)`` into one the robot can follow (its
   :attr:`~BalancingPlant.shaper`, by default :class:`twr.control.shaping.CommandShaper`),
2. runs the inner LQI at ``simulation.inner_rate_hz``, holding torques between
   updates, and the physics at ``simulation.timestep`` (:class:`twr.sim.world.World`,
   which switches the pushes),
3. watches for a fall: pitch beyond ``simulation.pitch_limit_deg``, a non-finite
   state or estimate, or a MuJoCo warning (which means the physics is no longer
   trustworthy). A fall stops the plant; it is reported, never raised.

Each inner update is one compiled function, :func:`twr.sim.inner.inner_update`, between
``mujoco.mj_step`` calls. The balance law, command limits and estimator are designed on
the NOMINAL robot; the simulated one may differ (``[mismatch]``, ``[ground]``). All
randomness comes from a generator seeded with ``scenario.seed`` at every
:meth:`BalancingPlant.reset`.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from twr.config import Scenario
from twr.control.balance import BalanceController
from twr.control.cascade import response_delays, unstable_pole
from twr.control.estimator import make_estimator
from twr.control.laws.lean import LeanModel, lean_model
from twr.control.limits import UNLIMITED, CommandLimits, robot_limits
from twr.control.lqi import balance_design_for
from twr.control.observation import Shaper
from twr.control.shaping import LEAD_RATIO, CommandShaper, runs_in_kernel
from twr.core import jit
from twr.core.errors import ConfigError
from twr.core.kinematics import Array
from twr.core.timing import grid_time, rate_steps
from twr.model.robot import Robot, load_robot
from twr.sim.inner import FELL_WARNING, OK, InnerIO, fall_reason, inner_update
from twr.sim.plant import Plant
from twr.sim.sensors import PoseNoise, SensorReader
from twr.sim.stepping import advance
from twr.sim.world import World, fit_to_scenario

_NO_SHAPER = (np.zeros(0), np.zeros(0))  # what the kernel is given when it does not shape


@runtime_checkable
class LimitedShaper(Shaper, Protocol):
    """A :class:`twr.control.observation.Shaper` that also declares ``limits``, the
    :class:`~twr.control.limits.CommandLimits` it holds the commands to: the plant
    reports them as its own (:attr:`BalancingPlant.limits`)."""

    limits: CommandLimits


class BalancingPlant(Plant):
    """TWR-A as the balancing robot in MuJoCo, driven by (v_a, w_a) commands.

    Parameters
    ----------
    scenario
        The run's scenario: its robot, simulation, balance, sensor, estimator and fault
        tables.
    robot
        The nominal robot to design on (default: the scenario's ``[robot] model`` on
        twr's stage, :func:`twr.model.robot.load_robot`; without one, ``models/scene.xml``).
    shaper
        What turns the held command into the inner loop's reference, a
        :class:`LimitedShaper`; None: the stock :class:`~twr.control.shaping.CommandShaper`
        on the robot's limits (:func:`~twr.control.limits.robot_limits`), with its speed
        lead's zero at the robot's pitch pole and its ramp time the delay of that pole.

    How the shaper runs is decided when it is set and shown by :attr:`shaper_in_kernel`:
    the stock shaper's step runs inside the compiled inner update; any other (a subclass
    that overrides ``step`` or ``accel``, a shaper of one's own) is called from Python at
    every inner update, and its ``accel`` read as the acceleration reference (m/s^2).
    The plant reads :attr:`shaper`, :attr:`balance` and their parameters at every
    :meth:`advance`, so replacing or editing them between calls takes effect.
    :attr:`engine` tells whether the inner update runs compiled (``"jit"``) or as
    Python (``"python"``, under ``NUMBA_DISABLE_JIT=1``).

    Readings (:meth:`readings`): the chassis forward velocity (m/s), its heading rate
    (rad/s), its pitch (rad) and the (left, right) wheel torques of the last inner
    update (N m).
    """

    name = "mujoco"
    engine = jit.ENGINE

    def __init__(
        self,
        scenario: Scenario,
        *,
        robot: Robot | None = None,
        shaper: LimitedShaper | None = None,
    ):
        super().__init__()
        sim, c = scenario.simulation, scenario.controller
        if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
            raise ConfigError(
                "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
                "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
            )
        # The controllers' robot: the balance law, the limits and the estimator are
        # designed on it. The LQI's integral of the speed error holds slopes and model error.
        self.nominal = robot if robot is not None else load_robot(scenario.robot.model)
        fit_to_scenario(self.nominal, scenario)
        design = balance_design_for(
            self.nominal, sim.inner_rate_hz, integral_weight=scenario.balance.integral_weight
        )
        self.world = World(scenario, self.nominal, editable=robot is None)
        self._per_inner = rate_steps(sim.inner_rate_hz, sim.timestep, "simulation.inner_rate_hz")
        if shaper is None:
            pole = unstable_pole(design.A, design.dt)
            limits = robot_limits(self.nominal, c.v_max, c.w_max)
            shaper = CommandShaper(limits, design.dt, lead_zero=pole, ramp_time=2.0 / pole)
        self.shaper = shaper
        # The trim leans in full up to the lean of the largest acceleration the shaper
        # commands (set here, from the limits the plant starts with).
        largest = abs(design.trim[0]) * self.shaper.limits.accel_max
        self.balance = BalanceController(
            design, trim_pitch_limit=largest if largest > 0.0 else math.inf
        )
        self._seed = scenario.seed
        self.rng = np.random.default_rng(self._seed)
        self._pose = PoseNoise(scenario.sensors)
        self.estimator = None
        self.sensors = None
        if scenario.estimator.kind != "true":
            robot_sim, sen = self.robot, scenario.sensors
            self.sensors = SensorReader(robot_sim.model, robot_sim.data, sen, design.dt, self.rng)
            self.estimator = make_estimator(
                scenario.estimator.kind, tau=scenario.estimator.tau_s,
                gyro_noise=sen.gyro_noise, accel_noise=sen.accel_noise,
                encoder_counts=sen.encoder_counts, A=design.A, B=design.B, dt=design.dt,
                wheel_radius=self.nominal.rolling_radius, track_width=self.nominal.track_width,
                imu_height=self.nominal.imu_height, gravity=self.nominal.gravity,
            )  # fmt: skip
        self._pitch_limit = math.radians(sim.pitch_limit_deg)
        self._inner = InnerIO()
        self.until_inner = 0
        self._reset_inner()
        jit.warm_up(self._warm_up)

    # -- what the plant is ---------------------------------------------------------------

    @property
    def shaper(self) -> LimitedShaper:
        """Returns the shaper between the outer command and the inner loop."""
        return self._shaper

    @shaper.setter
    def shaper(self, value: LimitedShaper) -> None:
        if not isinstance(value, LimitedShaper):
            raise TypeError(f"shaper: {type(value).__name__} needs reset(v, w), step(v_cmd, "
                            "w_cmd), accel and limits (twr.sim.balancing.LimitedShaper)")
        self._shaper = value
        self._shaper_in_kernel = runs_in_kernel(value)
        self._views = None

    @property
    def shaper_in_kernel(self) -> bool:
        """Returns whether the shaper runs in the compiled inner update (``runs_in_kernel``)."""
        return self._shaper_in_kernel

    @property
    def timestep(self) -> float:
        return self.robot.timestep

    @property
    def limits(self) -> CommandLimits:
        """Returns the limits of the plant's shaper (:attr:`shaper`)."""
        return self._shaper.limits

    @property
    def robot(self) -> Robot:
        """Returns the simulated robot (the nominal one, unless the scenario changes it)."""
        return self.world.robot

    @property
    def steps_per_inner(self) -> int:
        """Returns the physics steps per inner-loop update."""
        return self._per_inner

    def response_delays(self) -> tuple[float, float]:
        """Returns the mean delays (s) of the speed and yaw-rate responses of the nominal
        design (:func:`~twr.control.cascade.response_delays`), through the lead of a
        :class:`~twr.control.shaping.CommandShaper`, else of the inner loop alone."""
        shaper = self._shaper
        if isinstance(shaper, CommandShaper):
            zero, ratio = shaper.lead_zero, shaper.lead_ratio
        else:
            zero, ratio = math.inf, LEAD_RATIO
        return response_delays(self.balance.design, lead_zero=zero, lead_ratio=ratio)

    def lean_model(self) -> LeanModel:
        """Returns :func:`twr.control.laws.lean_model` of the nominal design."""
        return lean_model(self.balance.design)

    # -- running -------------------------------------------------------------------------

    def reset(self, posture: Array, speed: float, *, pitch: float = 0.0) -> None:
        """Places TWR-A at ``posture`` ``(x m, y m, psi rad)`` moving forward at ``speed``
        m/s, pitched by ``pitch`` rad (the estimator, if any, starts upright)."""
        x, y, heading = (float(p) for p in posture)
        self.robot.reset(x=x, y=y, heading=heading, speed=speed, pitch=pitch)
        # A fresh generator per run: the same scenario and seed give the same run.
        self.rng = np.random.default_rng(self._seed)
        if self.sensors is not None:
            self.sensors.reset(self.rng)
            self.estimator.reset(speed)
        self.world.reset()
        self.balance.reset()
        self._shaper.reset(speed, 0.0)
        self._reset_inner()
        self.until_inner = 0
        self.fell = False
        self.fall_time = None
        self.fall_reason = ""

    def _reset_inner(self) -> None:
        estimated = self.estimator is not None
        self._inner.reset(self.robot.motor_controls, self._pitch_limit, estimated=estimated)

    def advance(self, v: float, w: float, steps: int, accel: float = 0.0) -> None:
        """Runs ``steps`` physics steps with the outer command (v m/s, w rad/s) held, the
        inner loop leaning for ``accel`` (m/s^2) on top of the shaper's acceleration.

        With the stock shaper and the true state, the whole period is one compiled call
        (:func:`twr.sim.stepping.advance`, which steps MuJoCo itself); a shaper of one's
        own or an estimator is called from Python at each inner update.
        """
        if self.fell:
            return
        inner = self._inner
        inner.shaped = not self._shaper_in_kernel
        if self.steps_compiled:
            status = self._advance_compiled(v, w, accel, steps)
        else:
            status = self._advance_python(v, w, accel, steps)
        if status != OK:
            self._fall(status)
        elif self.robot.has_warning():
            self._fall(FELL_WARNING)

    def kernel_views(self) -> tuple:
        """Returns what :func:`twr.sim.stepping.advance` takes of this plant before the
        command: the model's and data's addresses, MuJoCo's arrays, the inner update's,
        the shaper's, the LQI's and the pushes' (the stock shaper only).

        The arrays are the objects' own, written in place, so the tuple is made again
        only when :attr:`shaper` or :attr:`balance` is replaced.
        """
        key = (id(self._shaper), id(self.balance))
        if self._views is None or self._views[0] != key:
            robot, world = self.robot, self.world
            data = robot.data
            xmat, qvel = robot.state_views
            shaper = self._shaper.kernel_inputs if self._shaper_in_kernel else _NO_SHAPER
            views = (
                robot.model._address, data._address, xmat, qvel, data.warning.number,
                data.ctrl, world.xfrc, self._inner.array, *shaper, *self.balance.kernel_inputs,
                world.pushes, world.push_vectors, world.push_fixed,
            )  # fmt: skip
            self._views = (key, views)
        return self._views[1]

    def _advance_compiled(self, v: float, w: float, accel: float, steps: int) -> int:
        world = self.world
        status, self.until_inner, step, event = advance(
            *self.kernel_views(), v, w, accel, steps, self.until_inner, self._per_inner,
            world.steps, world.next_event,
        )  # fmt: skip
        world.moved_to(step, event)
        return status

    def _advance_python(self, v: float, w: float, accel: float, steps: int) -> int:
        robot, world, inner = self.robot, self.world, self._inner
        xmat, qvel = robot.state_views
        data = robot.data
        warnings, ctrl, io = data.warning.number, data.ctrl, inner.array
        gains, lqi_model, params, state = self.balance.kernel_inputs
        shaper, in_kernel = self._shaper, self._shaper_in_kernel
        shaper_params, shaper_state = shaper.kernel_inputs if in_kernel else _NO_SHAPER
        v_ref, w_ref, a_ref = v, w, accel
        estimator, sensors = self.estimator, self.sensors
        per_inner, until = self._per_inner, self.until_inner
        while steps > 0:
            if until == 0:
                if estimator is not None:
                    inner.set_estimate(estimator.update(sensors.read(), inner.torques))
                if not in_kernel:
                    v_ref, w_ref = (float(x) for x in shaper.step(v, w))
                    a_ref = float(shaper.accel) + accel
                status = inner_update(
                    xmat, qvel, warnings, ctrl, io, shaper_params, shaper_state, gains,
                    lqi_model, params, state, v_ref, w_ref, a_ref,
                )  # fmt: skip
                if status != OK:
                    self.until_inner = 0
                    return status
                until = per_inner
            n = steps if steps < until else until
            world.step(n)
            steps -= n
            until -= n
        self.until_inner = until
        return OK

    @property
    def steps_compiled(self) -> bool:
        """Returns whether :meth:`advance` is one compiled call: the stock shaper (in the
        kernel) and the true state (no estimator, which runs in Python)."""
        return self._shaper_in_kernel and self.estimator is None

    def pose_noise_draws(self, n: int) -> np.ndarray:
        """Returns the pose noise (m, m, rad) of the next ``n`` updates, (n, 3), drawn from
        the run's generator in the order :meth:`measured_posture` would draw it."""
        return self._pose.draws(n, self.rng)

    def compiled_run(self, loop, law):
        """Returns the compiled outer loop (:class:`twr.sim.compiled.CompiledRun`) for a
        built-in law when :attr:`steps_compiled`, else None."""
        from twr.sim.compiled import CompiledRun

        compiled = self.steps_compiled and CompiledRun.takes(law)
        return CompiledRun(loop, law) if compiled else None

    def fall_at(self, status: int | None) -> None:
        """Records the fall a compiled caller met: its :mod:`twr.sim.inner` status, or
        None for a MuJoCo warning after the last inner update."""
        self._fall(FELL_WARNING if status is None else status)

    def _fall(self, status: int) -> None:
        self.fell = True
        # The world's clock: MuJoCo may have reset data.time with the state.
        self.fall_time = grid_time(self.world.steps, self.timestep)
        warnings = tuple(self.robot.warnings())
        self.fall_reason = fall_reason(status, self._inner.fall_pitch, warnings)

    def _warm_up(self) -> None:
        """Calls each compiled function once, on scratch copies, so that the first run
        does not pay for compiling (or loading) them."""
        gains, model, params, state = (a.copy() for a in self.balance.kernel_inputs)
        scratch = CommandShaper(UNLIMITED, self.balance.dt)
        shaper, shaper_state = scratch.kernel_inputs
        data = self.robot.data
        inner_update(
            *self.robot.state_views, data.warning.number, np.zeros_like(data.ctrl),
            self._inner.array.copy(), shaper, shaper_state, gains, model, params, state,
            0.0, 0.0, 0.0,
        )  # fmt: skip
        scratch.step(0.0, 0.0)
        # No steps: nothing moves, but the kernels that step MuJoCo are compiled (or loaded).
        views = self.kernel_views()
        advance(*views, 0.0, 0.0, 0.0, 0, 0, self._per_inner, 0, self.world.next_event)
        self.world.step(0)

    # -- reading -------------------------------------------------------------------------

    def posture(self) -> Array:
        return self.robot.posture()

    @property
    def pose_noisy(self) -> bool:
        """Returns whether the tracking law sees a noisy posture (:meth:`measured_posture`)."""
        return self._pose.noisy

    def measured_posture(self, true: Array) -> Array:
        """Returns the posture the tracking law sees: the ``true`` one, just read, plus the
        scenario's pose noise (:class:`twr.sim.sensors.PoseNoise`)."""
        return self._pose.measure(true, self.rng)

    def readings(self) -> tuple[float, float, float, float, float]:
        """Returns (v_a m/s, w_a rad/s, pitch rad, torque_left N m, torque_right N m)."""
        pitch, _, speed, yaw_rate = self.robot.balance_floats()
        return (speed, yaw_rate, pitch, *self._inner.torques)

    def pitch_rate(self) -> float:
        return self.robot.balance_floats()[1]

    def saturation_fraction(self) -> float:
        """Returns the share of inner updates in which a wheel hit its torque limit."""
        return self._inner.saturation_fraction()

    @property
    def peak_pitch(self) -> float:
        """Returns the largest |pitch| seen by the inner loop, rad."""
        return self._inner.peak_pitch

    @property
    def peak_torque(self) -> float:
        """Returns the largest |wheel torque| commanded, N m."""
        return self._inner.peak_torque

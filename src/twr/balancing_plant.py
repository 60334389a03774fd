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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from twr.balance import BalanceController, balance_controller_for
from twr.errors import ConfigError
from twr.kinematics import Array
from twr.robot import Robot
from twr.scenario import Scenario

GRAVITY = 9.81  # m/s^2

_ACCEL_LEAN = math.radians(8.0)
"""Lean angle that a sustained forward acceleration may need, rad.

A wheeled pendulum accelerating at a leans by atan(a / g); 8 deg gives
a = g tan(8 deg) = 1.38 m/s^2, leaving pitch and torque headroom for balance."""

_ROLLOVER_MARGIN = 0.5
"""Fraction of the static rollover acceleration g (track / 2) / h allowed in turns."""

_YAW_ACCEL = 40.0
"""Slew limit on the yaw-rate reference, rad/s^2: a 1 rad/s step takes 25 ms, about
the inner yaw loop's own rise (14 ms), so it only takes the edge off yaw steps."""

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
    """Turns a held outer command into a feasible inner reference, one inner step at a time.

    Pure arithmetic on floats, a function of ``dt`` only (no MuJoCo).
    """

    def __init__(self, limits: CommandLimits, dt: float):
        self.limits = limits
        self._dv = limits.accel_max * dt
        self._dw = limits.yaw_accel_max * dt
        self.v = 0.0
        self.w = 0.0

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        """Starts the shaped reference at (v m/s, w rad/s)."""
        self.v, self.w = v, w

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        """Returns the next (v_ref m/s, w_ref rad/s) toward the command."""
        lim = self.limits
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


class BalancingPlant:
    """TWR-A as the balancing robot in MuJoCo, driven by (v_a, w_a) commands."""

    name = "mujoco"

    def __init__(self, scenario: Scenario, *, robot: Robot | None = None):
        sim = scenario.simulation
        c = scenario.controller
        if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
            raise ConfigError(
                "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
                "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
            )
        self.robot = robot if robot is not None else Robot()
        self.robot.model.opt.timestep = sim.timestep
        if scenario.robot.torque_limit is not None:
            self.robot.set_torque_limit(scenario.robot.torque_limit)
        self.balance: BalanceController = balance_controller_for(self.robot, sim.inner_rate_hz)
        self._steps_per_inner = round(1.0 / (sim.inner_rate_hz * sim.timestep))
        self.limits = robot_limits(self.robot, c.v_max, c.w_max)
        self.shaper = CommandShaper(self.limits, self._steps_per_inner * sim.timestep)
        self._pitch_limit = math.radians(sim.pitch_limit_deg)
        self._timestep = sim.timestep
        self._torques = np.zeros(2)
        self._steps_until_inner = 0
        self.fell = False
        self.fall_time: float | None = None
        self.fall_reason = ""
        self._inner_updates = 0
        self._saturated_updates = 0

    def reset(self, posture: Array, speed: float) -> None:
        x, y, heading = (float(p) for p in posture)
        self.robot.reset(x=x, y=y, heading=heading, speed=speed)
        self.balance.reset()
        self.shaper.reset(speed, 0.0)
        self._torques = np.zeros(2)
        self._steps_until_inner = 0
        self.fell = False
        self.fall_time = None
        self.fall_reason = ""
        self._inner_updates = self._saturated_updates = 0

    def posture(self) -> Array:
        return self.robot.posture()

    def advance(self, v: float, w: float, steps: int) -> None:
        """Runs ``steps`` physics steps with the outer command (v m/s, w rad/s) held."""
        robot, balance = self.robot, self.balance
        while steps > 0 and not self.fell:
            if self._steps_until_inner == 0:
                s = robot.balance_state()
                if not np.all(np.isfinite(s)):
                    self._fall("non-finite state")
                    return
                if abs(s[0]) > self._pitch_limit:
                    self._fall(f"pitch {math.degrees(s[0]):.1f} deg beyond the limit")
                    return
                v_ref, w_ref = self.shaper.step(v, w)
                self._torques = balance.step(s, v_ref, w_ref)
                self._inner_updates += 1
                self._saturated_updates += bool(balance.saturated)
                robot.apply(self._torques)
                self._steps_until_inner = self._steps_per_inner
            n = min(steps, self._steps_until_inner)
            robot.step(n)
            steps -= n
            self._steps_until_inner -= n
            if robot.has_warning():
                self._fall("MuJoCo warning: " + ", ".join(robot.warnings()))
                return

    def _fall(self, reason: str) -> None:
        self.fell = True
        self.fall_time = self.robot.time
        self.fall_reason = reason

    def readings(self) -> tuple[float, float, float, float, float]:
        s = self.robot.balance_state()
        return (
            float(s[2]),
            float(s[3]),
            float(s[0]),
            float(self._torques[0]),
            float(self._torques[1]),
        )

    def saturation_fraction(self) -> float:
        return self._saturated_updates / self._inner_updates if self._inner_updates else 0.0

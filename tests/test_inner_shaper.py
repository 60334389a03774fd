"""The shaper between the loops: its lead against the continuous one, and how the
balancing plant takes a shaper and runs it (inside its kernel, or from Python)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.config import Scenario
from twr.control.balance import allocate_torques
from twr.control.cascade import response_delays
from twr.control.limits import UNLIMITED, CommandLimits, robot_limits
from twr.control.shaping import CommandShaper, PassThrough, runs_in_kernel
from twr.sim.balancing import BalancingPlant


@pytest.fixture(scope="module")
def plant() -> BalancingPlant:
    return BalancingPlant(Scenario())


def test_the_discrete_lead_is_the_continuous_one_at_its_samples():
    # The lead (1 + s/wz) / (1 + s/wp) answers a unit step with 1 + (wp/wz - 1) e^(-wp t);
    # held between updates, the discrete lead is exact at the samples (1e-12: rounding).
    zero, ratio, dt = 9.0, 5.0, 0.002
    shaper = CommandShaper(UNLIMITED, dt, lead_zero=zero, lead_ratio=ratio)
    shaper.reset()
    for k in range(1, 500):
        v, _ = shaper.step(1.0, 0.0)
        assert v == pytest.approx(1.0 + (ratio - 1.0) * math.exp(-ratio * zero * k * dt), abs=1e-12)


class _Attributed(CommandShaper):
    """Only adds an attribute: its step is still the stock kernel."""

    label = "mine"


class _OwnStep(CommandShaper):
    def step(self, v_cmd, w_cmd):
        return super().step(0.5 * v_cmd, w_cmd)


class _OwnAccel(CommandShaper):
    @property
    def accel(self):
        return 0.0


class _Fixed:
    """A shaper of one's own: a fixed reference and acceleration, whatever the command."""

    limits = UNLIMITED

    def __init__(self, v: float, w: float, accel: float):
        self.v, self.w, self.accel = v, w, accel

    def reset(self, v: float = 0.0, w: float = 0.0) -> None:
        pass

    def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
        return self.v, self.w


def test_a_shaper_runs_in_the_kernel_only_with_the_stock_step_and_accel():
    limits, dt = UNLIMITED, 0.002
    assert runs_in_kernel(CommandShaper(limits, dt))
    assert runs_in_kernel(_Attributed(limits, dt))
    assert not runs_in_kernel(_OwnStep(limits, dt))
    assert not runs_in_kernel(_OwnAccel(limits, dt))
    assert not runs_in_kernel(PassThrough())
    assert not runs_in_kernel(_Fixed(0.0, 0.0, 0.0))


def test_the_stock_shaper_is_built_on_the_robots_limits(plant):
    c = Scenario().controller
    assert plant.shaper_in_kernel and isinstance(plant.shaper, CommandShaper)
    assert plant.limits == robot_limits(plant.nominal, c.v_max, c.w_max)
    assert plant.limits is plant.shaper.limits  # derived, not kept twice


def test_a_shaper_given_to_the_plant_sets_its_limits_and_delays():
    plant = BalancingPlant(Scenario(), shaper=PassThrough())
    assert not plant.shaper_in_kernel
    assert plant.limits is UNLIMITED
    # No lead in front of the inner loop: the delays are the inner loop's alone.
    assert plant.response_delays() == response_delays(plant.balance.design)
    # A pass-through shaper makes no acceleration, so the trim never needs fading.
    assert plant.balance.trim_pitch_limit == math.inf


def test_a_shaper_of_ones_own_is_called_and_its_accel_read():
    # The first update of a run, from rest: the reference model starts at the robot's
    # state s, so the LQI's torques are its proportional law on the shaper's reference,
    # allocated: alloc(tau_a a - K_ref (s - (theta_a a, 0, v, w))), written here with
    # numpy (1e-12: rounding). The command given to the plant is ignored by this shaper.
    v, w, accel = 0.3, -0.2, 0.7
    plant = BalancingPlant(Scenario(), shaper=_Fixed(v, w, accel))
    assert not plant.shaper_in_kernel
    assert plant.balance.trim_pitch_limit == math.inf  # no limit on the acceleration
    plant.reset(np.zeros(3), 0.0)
    s = np.array(plant.robot.balance_floats())
    plant.advance(1.0, 1.0, 1)
    design = plant.balance.design
    lean, torque = design.trim
    raw = torque * accel - design.K_ref @ (s - [lean * accel, 0.0, v, w])
    expected = allocate_torques(*raw, design.torque_limit)
    np.testing.assert_allclose(plant.readings()[3:], expected, atol=1e-12)


class _NoLimits:
    accel = 0.0

    def reset(self, v=0.0, w=0.0):
        pass

    def step(self, v_cmd, w_cmd):
        return v_cmd, w_cmd


@pytest.mark.parametrize("shaper", [object(), _NoLimits()])
def test_what_is_not_a_shaper_with_limits_is_refused(plant, shaper):
    with pytest.raises(TypeError, match="shaper"):
        plant.shaper = shaper


def test_robot_limits_take_gravity_from_the_robot():
    # The closed forms on any robot: the lean-limited acceleration g tan 8 deg, half of
    # it to brake with, and half the static rollover acceleration g (b / 2) / h.
    class Robot:
        gravity, track_width = 3.71, 0.3

        def com_height(self) -> float:
            return 0.2

    lim = robot_limits(Robot(), v_max=1.0, w_max=2.0)
    g = Robot.gravity
    assert lim.accel_max == pytest.approx(g * math.tan(math.radians(8.0)), rel=1e-15)
    assert lim.braking_accel == pytest.approx(0.5 * lim.accel_max, rel=1e-15)
    assert lim.lateral_accel_max == pytest.approx(0.5 * g * 0.15 / 0.2, rel=1e-15)
    assert (lim.v_max, lim.w_max) == (1.0, 2.0)
    assert isinstance(lim, CommandLimits)

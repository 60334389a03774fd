"""Command shaping between the loops: the lead compensator and the cascade it damps."""

import math

import pytest

from twr import scenario as sc
from twr.balancing_plant import BalancingPlant
from twr.shaping import CommandLimits, CommandShaper, along_track_damping, unstable_pole
from twr.tracking import lqr_gain


@pytest.fixture(scope="module")
def plant():
    return BalancingPlant(sc.BUILTIN["paper-1"][1])


def test_unstable_pole_is_the_pendulum_mode(plant):
    # A point-mass pendulum falls at sqrt(g / h); the robot's wheels and distributed
    # chassis move it, but it must stay within a factor 1.5 of that (h = COM height).
    pole = unstable_pole(plant.balance.A, plant.balance.dt)
    point_mass = math.sqrt(9.81 / plant.robot.com_height())
    assert point_mass / 1.5 < pole < point_mass * 1.5


def test_lead_is_what_damps_the_paper_gain_on_a_balancing_robot(plant):
    # The design reason of the lead (CommandShaper docstring), checked on the linearized
    # cascade: at the paper's along-track gain the mode is nearly undamped without it.
    gain = -lqr_gain(1.0, 0.0)[0][0, 0]  # 5.48 1/s, eq. (54)
    zero = unstable_pole(plant.balance.A, plant.balance.dt)
    assert along_track_damping(plant.balance, gain) < 0.1
    assert along_track_damping(plant.balance, gain, lead_zero=zero) > 0.25
    # And a slow outer loop needs no help: damping grows as the gain falls.
    assert along_track_damping(plant.balance, 2.0) > along_track_damping(plant.balance, gain)


def test_shaper_lead_has_unit_dc_gain_and_the_limits_hold():
    # A lead (1 + s/wz) / (1 + s/wp) passes a constant unchanged; the slew limit caps the
    # change per step at accel_max dt and the speed limit caps the level.
    limits = CommandLimits(v_max=2.0, w_max=3.0, accel_max=1.0, braking_accel=0.5,
                           lateral_accel_max=3.0, yaw_accel_max=40.0)  # fmt: skip
    dt = 0.002
    shaper = CommandShaper(limits, dt, lead_zero=9.0)
    shaper.reset(0.0)
    previous = 0.0
    for _ in range(5000):
        v, _ = shaper.step(1.5, 0.0)
        assert abs(v - previous) <= limits.accel_max * dt + 1e-12
        previous = v
    assert v == pytest.approx(1.5, abs=1e-9)
    for _ in range(5000):
        v, _ = shaper.step(5.0, 0.0)
    assert v == pytest.approx(2.0)

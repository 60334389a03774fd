"""Command shaping between the loops: the lead compensator and the cascade it damps."""

import math

import pytest

from twr import config as sc
from twr.control.cascade import along_track_damping, response_delays, unstable_pole
from twr.control.laws import lqr_gain
from twr.control.limits import CommandLimits
from twr.control.shaping import CommandShaper
from twr.core.errors import ConfigError
from twr.sim.balancing import BalancingPlant


@pytest.fixture(scope="module")
def plant():
    return BalancingPlant(sc.BUILTIN["paper-1"][1])


def test_unstable_pole_is_the_pendulum_mode(plant):
    # A point-mass pendulum falls at sqrt(g / h); the robot's wheels and distributed
    # chassis move it, but it must stay within a factor 1.5 of that (h = COM height).
    design = plant.balance.design
    pole = unstable_pole(design.A, design.dt)
    point_mass = math.sqrt(plant.robot.gravity / plant.robot.com_height())
    assert point_mass / 1.5 < pole < point_mass * 1.5


def test_lead_is_what_damps_the_paper_gain_on_a_balancing_robot(plant):
    # The design reason of the lead (CommandShaper docstring), checked on the linearized
    # cascade: at the paper's along-track gain the mode is nearly undamped without it.
    gain = -lqr_gain(1.0, 0.0)[0][0, 0]  # 5.48 1/s, eq. (54)
    design = plant.balance.design
    zero = unstable_pole(design.A, design.dt)
    assert along_track_damping(design, gain) < 0.1
    assert along_track_damping(design, gain, lead_zero=zero) > 0.25
    # And a slow outer loop needs no help: damping grows as the gain falls.
    assert along_track_damping(design, 2.0) > along_track_damping(design, gain)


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


def test_acceleration_reference_commits_to_long_ramps_only():
    # The closed form of the shaping docstring: a command step of dv from rest is slewed
    # at a per second, leaving the gap dv - a t; the reference is a clip(gap / (a T) - 1,
    # 0, 1) in the step's direction, reached at a / T per second, so a min(t / T, that)
    # (its fall with the gap has that same rate). 1e-9: rounding of the slewed sum. A
    # change the slew closes within T never leans, and without a ramp time nothing does.
    limits = CommandLimits(v_max=5.0, w_max=3.0, accel_max=1.0, braking_accel=0.5,
                           lateral_accel_max=3.0, yaw_accel_max=40.0)  # fmt: skip
    dt, ramp, a = 0.002, 0.2, limits.accel_max
    for dv in (1.5, -1.5, 0.19):
        shaper = CommandShaper(limits, dt, ramp_time=ramp)
        shaper.reset(0.0)
        leaned = 0
        for k in range(1, 1000):
            shaper.step(dv, 0.0)
            gap = abs(dv) - min(k * a * dt, abs(dv))
            share = min(max(gap / (a * ramp) - 1.0, 0.0), 1.0, k * dt / ramp)
            assert shaper.accel == pytest.approx(math.copysign(a * share, dv), abs=1e-9)
            leaned += shaper.accel != 0.0
        # Leaning while more than T of the ramp is left: (|dv| - a T) / (a dt) steps.
        steps = max(abs(dv) - a * ramp, 0.0) / (a * dt)
        assert leaned == pytest.approx(steps, abs=1)
    # A command reversed mid-ramp (at +a) turns the reference round at a / T per
    # second: from +a to -a in 2 T, through zero at T.
    shaper = CommandShaper(limits, dt, ramp_time=ramp)
    shaper.reset(0.0)
    for _ in range(300):
        shaper.step(1.5, 0.0)
    assert shaper.accel == a
    turn = []
    for _ in range(2 * round(ramp / dt)):
        shaper.step(-1.5, 0.0)
        turn.append(shaper.accel)
    expected = [a - (k + 1) * a * dt / ramp for k in range(len(turn))]
    assert turn == pytest.approx(expected, abs=1e-9)
    plain = CommandShaper(limits, dt)
    plain.step(1.5, 0.0)
    assert plain.accel == 0.0


def test_response_delays_are_the_areas_above_the_simulated_step_responses(plant):
    # An independent integration: a unit speed and yaw-rate command stepped through the
    # plant's own shaper (slew and rollover limits lifted, as the linear figure leaves
    # them out) into the inner closed loop on the reduced model, summing 1 - y over
    # 10 s. The closed form and the sum agree to rounding (1e-9 s).
    import dataclasses

    import numpy as np

    design = plant.balance.design
    a, b, k, dt = design.A, design.B, design.command_gain, design.dt
    closed, drive = a - b @ k, b @ k
    free = dataclasses.replace(
        plant.limits, v_max=10.0, accel_max=1e9, lateral_accel_max=1e9, yaw_accel_max=1e9
    )
    area = []
    for channel, command in ((2, (1.0, 0.0)), (3, (0.0, 1.0))):  # each step alone
        shaper = CommandShaper(free, dt, lead_zero=plant.shaper.lead_zero)
        shaper.reset()
        x, total = np.zeros(4), 0.0
        for _ in range(round(10.0 / dt)):
            v_ref, w_ref = shaper.step(*command)
            # The speed reference is the lead's output; the yaw rate has no lead.
            x = closed @ x + drive[:, 2] * v_ref + drive[:, 3] * w_ref
            total += (1.0 - x[channel]) * dt
        area.append(total)
    speed, yaw = response_delays(design, lead_zero=plant.shaper.lead_zero)
    assert (speed, yaw) == plant.response_delays()  # the plant's, through its shaper's lead
    assert speed == pytest.approx(area[0], abs=1e-9)
    assert yaw == pytest.approx(area[1], abs=1e-9)
    assert 0.1 < speed < 2.0 and 0.0 < yaw < 0.05  # a lagging speed, a fast yaw loop


@pytest.mark.parametrize("accel_max", [0.0, math.inf])
def test_no_acceleration_reference_without_a_finite_slew(accel_max):
    # A slew of 0 (no speed change at all) or of inf (speed steps) leaves no ramp to
    # lean for: the reference stays 0, with no division by zero in the compiled step.
    limits = CommandLimits(v_max=2.0, w_max=3.0, accel_max=accel_max, braking_accel=0.5,
                           lateral_accel_max=3.0, yaw_accel_max=40.0)  # fmt: skip
    shaper = CommandShaper(limits, 0.002, ramp_time=0.2)
    for _ in range(10):
        shaper.step(1.5, 0.0)
        assert shaper.accel == 0.0


@pytest.mark.parametrize("ramp", [0.0, -1.0, float("nan")])
def test_a_ramp_time_must_be_positive(ramp):
    limits = CommandLimits(v_max=2.0, w_max=3.0, accel_max=1.0, braking_accel=0.5,
                           lateral_accel_max=3.0, yaw_accel_max=40.0)  # fmt: skip
    with pytest.raises(ConfigError, match="ramp_time"):
        CommandShaper(limits, 0.002, ramp_time=ramp)

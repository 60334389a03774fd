"""Disturbances and model mismatch: pushes, a different robot, a slope."""

import math

import numpy as np
import pytest

from twr import config as sc
from twr.model.robot import DEFAULT_SCENE, Robot
from twr.sim import world as faults
from twr.sim.run import simulate

MAX_PUSH_N = 108.59
"""Largest 0.1 s forward push survived on paper-1 (feedforward) at t = 10 s, N (10.9 N s).

Bisected to 0.4 N (BENCHMARKS.md, "Robustness"). The tests below use half
of it and three times it: margins wide enough that a faster, equivalent hot path
(same physics, other rounding) cannot move a run across the edge."""


def _paper1(**tables) -> sc.Scenario:
    doc = sc.to_dict(sc.BUILTIN["paper-1"][1])
    doc["controller"]["kind"] = "feedforward"
    doc.update(tables)
    return sc.from_dict(doc)


def _push(force_n: float, direction_deg: float = 0.0, duration: float = 14.0) -> sc.Scenario:
    push = {"force_n": force_n, "start_s": 10.0, "duration_s": 0.1, "direction_deg": direction_deg}
    return _paper1(push=[push], duration=duration)


def test_simulated_model_applies_the_mismatch():
    nominal = Robot()
    mism = sc.MismatchConfig(chassis_mass_scale=1.2, com_height_scale=0.8, wheel_radius_scale=1.1)
    model = faults.simulated_model(DEFAULT_SCENE, mism, sc.GroundConfig())
    edited = Robot(model)
    b = nominal.chassis_body
    assert model.body_mass[b] == pytest.approx(1.2 * nominal.model.body_mass[b], rel=1e-12)
    assert model.body_ipos[b, 2] == pytest.approx(0.8 * nominal.model.body_ipos[b, 2], rel=1e-12)
    assert edited.wheel_radius == pytest.approx(1.1 * nominal.wheel_radius, rel=1e-12)


def test_slope_tilts_gravity_by_the_slope():
    # Closed form: the downhill pull is g sin(slope) against the climbing direction.
    g = faults.gravity_vector(sc.GroundConfig(slope_deg=5.0, slope_direction_deg=90.0), 9.81)
    assert np.linalg.norm(g) == pytest.approx(9.81, rel=1e-12)
    assert g == pytest.approx([0.0, -9.81 * math.sin(math.radians(5.0)), -9.81 * math.cos(
        math.radians(5.0))], abs=1e-12)  # fmt: skip


def test_a_push_is_righted_before_the_robot_leans_for_a_ramp():
    # 95 N for 0.1 s from behind throws the robot forward at 4.5 m/s and its chassis 40
    # deg back (measured), while the outer law slows its command, which the shaper slews
    # down as a long ramp. With the ramp's lean in full the inner loop aims 13 deg back,
    # the righting torque is gone and the robot falls (measured: at 10.24 s); faded out
    # beyond the largest lean a ramp needs (balance first), it rights itself.
    from twr.sim.run import make_plant

    scenario = _push(95.0)
    assert not simulate(scenario).metrics["fell"]
    plant = make_plant("mujoco", scenario)
    plant.balance.trim_pitch_limit = math.inf
    assert simulate(scenario, plant=plant).metrics["fell"]


def test_push_is_applied_for_its_duration_at_the_chassis():
    # 20 N for 0.1 s is 2 N s on a 4.8 kg robot: 0.42 m/s if nothing else acted. The
    # wheels' friction acts too (the balance loop drives under the leaning body, measured
    # 0.64 m/s at the axle), so only the direction (+x, world frame) and the order of
    # magnitude are certain.
    s = _paper1(push=[{"force_n": 20.0, "start_s": 1.0, "duration_s": 0.1, "frame": "world"}])
    from twr.sim.balancing import BalancingPlant

    plant = BalancingPlant(s)
    plant.reset(np.array([0.0, 0.0, 0.0]), 0.0)
    plant.advance(0.0, 0.0, 999)
    assert not plant.robot.data.xfrc_applied.any()
    plant.advance(0.0, 0.0, 1)  # on from step 1000 (1.0 s of 1 ms steps)
    assert plant.robot.data.xfrc_applied[plant.robot.chassis_body, 0] == 20.0
    plant.advance(0.0, 0.0, 99)
    assert plant.robot.data.xfrc_applied[plant.robot.chassis_body, 0] == 20.0
    plant.advance(0.0, 0.0, 1)
    assert not plant.robot.data.xfrc_applied.any()  # off after exactly 100 steps
    assert 0.1 < plant.robot.chassis_velocity() < 1.0


def test_half_the_max_push_is_survived_three_times_it_falls():
    # The half push knocks the robot 0.25 m off; the full 20 s of paper-1 leaves it 10 s
    # to come back (measured 0.0007 m at the end; at 14 s it is mid-swing, 0.05 m).
    survived = simulate(_push(0.5 * MAX_PUSH_N, duration=20.0)).metrics
    assert not survived["fell"]
    assert survived["final_position_error_m"] <= 0.05  # and it goes back to tracking
    assert simulate(_push(3.0 * MAX_PUSH_N)).metrics["fell"]


@pytest.mark.parametrize(
    "mismatch",
    [
        {"chassis_mass_scale": 0.8},
        {"chassis_mass_scale": 1.2},
        {"com_height_scale": 0.8},
        {"com_height_scale": 1.2},
        {"chassis_mass_scale": 1.2, "com_height_scale": 1.2},
    ],
)
def test_mismatch_still_tracks(mismatch):
    # The required bound (final error <= 0.05 m); measured <= 0.001 m, so the bound is
    # about the mismatch breaking the loop, not about tuning.
    m = simulate(_paper1(mismatch=mismatch)).metrics
    assert not m["fell"] and m["final_position_error_m"] <= 0.05


@pytest.mark.parametrize("direction_deg", [0.0, 45.0, 90.0, 180.0])
def test_slope_is_held_by_the_integral_action(direction_deg):
    # The required bound: a 5 deg slope, final error <= 0.05 m, no fall. Holding a slope
    # needs a steady wheel torque; the proportional LQR alone (integral_weight = 0) gets
    # it only from a steady speed error, which the outer law turns into a lag of about
    # 0.14 m along x (paper-1's last leg runs along -x). The LQI default removes it.
    slope = {"slope_deg": 5.0, "slope_direction_deg": direction_deg}
    m = simulate(_paper1(ground=slope)).metrics
    assert not m["fell"] and m["final_position_error_m"] <= 0.05
    if direction_deg == 0.0:
        plain = simulate(_paper1(ground=slope, balance={"integral_weight": 0.0})).metrics
        assert plain["final_position_error_m"] > 0.05  # why the integral is there


def test_ideal_scenario_simulates_the_nominal_robot_with_true_state():
    from twr.core import jit
    from twr.sim.balancing import BalancingPlant

    plant = BalancingPlant(_paper1())
    assert plant.robot is plant.nominal and plant.estimator is None
    assert plant.engine == jit.ENGINE
    pushed = BalancingPlant(_paper1(push=[{"force_n": 1.0}]))
    assert pushed.engine == plant.engine  # one loop whatever the faults

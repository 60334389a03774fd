"""The world around the simulated robot: its clock, its pushes, its model."""

from __future__ import annotations

import numpy as np
import pytest

from twr import config as sc
from twr.core.errors import ConfigError
from twr.model.robot import Robot
from twr.sim.world import World, fit_to_scenario

_PUSHES = [  # world-frame pushes that overlap, and one in the robot's frame
    {"force_n": 3.0, "start_s": 0.010, "duration_s": 0.005, "frame": "world", "direction_deg": 90},
    {"force_n": 2.0, "start_s": 0.012, "duration_s": 0.010, "frame": "world"},
    {"force_n": 1.0, "start_s": 0.030, "duration_s": 0.0001, "direction_deg": 45.0},
]


def _world(**tables) -> World:
    scenario = sc.from_dict({**sc.to_dict(sc.Scenario()), **tables})
    robot = Robot()
    fit_to_scenario(robot, scenario)
    world = World(scenario, robot, editable=True)
    robot.reset()
    world.reset()
    return world


def test_pushes_are_on_for_their_steps_however_the_physics_is_split():
    # Stepped one step at a time, the chassis force is, at every step k, the sum of the
    # world-frame pushes whose [start, start + duration) holds k (1 ms steps; the last,
    # shorter than a step, lasts one step). Stepped in uneven chunks instead, the robot
    # ends in the same state to the last bit: the pushes switch at their own steps.
    single = _world(push=_PUSHES)
    chassis = single.robot.chassis_body
    for k in range(40):
        force = single.robot.data.xfrc_applied[chassis, :3].copy()
        expected = np.zeros(3)
        if 10 <= k < 15:
            expected += (0.0, 3.0, 0.0)
        if 12 <= k < 22:
            expected += (2.0, 0.0, 0.0)
        if k == 30:
            heading = single.robot.posture()[2]
            angle = np.radians(45.0) + heading
            expected += (np.cos(angle), np.sin(angle), 0.0)
        np.testing.assert_allclose(force, expected, atol=1e-15, err_msg=f"step {k}")
        single.step(1)
    chunked = _world(push=_PUSHES)
    for n in (3, 9, 1, 13, 2, 7, 5):
        chunked.step(n)
    assert single.steps == chunked.steps == 40
    a, b = single.robot.data, chunked.robot.data
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    assert not chunked.robot.data.xfrc_applied.any()  # all pushes over, the force is off


def test_reset_restarts_the_clock_with_no_push_on():
    world = _world(push=_PUSHES[:1])
    world.step(12)
    assert world.steps == 12 and world.robot.data.xfrc_applied.any()
    world.robot.reset()
    world.reset()
    assert world.steps == 0 and not world.robot.data.xfrc_applied.any()


def test_the_world_is_the_nominal_robot_unless_the_scenario_changes_it():
    scenario = sc.Scenario()
    nominal = Robot()
    assert World(scenario, nominal, editable=False).robot is nominal
    heavier = scenario.replace(mismatch={"chassis_mass_scale": 1.5})
    world = World(heavier, nominal, editable=True)
    b = nominal.chassis_body
    assert world.robot is not nominal
    assert world.robot.model.body_mass[b] == pytest.approx(1.5 * nominal.model.body_mass[b])
    with pytest.raises(ConfigError, match="mismatch"):
        World(heavier, nominal, editable=False)  # a robot passed in cannot be rebuilt


def test_the_robot_is_fitted_to_the_scenario():
    robot = Robot()
    scenario = sc.from_dict({"simulation": {"timestep": 0.0005}, "robot": {"torque_limit": 1.5}})
    fit_to_scenario(robot, scenario)
    assert robot.timestep == 0.0005 and robot.torque_limit == pytest.approx(1.5)

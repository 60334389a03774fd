"""Robot models beyond the shipped TWR-A: the model contract, models/mini.xml, [robot] model."""

import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import twr
from twr import config as sc
from twr.control.cascade import unstable_pole
from twr.control.discrete import discretize_zoh
from twr.control.pendulum import wip_model
from twr.core.errors import ConfigError, DesignError, ModelError, TwrError
from twr.model.files import model_path
from twr.model.robot import Robot, load_robot
from twr.model.scene import DEFAULT_SCENE, load_scene, scene_spec
from twr.sim import world as faults
from twr.sim.balancing import BalancingPlant
from twr.sweep import chunk

TWR_XML = model_path("twr.xml").read_text()
MINI = model_path("mini.xml")

# models/mini.xml's parameters (models/README.md), the inputs of the closed forms below.
M, L, IY, IZ = 0.5, 0.08, 0.001171, 0.000608  # chassis kg, COM above axle m, inertias kg m^2
MW, R, I_SPIN, I_DIAM, B = 0.05, 0.035, 3.0625e-5, 1.5913e-5, 0.15


def _robot_file(tmp_path: Path, xml: str, name: str = "robot.xml") -> Path:
    path = tmp_path / name
    path.write_text(xml)
    return path


# -- the model contract: a broken model is one line naming the element ----------------------

_HOME = '<key name="home" qpos="0 0 0.09 1 0 0 0 0 0"/>'
_BROKEN = [
    # MuJoCo's compiler names it first: the motor's joint is missing.
    ("no wheel", ('<joint name="left_wheel" class="wheel"/>', ""), "target 'left_wheel'"),
    (
        "wheel not a hinge",
        ('<joint name="left_wheel" class="wheel"/>', '<joint name="left_wheel" type="slide"/>'),
        "joint 'left_wheel' must be a hinge",
    ),
    (
        "wheel axis",
        ('<joint name="left_wheel" class="wheel"/>', '<joint name="left_wheel" axis="1 0 0"/>'),
        "joint 'left_wheel' must turn about the chassis +y axis",
    ),
    (
        "velocity servo",
        (
            '<motor name="left_motor" class="twr" joint="left_wheel"/>',
            '<velocity name="left_motor" joint="left_wheel" kv="1" ctrlrange="-3 3"/>',
        ),
        "actuator 'left_motor' must be a torque motor",
    ),
    (
        "position servo",
        (
            '<motor name="left_motor" class="twr" joint="left_wheel"/>',
            '<position name="left_motor" joint="left_wheel" kp="5" ctrlrange="-3 3"/>',
        ),
        "actuator 'left_motor' must be a torque motor",
    ),
    (
        "motor on the other wheel",
        ('joint="left_wheel"/>\n', 'joint="right_wheel"/>\n'),
        "actuator 'left_motor' must drive joint 'left_wheel'",
    ),
    (
        "no torque limit",
        ('ctrllimited="true" forcelimited="true" ctrlrange="-3 3"', 'ctrllimited="false"'),
        "must be ctrllimited",
    ),
    (
        "cylinder wheel",
        ('<geom type="sphere" size="0.09"', '<geom type="cylinder" size="0.09 0.01"'),
        "geom 'left_wheel_collision' must be a sphere",
    ),
    ("no gyro", ('<gyro name="imu_gyro" site="imu"/>', ""), "no sensor named 'imu_gyro'"),
    (
        "gyro elsewhere",
        ('<gyro name="imu_gyro" site="imu"/>', '<accelerometer name="imu_gyro" site="imu"/>'),
        "sensor 'imu_gyro' must be a gyro of site 'imu'",
    ),
    ("no keyframe", ('<key name="home"', '<key name="start"'), "no keyframe named 'home'"),
    (
        "keyframe away and leaning",  # at x = 2 m, pitched 30 deg: (cos 15, 0, sin 15, 0)
        (_HOME, '<key name="home" qpos="2 0 0.09 0.96592583 0 0.25881905 0 0 0"/>'),
        "keyframe 'home' must stand upright and at rest at the origin, heading +x; it has "
        "x = 2 m, pitch 30 deg",
    ),
    (
        "keyframe turned",  # heading 90 deg: (cos 45, 0, 0, sin 45)
        (_HOME, '<key name="home" qpos="0 0 0.09 0.70710678 0 0 0.70710678 0 0"/>'),
        "keyframe 'home' must stand upright and at rest at the origin, heading +x; it has "
        "heading 90 deg",
    ),
    (
        "keyframe moving",
        (_HOME, '<key name="home" qpos="0 0 0.09 1 0 0 0 0 0" qvel="0.5 0 0 0 0 0 0 0"/>'),
        "it has qvel[0] = 0.5",
    ),
    (
        "axle off the chassis origin",
        (
            '<body name="left_wheel_body" pos="0 0.15 0">',
            '<body name="left_wheel_body" pos="0.02 0.15 0">',
        ),
        "body 'left_wheel_body' must sit on the chassis y axis",
    ),
    (
        "own floor",
        ("<worldbody>", '<worldbody>\n<geom name="ground" type="plane" size="0 0 1"/>'),
        "has its own floor (plane geom 'ground')",
    ),
]


@pytest.mark.parametrize(("what", "edit", "message"), _BROKEN, ids=[b[0] for b in _BROKEN])
def test_a_model_that_breaks_the_contract_names_the_element(tmp_path, what, edit, message):
    old, new = edit
    assert old in TWR_XML, "the edit must apply to models/twr.xml"
    path = _robot_file(tmp_path, TWR_XML.replace(old, new, 1))
    with pytest.raises(ModelError) as info:
        load_robot(path)
    text = str(info.value)
    assert message in text and "\n" not in text
    assert text.startswith(str(path))


def test_a_keyframe_at_another_height_with_turned_wheels_stands(tmp_path):
    # The height is free (a wheel radius edited by [mismatch] moves the floor under the
    # keyframe), and so are the wheel angles.
    home = '<key name="home" qpos="0 0 0.0899 1 0 0 0 0.3 -1.2"/>'
    robot = load_robot(_robot_file(tmp_path, TWR_XML.replace(_HOME, home)))
    robot.reset_to_keyframe()
    assert robot.posture() == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


class _TorquesActOnNothing(Robot):
    """A robot whose linearization says the torques move no state: not stabilizable."""

    def linearize(self, dt, speed=0.0):
        a, b = super().linearize(dt, speed)
        return a, 0.0 * b


def test_an_uncontrollable_linearization_is_one_line_before_any_run():
    with pytest.raises(DesignError) as info:
        BalancingPlant(sc.resolve("paper-1"), robot=_TorquesActOnNothing())
    assert isinstance(info.value, TwrError) and "\n" not in str(info.value)
    assert "stabiliz" in str(info.value)


def test_the_command_line_says_one_line_and_exits_2(tmp_path):
    robot = _robot_file(tmp_path, TWR_XML.replace('<gyro name="imu_gyro" site="imu"/>', ""))
    toml = tmp_path / "run.toml"
    toml.write_text(f'duration = 1.0\n[robot]\nmodel = "{robot.name}"\n')
    out = tmp_path / "metrics.json"
    done = subprocess.run(
        [sys.executable, "-m", "twr", "run", str(toml), "--metrics", str(out)],
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "imu_gyro" in lines[0], done.stderr
    assert not out.exists()


# -- [robot] model in a scenario -------------------------------------------------------------


def test_a_relative_model_path_is_relative_to_the_scenario_file(tmp_path, monkeypatch):
    folder = tmp_path / "robots"
    folder.mkdir()
    _robot_file(folder, MINI.read_text(), "mine.xml")
    (folder / "run.toml").write_text('[robot]\nmodel = "mine.xml"\n')
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    s = sc.load(folder / "run.toml")
    assert s.robot.model == str((folder / "mine.xml").resolve())
    assert sc.from_dict(sc.to_dict(s)).robot.model == s.robot.model  # kept absolute


def test_with_model_takes_paths_and_shipped_names_and_refuses_others(tmp_path):
    base = sc.resolve("paper-1")
    assert sc.with_model(base, "mini").robot.model == str(MINI)
    assert sc.with_model(base, MINI).robot.model == str(MINI)
    with pytest.raises(ConfigError, match=r"^robot\.model: no model file"):
        sc.with_model(base, tmp_path / "absent.xml")
    toml = tmp_path / "run.toml"
    toml.write_text('[robot]\nmodel = "absent.xml"\n')
    with pytest.raises(ConfigError, match=r"^robot\.model: no model file"):
        sc.load(toml)


def test_twr_xml_on_the_stage_is_the_shipped_scene():
    # The stage is the floor, light and sky of scene.xml: the physics is bitwise the same.
    robots = [Robot(load_scene(model_path("twr.xml"))), Robot(DEFAULT_SCENE)]
    for robot in robots:
        robot.reset(speed=1.0, pitch=0.05)
        robot.set_torques(0.4, -0.3)
        robot.step(800)
    assert np.array_equal(robots[0].data.qpos, robots[1].data.qpos)
    assert robots[0].model.vis.global_.offwidth == robots[1].model.vis.global_.offwidth


# -- models/mini.xml -------------------------------------------------------------------------


def test_mini_geometry_and_limits_are_read_from_its_model():
    robot = load_robot(MINI)
    assert robot.wheel_radius == R and robot.track_width == B
    assert robot.torque_limit == pytest.approx(0.2)
    mass = mujoco.mj_getTotalmass(robot.model)
    assert mass == pytest.approx(M + 2 * MW)
    # Closed form of the centre of mass, upright at rest: chassis at r + l, wheels at r,
    # both lowered by the soft contact's sink.
    com = (M * (R + L) + 2 * MW * R) / (M + 2 * MW) - robot.ground_sink
    assert robot.com_height() == pytest.approx(com, abs=1e-9)


def test_mini_falls_as_the_wheeled_pendulum_of_its_parameters():
    # MuJoCo's linearization against the analytic wheeled inverted pendulum built from
    # the README's parameters: the unstable pole agrees to 1 %, the share of the contact's
    # compliance and the rolling radius (sink) that the rigid model leaves out.
    dt = 0.002
    robot = load_robot(MINI)
    a, _ = robot.linearize(dt)
    ac, bc = wip_model(
        body_mass=M, body_com_height=L, body_pitch_inertia=IY, body_yaw_inertia=IZ,
        wheel_mass=MW, wheel_radius=R, wheel_spin_inertia=I_SPIN, wheel_yaw_inertia=I_DIAM,
        track_width=B, gravity=robot.gravity,
    )  # fmt: skip
    ad, _ = discretize_zoh(ac, bc, dt)
    assert unstable_pole(a, dt) == pytest.approx(unstable_pole(ad, dt), rel=0.01)


def test_mini_tracks_paper_1_with_no_tuning_of_its_own():
    # Paper-1 with feedforward: the shipped TWR-A stays within a millimetre; the mini robot,
    # with the same design rules on its own linearization, within the 3 cm asked of it.
    s = sc.with_model(sc.resolve("paper-1").with_controller(kind="feedforward"), "mini")
    m = twr.simulate(s).metrics
    assert not m["fell"] and not m["tracking_lost"]
    assert m["max_position_error_m"] <= 0.03
    assert m["max_wheel_torque_nm"] <= 0.2 + 1e-12


def test_faults_work_on_a_user_model():
    base = sc.with_model(sc.resolve("paper-1").with_controller(kind="feedforward"), "mini")
    heavier = sc.MismatchConfig(chassis_mass_scale=1.3)
    model = faults.simulated_model(scene_spec(base.robot.model), heavier, sc.GroundConfig())
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    assert model.body_mass[body] == pytest.approx(1.3 * M)
    for changes in ({"mismatch": heavier}, {"ground": sc.GroundConfig(slope_deg=5.0)}):
        result = twr.simulate(base.replace(**changes))
        assert not result.fell, changes
        assert result.metrics["max_position_error_m"] < 0.1, changes


def test_a_sweep_row_runs_a_scenario_with_a_model():
    s = sc.with_model(sc.resolve("paper-1").replace(duration=2.0), "mini")
    row = chunk.run_row(sc.to_dict(s), "mujoco")
    assert row["error"] == "" and row["max_position_error_m"] is not None
    assert math.isfinite(row["max_position_error_m"])


def test_twr_balance_takes_a_model(capsys):
    from twr.cli import main

    assert main(["balance", "--model", "mini", "--duration", "1.5"]) == 0
    table = capsys.readouterr().out
    # The mini robot's torques stay within its own 0.2 N m (the table's torque column).
    torques = [float(line.split()[-2]) for line in table.splitlines()[2:]]
    assert torques and max(torques) <= 0.2 + 1e-9
    assert main(["balance", "--model", "absent.xml"]) == 2
    assert capsys.readouterr().err.strip().count("\n") == 0

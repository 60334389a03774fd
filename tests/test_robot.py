"""Tests of the MuJoCo wrapper: loading by name, conventions, warnings, linearization.

The closed-loop behaviours run on the balancing plant (:class:`twr.sim.balancing.
BalancingPlant`), the project's one inner-loop runner: its ``advance`` steps the physics
and the LQR, the tests read the robot between calls.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from twr import config as sc
from twr.control.lqi import design_balance
from twr.core.errors import ModelError
from twr.core.kinematics import wrap_angle
from twr.model.files import model_path
from twr.model.robot import Robot, load_robot
from twr.model.scene import DEFAULT_SCENE
from twr.model.state import BALANCE_STATE
from twr.sim.balancing import BalancingPlant

RATE_HZ = 500.0
DT = 1.0 / RATE_HZ


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


@pytest.fixture(scope="module")
def plant() -> BalancingPlant:
    return BalancingPlant(sc.resolve("paper-1"))


def sampled(plant: BalancingPlant, seconds: float, v: float = 0.0, w: float = 0.0) -> np.ndarray:
    """Advances the plant with (v m/s, w rad/s) held; returns per inner period the rows
    (v_a, w_a, pitch, torque_left, torque_right, x, y, heading) after it."""
    n = plant.steps_per_inner
    rows = []
    for _ in range(round(seconds / (n * plant.timestep))):
        plant.advance(v, w, n)
        rows.append((*plant.readings(), *plant.posture()))
    assert not plant.fell, plant.fall_reason
    return np.array(rows)


def test_reads_parameters_by_name(robot):
    """The derived quantities are the values written in models/twr.xml and its README
    (exact: they are read by name, not computed)."""
    m = robot.model
    assert robot.timestep == pytest.approx(0.001)
    assert robot.wheel_radius == pytest.approx(0.09)
    assert robot.track_width == pytest.approx(0.30)
    assert robot.torque_limit == pytest.approx(3.0)
    assert 0.0 < robot.ground_sink < 0.002  # a soft contact sinks, but by < 2 mm
    assert (
        m.key("home") is not None
        and m.camera("track").mode == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    )


def test_missing_file_raises_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        Robot(tmp_path / "nope.xml")


def test_bad_xml_raises_model_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="cannot load"):
        Robot(bad)


def test_missing_named_element_raises_model_error():
    xml = (DEFAULT_SCENE.parent / "twr.xml").read_text().replace('"right_motor"', '"motor_r"')
    with pytest.raises(ModelError, match="no actuator named 'right_motor'"):
        Robot.from_xml_string(xml)


def test_reset_sets_posture_speed_and_pitch(robot):
    """reset() places what it is told; heading is wrapped to (-pi, pi]."""
    robot.reset(x=1.0, y=-2.0, heading=4.0, speed=0.7, pitch=0.1)
    np.testing.assert_allclose(robot.posture(), [1.0, -2.0, 4.0 - 2 * math.pi], atol=1e-12)
    s = robot.balance_state()
    assert s[BALANCE_STATE.index("pitch")] == pytest.approx(0.1, abs=1e-12)
    assert s[BALANCE_STATE.index("forward_velocity")] == pytest.approx(0.7, abs=1e-12)
    # wheels spin consistently: rolling speed equals chassis speed
    np.testing.assert_allclose(robot.wheel_state(), [0.7, 0.0], atol=1e-12)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)


def test_rolling_start_does_not_slip(robot):
    """Coasting with zero torque from reset(speed) keeps the speed (no slip transient).

    Tolerance 1e-4 m/s: upright and torque-free the robot is at an (unstable)
    equilibrium and measured to keep 1 m/s to 1e-10; spinning the wheels at speed / r
    with the sphere radius instead of the rolling radius loses 6e-4 m/s in 0.1 s.
    """
    robot.reset(speed=1.0)
    robot.set_torques(0.0, 0.0)
    robot.step(100)
    assert robot.chassis_velocity() == pytest.approx(1.0, abs=1e-4)
    assert not robot.has_warning()


def test_positive_torque_rolls_forward_and_tips_back(robot):
    """Sign convention of the actuators: +torque drives the wheels forward, the body back."""
    robot.reset()
    robot.set_torques(0.5, 0.5)
    robot.step(50)
    assert robot.chassis_velocity() > 0.0
    assert robot.pitch() < 0.0


def test_five_seconds_under_pushes_and_sensor_noise_raise_no_warning():
    """menagerie-style: 5 s balanced under four 15 N pushes, on a Kalman estimate from
    seeded MEMS-class sensor noise, with no MuJoCo warning at all."""
    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["sensors"] = {"gyro_noise": 0.005, "accel_noise": 0.05, "encoder_counts": 1024}
    doc["estimator"] = {"kind": "kalman"}
    doc["push"] = [
        {"start_s": t, "force_n": 15.0, "duration_s": 0.1, "direction_deg": d}
        for t, d in ((0.5, 0.0), (1.5, 90.0), (2.5, 200.0), (3.5, -60.0))
    ]
    noisy = BalancingPlant(sc.from_dict(doc))
    noisy.reset(np.zeros(3), 0.0)
    sampled(noisy, 5.0)
    assert not noisy.robot.has_warning(), noisy.robot.warnings()
    assert abs(noisy.robot.pitch()) < math.radians(5.0)  # still balancing


def test_five_seconds_driving_raise_no_warning(plant):
    plant.reset(np.zeros(3), 0.0)
    plant.advance(1.0, 0.787, round(5.0 / plant.timestep))
    assert not plant.fell, plant.fall_reason
    assert not plant.robot.has_warning(), plant.robot.warnings()


def test_forward_lean_drives_forward(plant):
    """A forward lean (positive pitch) makes the controller drive the wheels forward."""
    plant.reset(np.zeros(3), 0.0)
    plant.robot.reset(pitch=math.radians(5.0))
    rows = sampled(plant, 0.1)
    assert np.all(rows[0, 3:5] > 0.0)  # the first update's torques
    assert rows[-1, 0] > 0.0


def test_forward_velocity_is_along_heading(plant):
    """At heading 90 deg a forward command moves the robot along +y."""
    plant.reset(np.array([0.0, 0.0, math.pi / 2]), 0.0)
    rows = sampled(plant, 2.0, v=1.0)
    assert rows[-1, 6] > 1.0
    assert abs(rows[-1, 5]) < 0.01


def test_positive_yaw_rate_turns_left(plant):
    """Positive yaw-rate command: heading increases (CCW seen from above)."""
    plant.reset(np.zeros(3), 0.0)
    rows = sampled(plant, 0.5, w=0.8)
    assert rows[-1, 7] > 0.3


def test_velocity_step_starts_backwards(plant):
    """Non-minimum phase: to accelerate forward the wheels first roll backwards."""
    plant.reset(np.zeros(3), 0.0)
    v = sampled(plant, 0.3, v=1.0)[:, 0]
    assert v.min() < -0.05 and v[-1] > 0.0


def test_linearize_rejects_bad_dt(robot):
    with pytest.raises(ValueError, match="whole number of physics steps"):
        robot.linearize(0.0015)


def _inertia(model: mujoco.MjModel, body: int) -> np.ndarray:
    """Returns the inertia tensor of ``body`` about its centre of mass in its own frame."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, model.body_iquat[body])
    rot = rot.reshape(3, 3)
    return rot @ np.diag(model.body_inertia[body]) @ rot.T


def _pendulum_pole(robot: Robot) -> float:
    """Returns the unstable pole, rad/s, of the planar wheeled inverted pendulum of the
    robot's compiled MJCF: its masses, inertias, centre of mass and wheel radius.

    Upright and linearized, the pendulum (:func:`twr.control.balance.wip_model`) is

    .. math::

        \\begin{bmatrix} M_e & M h \\\\ M h & I_b + M h^2 \\end{bmatrix}
        \\begin{bmatrix} \\ddot x \\\\ \\ddot\\theta \\end{bmatrix}
        = \\begin{bmatrix} 0 \\\\ M g h \\theta \\end{bmatrix},
        \\qquad M_e = M + 2 m_w + 2 I_w / r^2,

    whose poles are :math:`\\pm\\sqrt{M g h M_e / (M_e (I_b + M h^2) - M^2 h^2)}`.
    """
    m, e = robot.model, robot.elements
    mass, h = m.body_mass[e.chassis], m.body_ipos[e.chassis][2]  # COM above the axle
    assert m.body_ipos[e.chassis][0] == 0.0  # the pendulum stands straight above the axle
    pitch_inertia = _inertia(m, e.chassis)[1, 1]
    wheel = e.wheel_bodies[0]
    m_w, spin = m.body_mass[wheel], _inertia(m, wheel)[1, 1]
    r, g = robot.wheel_radius, robot.gravity
    m_e = mass + 2 * m_w + 2 * spin / r**2
    return math.sqrt(mass * g * h * m_e / (m_e * (pitch_inertia + mass * h * h) - (mass * h) ** 2))


@pytest.mark.parametrize("name", ["twr", "mini"])
def test_the_pitch_poles_are_the_wheeled_pendulums(name):
    """MuJoCo's linearization against the closed form of the wheeled pendulum.

    The full tangent model's unstable pole within 1e-4: MuJoCo's rigid bodies on a stiff
    soft contact are the rigid rolling pendulum up to the contact's compliance and the
    finite differences (step 1e-6), a few parts per million; a chassis mass or pitch
    inertia off by a part in a thousand moves the closed form by 3e-4 to 5e-4. The
    reduced model's pitch pair within 0.5 %: its lift sets the tyre slip to zero, which a
    5 ms soft contact does not quite give (a stiffer contact shrinks the gap), a shift of
    about a tenth of a percent; a wrong row of the reduction maps moves the pair far more.
    """
    robot = load_robot(model_path(f"{name}.xml"))
    pole = _pendulum_pole(robot)
    an, _, _, _ = robot.tangent_model(DT)
    full = np.log(np.linalg.eigvals(an).astype(complex)) / DT
    assert np.max(full.real) == pytest.approx(pole, rel=1e-4)
    a, b = robot.linearize(DT)
    reduced = np.sort(np.log(np.linalg.eigvals(a).astype(complex)).real / DT)
    assert reduced[-1] == pytest.approx(pole, rel=0.005)
    assert reduced[0] == pytest.approx(-pole, rel=0.005)
    assert a.shape == (4, 4) and b.shape == (4, 2)


def test_the_reduced_model_removes_the_cyclic_coordinates(robot):
    """The full tangent model has 7 modes at 1: the 5 cyclic coordinates (x, y, heading,
    2 wheel angles) and the forward velocity and yaw rate a torque-free robot keeps. The
    reduced model must keep only the last two.

    Tolerance 1e-6: those eigenvalues are exactly 1 up to finite-difference noise.
    """
    an, _, _, _ = robot.tangent_model(DT)
    assert np.sum(np.abs(np.linalg.eigvals(an) - 1.0) < 1e-6) == 7
    a, _ = robot.linearize(DT)
    assert np.sum(np.abs(np.linalg.eigvals(a) - 1.0) < 1e-6) == 2


def _slow_pole_mismatch(an, bn, p, lift) -> float:
    """Returns the largest relative distance of the slow (< 20 rad/s) closed-loop poles of
    the LQR designed on the reduction (P An L, P Bn) from the full model's under K P."""
    # the torque limit only clips; the poles are the linear loop's
    design = design_balance(p @ an @ lift, p @ bn, DT, torque_limit=1.0)
    closed = np.linalg.eigvals(an - bn @ design.K @ p)
    not_cyclic = closed[np.abs(closed - 1.0) > 1e-6]
    assert not_cyclic.size == closed.size - 5
    assert np.max(np.abs(not_cyclic)) < 1.0  # stable
    s_full = np.log(closed.astype(complex)) / DT
    s_red = np.log(design.poles.astype(complex)) / DT
    return max(np.min(np.abs(s_full - s)) / abs(s) for s in s_red[np.abs(s_red) < 20.0])


def test_the_reduced_state_of_chassis_velocities_keeps_the_full_closed_loop(robot):
    """The reduced gain applied to the full 16-state tangent model, K P, must give a stable
    loop (the 5 cyclic modes stay at 1) whose slow poles are the reduced model's, and
    closer than with the wheels' rolling speeds for the velocities (BALANCE_STATE's reason).

    Tolerance 2 %: the reduction drops tyre slip (a time constant of a few ms) and roll,
    which can shift the slow poles only by their coupling at 2 ms holds. Fast poles
    (> 20 rad/s) mix with those dropped modes and are only checked to be stable.
    """
    an, bn, p, lift = robot.tangent_model(DT)
    chassis = _slow_pole_mismatch(an, bn, p, lift)
    assert chassis < 0.02
    # The same reduction with the wheels' rolling speeds (Robot.wheel_state) as velocities.
    nv, e, r = robot.model.nv, robot.elements, robot.rolling_radius
    pitch_rate, (left, right) = nv + e.root_dofadr + 4, nv + e.wheel_dofadr
    wheels = p.copy()
    wheels[2:] = 0.0
    wheels[2, [pitch_rate, left, right]] = (r, r / 2, r / 2)
    wheels[3, [left, right]] = (-r / robot.track_width, r / robot.track_width)
    np.testing.assert_allclose(wheels @ lift, np.eye(4), atol=1e-12)  # the same lift holds
    assert _slow_pole_mismatch(an, bn, wheels, lift) > chassis


def test_mujoco_timers_off_change_no_physics_and_stop_the_clock():
    # The timers only read a clock around each stage: a driven, turning robot must take
    # the same steps to the last bit with them off, and data.timer must stop filling.
    from twr.model.timers import mujoco_timers

    def drive() -> tuple[np.ndarray, float]:
        robot = Robot()
        robot.reset(x=0.0, y=0.0, heading=0.3, speed=0.5)
        m, d = robot.model, robot.data
        for k in range(400):
            d.ctrl[:] = (0.05 * math.sin(0.01 * k), 0.04)
            mujoco.mj_step(m, d)
        return d.qpos.copy(), float(d.timer[mujoco.mjtTimer.mjTIMER_STEP].duration)

    try:
        mujoco_timers(True)
        timed, clocked = drive()
        mujoco_timers(False)
        untimed, unclocked = drive()
    finally:
        mujoco_timers(True)
    assert clocked > 0.0 and unclocked == 0.0
    assert np.array_equal(timed, untimed)


def test_the_model_without_constraint_islands_moves_as_with_them():
    # models/twr.xml disables MuJoCo's constraint islands, as pure overhead for one robot.
    # That holds only if the physics is the same: a driving, turning closed loop, and a
    # pushed robot that then falls over with its motors off and lies on the floor (the
    # chassis in contact too), must end in the same state to the last bit with islands
    # on as with them off.
    from twr.sim.run import simulate

    island = int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    assert Robot().model.opt.disableflags & island  # as shipped
    turning = sc.resolve("figure8").replace(duration=4.0)
    doc = sc.to_dict(sc.resolve("paper-1").replace(duration=4.0))
    doc["push"] = [{"start_s": 1.0, "force_n": 20.0, "duration_s": 0.2, "direction_deg": 0.0}]
    pushed = sc.from_dict(doc)
    for scenario in (turning, pushed):
        ends = []
        for islands in (False, True):
            plant = BalancingPlant(scenario)
            m, d = plant.robot.model, plant.robot.data
            if islands:
                m.opt.disableflags &= ~island
            fell = simulate(scenario, plant=plant).metrics["fell"]
            d.ctrl[:] = 0.0  # then 1 s more, motors off: it falls over
            mujoco.mj_step(m, d, nstep=1000)
            ends.append((d.qpos.copy(), d.qvel.copy(), fell, d.ncon))
        (q0, v0, fell0, ncon0), (q1, v1, fell1, ncon1) = ends
        assert np.array_equal(q0, q1) and np.array_equal(v0, v1), scenario.name
        assert (fell0, ncon0) == (fell1, ncon1)
    assert ncon0 >= 3  # the robot lies on its chassis as well as its wheels


@pytest.mark.parametrize("setting,clocked", [("0", False), ("1", True)])
def test_the_environment_turns_the_timers_off_at_the_first_robot(setting, clocked):
    # twr's command line sets TWR_MUJOCO_TIMERS=0 for itself and its children; a fresh
    # process with it reads no clock once a Robot exists, and with 1 it keeps the clock.
    import os
    import subprocess
    import sys

    code = (
        "import mujoco; from twr.model.robot import Robot; r = Robot(); "
        "mujoco.mj_step(r.model, r.data, nstep=5); "
        "print(r.data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0)"
    )
    env = {**os.environ, "TWR_MUJOCO_TIMERS": setting}
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == str(clocked)


def test_calling_the_cli_from_python_leaves_the_environment_alone(monkeypatch, capsys):
    # Only twr's programs set TWR_MUJOCO_TIMERS (for themselves and their children).
    import os

    import twr.cli as cli

    monkeypatch.delenv("TWR_MUJOCO_TIMERS", raising=False)
    assert cli.main(["scenarios"]) == 0
    assert "TWR_MUJOCO_TIMERS" not in os.environ

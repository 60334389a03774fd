"""Tests of the MuJoCo wrapper: loading by name, conventions, warnings, linearization."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from twr.control.balance import balance_controller_for
from twr.core.errors import ModelError
from twr.core.kinematics import wrap_angle
from twr.model.robot import BALANCE_STATE, DEFAULT_SCENE, Robot

RATE_HZ = 500.0
DT = 1.0 / RATE_HZ


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


@pytest.fixture(scope="module")
def controller(robot):
    return balance_controller_for(robot, RATE_HZ)


def run(robot, controller, seconds, v=0.0, w=0.0, noise=None, rng=None):
    """Closed loop with held torques; returns per-update (t, state, posture, torque)."""
    n_sub = robot.steps_per(controller.dt)
    rows = []
    for _ in range(int(round(seconds / controller.dt))):
        s = robot.balance_state()
        tau = controller.step(s, v, w)
        if noise is not None:
            tau = tau + noise * rng.standard_normal(2)
        robot.apply(tau)
        robot.step(n_sub)
        rows.append((robot.time, s, robot.posture(), tau))
    t = np.array([r[0] for r in rows])
    return (
        t,
        np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows]),
        np.array([r[3] for r in rows]),
    )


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


def test_five_seconds_under_noise_raise_no_warning(robot, controller):
    """menagerie-style: 5 s balanced, with seeded torque noise, no MuJoCo warning at all."""
    rng = np.random.default_rng(20240601)
    robot.reset()
    run(robot, controller, 5.0, noise=0.3, rng=rng)
    assert not robot.has_warning(), robot.warnings()
    assert abs(robot.pitch()) < math.radians(5.0)  # still balancing


def test_five_seconds_driving_raise_no_warning(robot, controller):
    robot.reset()
    run(robot, controller, 5.0, v=1.0, w=0.787)
    assert not robot.has_warning(), robot.warnings()


def test_forward_lean_drives_forward(robot, controller):
    """A forward lean (positive pitch) makes the controller drive the wheels forward."""
    robot.reset(pitch=math.radians(5.0))
    _, s, _, tau = run(robot, controller, 0.1)
    assert np.all(tau[0] > 0.0)
    assert s[-1, BALANCE_STATE.index("forward_velocity")] > 0.0


def test_forward_velocity_is_along_heading(robot, controller):
    """At heading 90 deg a forward command moves the robot along +y."""
    robot.reset(heading=math.pi / 2)
    _, _, posture, _ = run(robot, controller, 2.0, v=1.0)
    assert posture[-1, 1] > 1.0
    assert abs(posture[-1, 0]) < 0.01


def test_positive_yaw_rate_turns_left(robot, controller):
    """Positive yaw-rate command: heading increases (CCW seen from above)."""
    robot.reset()
    _, _, posture, _ = run(robot, controller, 0.5, w=0.8)
    assert posture[-1, 2] > 0.3


def test_velocity_step_starts_backwards(robot, controller):
    """Non-minimum phase: to accelerate forward the wheels first roll backwards."""
    robot.reset()
    _, s, _, _ = run(robot, controller, 0.3, v=1.0)
    v = s[:, BALANCE_STATE.index("forward_velocity")]
    assert v.min() < -0.05 and v[-1] > 0.0


def test_linearize_rejects_bad_dt(robot):
    with pytest.raises(ValueError, match="multiple"):
        robot.linearize(0.0015)


def test_reduced_model_removes_cyclic_coordinates(robot):
    """The full tangent model has 5 unit-circle modes (x, y, heading, 2 wheel angles)
    that the reduced model must not carry; the reduced one keeps the pitch pair.

    Tolerances: the cyclic eigenvalues are exactly 1 up to finite-difference noise
    (1e-6); the pitch poles are the pendulum's +-9.09 rad/s (1 % covers the 1 ms
    Euler-type integration).
    """
    an, _, _, _ = robot.tangent_model(DT)
    full = np.linalg.eigvals(an)
    assert np.sum(np.abs(full - 1.0) < 1e-6) >= 5
    a, b = robot.linearize(DT)
    poles = np.sort(np.log(np.linalg.eigvals(a).real) / DT)
    assert poles[-1] == pytest.approx(9.09, rel=0.01)
    assert poles[0] == pytest.approx(-9.09, rel=0.01)
    assert a.shape == (4, 4) and b.shape == (4, 2)


def test_reduced_model_keeps_full_closed_loop_poles(robot, controller):
    """The reduced gain applied to the full 16-state tangent model, K P, must give a stable
    loop (the 5 cyclic modes stay at 1) whose slow poles are the reduced model's.

    Tolerance 2 %: the slow poles (-2.4 and -9.4 rad/s) are measured to agree to
    0.7 %; the reduction drops tyre slip (time constant ~10 ms) and roll modes, which
    can shift them only by their coupling at 2 ms holds. Fast poles (> 20 rad/s)
    mix with those dropped modes and are only checked to be stable.
    """
    an, bn, p, _ = robot.tangent_model(DT)
    closed = np.linalg.eigvals(an - bn @ controller.K @ p)
    not_cyclic = closed[np.abs(closed - 1.0) > 1e-6]
    assert not_cyclic.size == closed.size - 5
    assert np.max(np.abs(not_cyclic)) < 1.0
    s_full = np.log(closed.astype(complex)) / DT
    s_red = np.log(controller.closed_loop_poles().astype(complex)) / DT
    for pole in s_red[np.abs(s_red) < 20.0]:
        assert np.min(np.abs(s_full - pole)) / abs(pole) < 0.02, (pole, np.sort_complex(s_full))


def test_mujoco_timers_off_change_no_physics_and_stop_the_clock():
    # The timers only read a clock around each stage: a driven, turning robot must take
    # the same steps to the last bit with them off, and data.timer must stop filling.
    from twr.model.robot import mujoco_timers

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
    from twr import config as sc
    from twr.sim.balancing import BalancingPlant
    from twr.sim.loop import simulate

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


def test_an_unreachable_mujoco_library_leaves_the_timers_on(monkeypatch):
    # Where the bindings' libmujoco cannot be found (another platform's file name), the
    # setting must not stop the robot from being built: the timers simply stay on.
    from twr.model import robot

    def missing() -> str:
        raise OSError("no libmujoco.so")

    monkeypatch.setattr(robot, "mujoco_library_path", missing)
    monkeypatch.setattr(robot, "_timer_setting_read", False)
    monkeypatch.setenv("TWR_MUJOCO_TIMERS", "0")
    Robot()  # must not raise


def test_calling_the_cli_from_python_leaves_the_environment_alone(monkeypatch, capsys):
    # Only twr's programs set TWR_MUJOCO_TIMERS (for themselves and their children).
    import os

    import twr.cli as cli

    monkeypatch.delenv("TWR_MUJOCO_TIMERS", raising=False)
    assert cli.main(["scenarios"]) == 0
    assert "TWR_MUJOCO_TIMERS" not in os.environ

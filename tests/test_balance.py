"""Tests of the inner LQR loop on the MuJoCo robot and of its design from the model."""

from __future__ import annotations

import argparse
import dataclasses
import math

import mujoco
import numpy as np
import pytest

from twr.cli import balance as balance_cli
from twr.config import Scenario
from twr.control import pendulum
from twr.control.balance import BalanceController, allocate_torques, balance_controller_for
from twr.control.cascade import response_delays
from twr.control.discrete import discretize_zoh, dlqr
from twr.control.lqi import BalanceDesign, balance_design_for, design_balance
from twr.control.pendulum import acceleration_trim, wip_model
from twr.control.shaping import PassThrough
from twr.core.errors import ConfigError, DesignError
from twr.experiments import steps
from twr.model.robot import BALANCE_STATE, DEFAULT_SCENE, Robot
from twr.sim.balancing import BalancingPlant

RATE_HZ = 500.0
DT = 1.0 / RATE_HZ
PITCH = BALANCE_STATE.index("pitch")
FORWARD = BALANCE_STATE.index("forward_velocity")
YAW = BALANCE_STATE.index("yaw_rate")
V, W, TILT = 0, 1, 2  # columns of the plant's readings (twr.sim.plant.READINGS)
TORQUES = slice(3, 5)


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


@pytest.fixture(scope="module")
def controller(robot) -> BalanceController:
    return balance_controller_for(robot, RATE_HZ)


@pytest.fixture(scope="module")
def plant() -> BalancingPlant:
    """The inner loop of every scenario (the default LQI), commanded straight through."""
    return BalancingPlant(Scenario(), shaper=PassThrough())


# -- closed-loop behaviour on the MuJoCo model ------------------------------------------


@pytest.mark.parametrize("tilt_deg", [10.0, -10.0])
def test_recovers_from_tilt(plant, tilt_deg):
    """From +-10 deg, |pitch| < 0.5 deg from 3 s on (checked until 5 s)."""
    t, rows = steps.step_run(plant, duration=5.0, pitch=math.radians(tilt_deg))
    late = t >= 3.0
    assert np.max(np.abs(np.degrees(rows[late, TILT]))) < 0.5
    assert not plant.fell and not plant.robot.has_warning()


def test_forward_velocity_step(plant):
    """Step 0 -> 1 m/s: within 5 % from 2 s on (checked until 4 s)."""
    t, rows = steps.step_run(plant, duration=4.0, v=1.0)
    late = t >= 2.0
    assert np.max(np.abs(rows[late, V] - 1.0)) < 0.05


def test_yaw_rate_step_measured_from_physics(plant):
    """Step 0 -> 0.8 rad/s: the heading rate of the chassis, and the heading actually
    turned (finite difference of the posture), are within 5 % from 1 s on."""
    plant.reset(np.zeros(3), 0.0)
    per_inner = plant.steps_per_inner
    headings, times = [], []
    for k in range(1, int(2.0 / DT) + 1):
        plant.advance(0.0, 0.8, per_inner)
        headings.append(plant.posture()[2])
        times.append(k * per_inner * plant.timestep)
    t = np.array(times)
    rate = np.gradient(np.unwrap(headings), t)
    late = t >= 1.0
    assert np.max(np.abs(rate[late] - 0.8)) < 0.04
    assert plant.robot.heading_rate() == pytest.approx(0.8, rel=0.05)


def test_standing_still_drifts_less_than_a_centimetre(plant):
    """10 s standing from the ``home`` keyframe (axle at r, so the robot first sinks
    0.5 mm into the soft floor): the axle moves < 1 cm and the heading < 0.1 deg.

    There is no position feedback, so this catches creep from the soft contacts or
    an inconsistent rest state (a settling bounce that tips the body).
    """
    plant.reset(np.zeros(3), 0.0)
    plant.robot.reset_to_keyframe("home")
    plant.advance(0.0, 0.0, round(10.0 / plant.timestep))
    x, y, heading = plant.posture()
    assert math.hypot(x, y) < 0.01
    assert abs(math.degrees(heading)) < 0.1
    assert not plant.fell and not plant.robot.has_warning()


def test_torques_respect_actuator_limits(plant):
    """The law's limit is the actuators' ctrlrange, and no command exceeds it, even when
    the law saturates (a 20 deg tilt and a 2 m/s step do)."""
    m, limit = plant.robot.model, plant.balance.design.torque_limit
    for name in ("left_motor", "right_motor"):
        np.testing.assert_allclose(m.actuator(name).ctrlrange, [-limit, limit])
        np.testing.assert_allclose(m.actuator(name).forcerange, m.actuator(name).ctrlrange)
    saturated = False
    for kw in ({"pitch": math.radians(20.0)}, {"v": 2.0}):
        _, rows = steps.step_run(plant, duration=1.0, **kw)
        tau = rows[:, TORQUES]
        assert np.max(np.abs(tau)) <= limit
        saturated |= np.max(np.abs(tau)) == limit
        assert np.max(np.abs(plant.robot.torques())) <= limit
    assert saturated  # the check above was exercised at the limit


# -- design ---------------------------------------------------------------------------


def _model_with_chassis_mass_scale(scale: float) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(DEFAULT_SCENE))
    body = spec.body("chassis")
    body.mass = body.mass * scale
    body.inertia = np.asarray(body.inertia) * scale
    return spec.compile()


def test_gains_follow_the_model(controller):
    """A heavier chassis (mass and inertia x2, same COM height) raises the gravity
    torque M g l per radian of lean, so the pitch gain must grow in magnitude; the
    gain is recomputed from the edited model, not stored."""
    heavy = balance_design_for(Robot(_model_with_chassis_mass_scale(2.0)), RATE_HZ)
    light = balance_design_for(Robot(_model_with_chassis_mass_scale(0.5)), RATE_HZ)
    k = [abs(d.K[0, PITCH]) for d in (light, controller.design, heavy)]
    assert k[0] < k[1] < k[2]
    assert np.all(np.sign(heavy.K) == np.sign(controller.design.K))


def _analytic_parameters(robot: Robot) -> dict[str, float]:
    m = robot.model
    chassis, wheel = m.body("chassis"), m.body("left_wheel_body")
    return dict(
        body_mass=float(chassis.mass[0]),
        body_com_height=float(chassis.ipos[2]),
        body_pitch_inertia=float(chassis.inertia[1]),
        body_yaw_inertia=float(chassis.inertia[2]),
        wheel_mass=float(wheel.mass[0]),
        wheel_radius=float(m.geom("left_wheel_collision").size[0]),
        wheel_spin_inertia=float(wheel.inertia[1]),
        wheel_yaw_inertia=float(wheel.inertia[2]),
        track_width=float(m.body("left_wheel_body").pos[1] - m.body("right_wheel_body").pos[1]),
        gravity=float(-m.opt.gravity[2]),
    )


def _analytic_model(robot: Robot):
    return wip_model(**_analytic_parameters(robot))


def test_design_agrees_with_analytic_wip_model(robot, controller):
    """Gains and closed-loop poles designed on MuJoCo's linearization agree with those of
    the analytic wheeled inverted pendulum (same parameters read from the MjModel, ZOH
    at the same rate, same Q and R) within 3 %.

    Why 3 %: the MuJoCo model rolls at r minus half the 0.5 mm contact sink (0.3 %),
    its soft tyre contact slips a little under torque (about 1 % less effective B,
    measured), and its 1 ms integration step is not the exact exponential (error of
    order omega dt = 9 rad/s x 1 ms, ~1 %). Measured: gains within 0.5 %, poles 1.5 %.
    """
    mj = controller.design
    ad, bd = discretize_zoh(*_analytic_model(robot), DT)
    analytic = design_balance(ad, bd, DT, Q=mj.Q, R=mj.R, torque_limit=3.0)
    np.testing.assert_allclose(mj.K, analytic.K, rtol=0.03)
    s_mj = np.sort(np.log(mj.poles.astype(complex)).real / DT)
    s_an = np.sort(np.log(analytic.poles.astype(complex)).real / DT)
    np.testing.assert_allclose(s_mj, s_an, rtol=0.03)


def test_lqr_cost_matches_riccati(controller):
    """On the linear model the simulated cost sum s'Qs + u'Ru equals s0' P s0 (closed form,
    dm_control style); 1e-6 relative covers the truncation after 20 s of decay."""
    d = controller.design
    a, b, q, r, k = d.A, d.B, d.Q, d.R, d.K
    s0 = np.array([0.05, -0.1, 0.2, 0.1])
    s, cost = s0.copy(), 0.0
    for _ in range(int(20.0 / DT)):
        u = -k @ s
        cost += s @ q @ s + u @ r @ u
        s = a @ s + b @ u
    assert cost == pytest.approx(s0 @ d.P @ s0, rel=1e-6)
    # The poles returned are those of the closed loop simulated (rounding).
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(
        np.linalg.eigvals(a - b @ k)), atol=1e-12)  # fmt: skip


def test_design_rejects_unstabilizable_and_bad_weights(controller):
    a, b = controller.design.A, controller.design.B
    with pytest.raises(DesignError):
        design_balance(a, np.zeros((4, 2)), DT, torque_limit=3.0)
    with pytest.raises(ConfigError, match="R"):
        design_balance(a, b, DT, R=(1.0, -1.0), torque_limit=3.0)
    with pytest.raises(ConfigError, match="Q"):
        design_balance(a, b, DT, Q=(1.0, 2.0), torque_limit=3.0)
    with pytest.raises(DesignError, match="spectral radius|Riccati"):
        dlqr(np.diag([1.1, 1.0]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))
    with pytest.raises(TypeError, match="unknown"):
        balance_design_for(Robot(), RATE_HZ, q=(1.0, 1.0, 1.0, 1.0))


def test_the_laws_state_order_is_the_robots():
    # The control layer cannot import the model's BALANCE_STATE; its indices must agree.
    names = ("pitch", "pitch_rate", "forward_velocity", "yaw_rate")
    p = pendulum
    indices = [p.PITCH, p.PITCH_RATE, p.VELOCITY, p.YAW_RATE]
    assert [BALANCE_STATE.index(n) for n in names] == indices
    assert len(BALANCE_STATE) == p.N_STATE


def test_rate_must_divide_the_timestep(robot):
    with pytest.raises(ConfigError, match="rate"):
        balance_design_for(robot, 300.0)


def test_the_design_holds_one_period(robot, controller):
    # The law's period is the design's, a whole number of physics steps (exactly: the
    # grid's, twr.core.timing), and the runtime's is read from there.
    assert controller.dt == controller.design.dt == 2 * robot.timestep


_MIX = np.array([[0.5, 0.5], [0.5, -0.5]])  # (left, right) -> (common, differential)


def _allocated(raw: np.ndarray, limit: float) -> np.ndarray:
    """The torque allocation's rule written with numpy: the common part clipped, the
    differential part clipped to what the common part leaves."""
    common, differential = _MIX @ raw
    common = np.clip(common, -limit, limit)
    room = limit - abs(common)
    return np.linalg.solve(_MIX, [common, np.clip(differential, -room, room)])


def test_torque_allocation_keeps_the_balance_torque():
    # Closed-form properties: within the limit nothing changes; beyond it both wheels are
    # within the limit and the common (balancing) torque is the demanded one, clipped,
    # however large the differential (yaw) demand; the yaw torque keeps its sign.
    rng = np.random.default_rng(11)
    limit = 3.0
    for left, right in rng.uniform(-12.0, 12.0, size=(2000, 2)):
        out = np.array(allocate_torques(left, right, limit))
        assert np.all(np.abs(out) <= limit + 1e-12)
        common, differential = _MIX @ [left, right]
        got_common, got_differential = _MIX @ out
        assert got_common == pytest.approx(np.clip(common, -limit, limit), abs=1e-12)
        assert got_differential * differential >= 0.0
        if abs(left) <= limit and abs(right) <= limit:
            assert tuple(out) == (left, right)  # exactly: no rounding of the sum and difference
    # The demand that clipping each wheel alone turns into no common torque at all:
    # 0.5 N m common under a 5 N m yaw demand keeps its 0.5 N m.
    assert _MIX[0] @ allocate_torques(5.5, -4.5, limit) == pytest.approx(0.5)


def test_step_is_the_allocated_state_feedback(controller):
    """tau = allocated(-K (s - s_ref)), written here with numpy (rounding only)."""
    rng = np.random.default_rng(7)
    limit, k = controller.design.torque_limit, controller.design.K
    for s, v, w in zip(rng.normal(scale=[0.2, 1.0, 1.0, 1.0], size=(16, 4)),
                       *rng.normal(size=(2, 16)), strict=True):  # fmt: skip
        raw = -k @ (s - [0.0, 0.0, v, w])
        np.testing.assert_allclose(controller.step(s, v, w), _allocated(raw, limit), atol=1e-12)
        assert controller.saturated == bool(np.any(np.abs(raw) >= limit))


def test_reference_is_an_equilibrium(controller):
    """At s = s_ref(v, w) = (0, 0, v, w) the law commands zero torque (no steady-state
    error)."""
    np.testing.assert_allclose(controller.step([0.0, 0.0, 1.3, -0.4], 1.3, -0.4), 0.0)


def test_acceleration_trim_is_the_pendulum_closed_form(robot, controller):
    """A steady acceleration a of the planar pendulum needs the lean
    theta = a (M h + r M_w) / (M g h) and the torque r M_w a on the two wheels, with
    M_w = M + 2 m_w + 2 I_w / r^2 (the mass matrix of wip_model). The zero-order hold
    is exact for a constant torque, so on the analytic model the discrete trim is the
    continuous one to rounding (1e-9); on MuJoCo's linearization within the 3 % of
    the design test above."""
    p = _analytic_parameters(robot)
    m, h, r, g = p["body_mass"], p["body_com_height"], p["wheel_radius"], p["gravity"]
    m_w = m + 2 * p["wheel_mass"] + 2 * p["wheel_spin_inertia"] / r**2
    lean, torque = (m * h + r * m_w) / (m * g * h), r * m_w / 2
    analytic = acceleration_trim(*discretize_zoh(*_analytic_model(robot), DT), DT)
    np.testing.assert_allclose(analytic, (lean, torque), rtol=1e-9)
    np.testing.assert_allclose(controller.design.trim, (lean, torque), rtol=0.03)


def test_the_trim_fades_out_beyond_its_pitch_limit(robot):
    """The proportional law with a commanded acceleration, against its equations written
    here with numpy: the trim in full up to the pitch limit, scaled by 2 - |pitch| / limit
    up to twice it, none beyond (1e-12: rounding)."""
    ctrl = balance_controller_for(robot, RATE_HZ)
    ctrl.trim_pitch_limit = 0.2
    d = ctrl.design
    lean, torque = d.trim
    rng = np.random.default_rng(5)
    for pitch in (0.0, 0.1, -0.2, 0.25, -0.3, 0.39, 0.45, -1.0):
        s = np.array([pitch, *rng.normal(size=3)])
        v, w, a = (float(x) for x in rng.normal(size=3))
        room = min(max(2.0 - abs(pitch) / 0.2, 0.0), 1.0)
        raw = torque * a * room - d.K @ (s - [lean * a * room, 0.0, v, w])
        expect = _allocated(raw, d.torque_limit)
        np.testing.assert_allclose(ctrl.step(s, v, w, a), expect, atol=1e-12)


@pytest.mark.parametrize("trim", [(0.1,), (0.1, 0.2, 0.3), (math.nan, 0.2), "ab"])
def test_a_bad_trim_is_a_config_error(controller, trim):
    with pytest.raises(ConfigError, match="trim"):
        dataclasses.replace(controller.design, trim=trim)


@pytest.mark.parametrize(
    ("field", "value"),
    [("K", np.zeros((2, 3))), ("dt", 0.0), ("torque_limit", -1.0), ("K_ref", np.zeros((2, 4)))],
)
def test_a_design_is_checked_at_construction(controller, field, value):
    # K_ref without K_i: a reference model needs the integrator it feeds.
    with pytest.raises(ConfigError, match=field):
        dataclasses.replace(controller.design, **{field: value})
    assert isinstance(controller.design, BalanceDesign)


@pytest.mark.parametrize("integral_weight", [0.0, 100.0])
def test_a_commanded_acceleration_removes_the_ramp_lag(robot, integral_weight):
    """A speed reference ramping at 0.5 m/s^2 on the analytic linear model, for 20 s (36
    time constants of the slowest pole, -1.8 rad/s). Without the acceleration the loop
    follows late: a unit-gain loop lags a ramp by the slope times the area above its
    unit step response (shaping.response_delays' closed form), plus one period, as
    the speed is read a step after the last reference (measured 1e-12 apart; 1e-9:
    rounding over 10,000 steps). With the trim it follows on time (1e-9 m/s: the trim
    is exact on this model)."""
    ad, bd = discretize_zoh(*_analytic_model(robot), DT)
    design = design_balance(ad, bd, DT, torque_limit=3.0, integral_weight=integral_weight)
    ctrl = BalanceController(design)
    delay, _ = response_delays(design, horizon_s=20.0)
    accel, n = 0.5, int(20.0 / DT)
    lags = []
    for a_ref in (0.0, accel):
        ctrl.reset()
        s = np.zeros(4)
        for k in range(n):
            s = ad @ s + bd @ ctrl.step(s, accel * k * DT, 0.0, a_ref)
        lags.append(accel * n * DT - s[FORWARD])
    assert lags[0] == pytest.approx(accel * (delay + DT), rel=1e-9)
    assert abs(lags[1]) < 1e-9


# -- the `balance` command -------------------------------------------------------------


def test_step_metrics_of_a_first_order_step():
    """1 - exp(-t/tau): rise 10-90 % = tau ln 9, 5 % settling = tau ln 20, no overshoot.
    Tolerance is the 1 ms sampling."""
    tau = 0.3
    t = np.arange(0.0, 3.0, 0.001)
    m = steps.step_metrics(t, 2.0 * (1 - np.exp(-t / tau)), 0.0, 2.0)
    assert m["rise_time_s"] == pytest.approx(tau * math.log(9), abs=2e-3)
    assert m["settling_time_s"] == pytest.approx(tau * math.log(20), abs=2e-3)
    assert m["overshoot_pct"] == 0.0 and m["undershoot_pct"] == 0.0


def _args(**kw):
    parser = argparse.ArgumentParser()
    balance_cli.add_arguments(parser)
    argv = []
    for key, value in kw.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    return parser.parse_args(argv)


@pytest.mark.parametrize(
    ("option", "value", "field"),
    [
        ("duration", -1.0, "--duration"),
        ("rate", 0.0, "--rate"),
        ("tilt", "nan", "--tilt"),
        ("rate", 300.0, "--rate"),
        ("w_step", "inf", "--w-step"),
    ],
)
def test_balance_command_rejects_bad_options(option, value, field):
    with pytest.raises(ConfigError) as info:
        balance_cli.run(_args(**{option: value}))
    assert info.value.field == field


def test_balance_command_prints_table_and_plots(tmp_path, capsys):
    png = tmp_path / "steps.png"
    assert balance_cli.run(_args(duration=1.0, plot=png)) == 0
    out = capsys.readouterr().out
    assert "tilt" in out and "velocity" in out and "yaw" in out
    assert png.stat().st_size > 10_000


# -- integral action (LQI) ------------------------------------------------------------

W_INTEGRAL = 100.0  # 1/m^2, the recommended integral_weight


@pytest.fixture(scope="module")
def lqi(robot) -> BalanceController:
    return balance_controller_for(robot, RATE_HZ, integral_weight=W_INTEGRAL)


def _linear_run(ctrl, disturbance, seconds=20.0, v_ref=0.5):
    """Returns the final state of the discrete linear model ``s+ = A s + B (tau + d)``."""
    a, b = ctrl.design.A, ctrl.design.B
    ctrl.reset()
    s = np.zeros(4)
    for _ in range(int(seconds / DT)):
        s = a @ s + b @ (ctrl.step(s, v_ref, 0.0) + disturbance)
    return s


def test_integral_removes_the_steady_speed_error(controller, lqi):
    """A constant 0.1 N m per wheel (a slope or drag seen by the wheels) on the linear model:
    the proportional law settles at the closed-form error (I - A + B K)^-1 B d, the LQI at
    zero speed error. 20 s is 36 time constants of the slowest pole (-1.8 rad/s), so 1e-9 m/s
    and 1e-6 relative are the truncation, far below the 0.02 m/s error that W = 0 leaves."""
    d = np.array([0.1, 0.1])
    a, b, k = controller.design.A, controller.design.B, controller.design.K
    e_ss = np.linalg.solve(np.eye(4) - a + b @ k, b @ d)
    assert abs(e_ss[FORWARD]) > 0.01  # the error that integral action must remove
    plain = _linear_run(controller, d)
    # atol: the finite-difference A moves s_ref by ~1e-12 per step (pitch and yaw entries ~0)
    np.testing.assert_allclose(plain - [0.0, 0.0, 0.5, 0.0], e_ss, rtol=1e-6, atol=1e-9)
    s = _linear_run(lqi, d)
    assert abs(s[FORWARD] - 0.5) < 1e-9
    assert abs(s[YAW]) < 1e-9
    np.testing.assert_allclose(lqi.step(s, 0.5, 0.0), -d, atol=1e-6)  # cancels d, no lag
    assert np.max(np.abs(lqi.design.poles)) < 1.0 and lqi.design.poles.size == 5


def test_integral_stays_at_zero_without_disturbance(lqi):
    """On the nominal linear model the robot follows the reference model exactly, so the
    integrator is never wound by the lag of the speed response (1e-12 m: rounding)."""
    s = _linear_run(lqi, np.zeros(2), seconds=3.0, v_ref=1.0)
    assert abs(lqi.integral) < 1e-12
    assert s[FORWARD] == pytest.approx(1.0, abs=1e-3)


def test_integral_law_follows_its_equations(lqi):
    """50 steps against the LQI's equations (docstring of lqi_torques) written here with
    numpy: the reference model, the integrator and the anti-windup (1e-12: rounding)."""
    rng = np.random.default_rng(3)
    d = lqi.design
    a, b, k_ref, k, k_i = d.A, d.B, d.K_ref, d.K, d.K_i
    limit, dt = d.torque_limit, lqi.dt
    lqi.reset()
    x_d, xi = None, 0.0
    clipped = 0
    for s, v, w in zip(rng.normal(scale=[0.2, 1.0, 1.0, 1.0], size=(50, 4)),
                       *rng.normal(size=(2, 50)), strict=True):  # fmt: skip
        s_ref = np.array([0.0, 0.0, v, w])
        x_d = s.copy() if x_d is None else x_d
        u_d = _allocated(-k_ref @ (x_d - s_ref), limit)
        e = s - x_d
        raw = u_d - k @ e - k_i * xi
        push = -k_i * dt * e[2]
        if not np.any(((raw >= limit) & (push > 0)) | ((raw <= -limit) & (push < 0))):
            xi += dt * e[2]
        x_d = a @ x_d + b @ u_d
        clipped += bool(np.any(np.abs(raw) >= limit))
        np.testing.assert_allclose(lqi.step(s, v, w), _allocated(raw, limit), atol=1e-12)
        assert lqi.integral == pytest.approx(xi, abs=1e-12)
        np.testing.assert_allclose(lqi.model_state, x_d, atol=1e-12)
    assert clipped > 0  # the anti-windup branch ran


def test_zero_integral_weight_is_the_proportional_law_bit_for_bit(robot, controller):
    """integral_weight = 0 designs the same K as dlqr on (A, B) and steps exactly the
    float expression allocated(-K (s - s_ref)) (== on floats, no tolerance)."""
    zero = balance_controller_for(robot, RATE_HZ, integral_weight=0.0)
    d = controller.design
    k, _, _ = dlqr(d.A, d.B, d.Q, d.R)
    assert np.array_equal(zero.design.K, k) and np.array_equal(zero.design.K, d.K)
    assert zero.design.K_i is None and zero.design.P.shape == (4, 4)
    rng = np.random.default_rng(11)
    lim = zero.design.torque_limit
    for _ in range(200):
        s = rng.normal(scale=[0.2, 1.0, 1.0, 1.0])
        v, w = float(rng.normal()), float(rng.normal())
        e = (s[0], s[1], s[2] - v, s[3] - w)
        raw = [-(r[0] * e[0] + r[1] * e[1] + r[2] * e[2] + r[3] * e[3]) for r in k.tolist()]
        expect = raw
        if max(abs(raw[0]), abs(raw[1])) > lim:
            common = min(max(0.5 * (raw[0] + raw[1]), -lim), lim)
            room = lim - abs(common)
            differential = min(max(0.5 * (raw[0] - raw[1]), -room), room)
            expect = [common + differential, common - differential]
        got = zero.step(s, v, w)
        assert got.tolist() == expect
        assert zero.integral == 0.0

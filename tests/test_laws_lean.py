"""The lean law: its plan against closed forms, its lean against the linearized robot,
and its runs against feedforward and the physical bound, on TWR-A, mini and a low robot."""

import math
from pathlib import Path

import numpy as np
import pytest
from engines import assert_engines_agree

import twr
from twr import config as sc
from twr.control.balance import BalanceController
from twr.control.cascade import unstable_pole
from twr.control.discrete import discretize_zoh
from twr.control.laws import lean_model, make_controller
from twr.control.limits import CommandLimits
from twr.control.lqi import design_balance
from twr.control.observation import Observation
from twr.control.pendulum import wip_model
from twr.control.reach import speed_step_bound
from twr.control.shaping import CommandShaper, shape_command
from twr.core import reference as ref

LOW = Path(__file__).parent / "robots" / "lowcom.xml"

# TWR-A's parameters (models/README.md): chassis kg, COM above the axle m, inertias kg m^2;
# wheel kg, radius m, inertias kg m^2; track m.
_TWR = dict(
    body_mass=4.0, body_com_height=0.2, body_pitch_inertia=0.0581, body_yaw_inertia=0.0209,
    wheel_mass=0.4, wheel_radius=0.09, wheel_spin_inertia=0.00162,
    wheel_yaw_inertia=0.00084, track_width=0.3, gravity=9.81,
)  # fmt: skip
_DT = 0.002  # s, the inner loop's period


def _design():
    a, b = discretize_zoh(*wip_model(**_TWR), _DT)
    return design_balance(a, b, _DT, torque_limit=3.0, integral_weight=10.0)


def _step(dv=0.8, at=5.0, v0=0.2):
    return ref.Reference(
        (0.0, 0.0, 0.0), (ref.Segment(at, v0, 0.0), ref.Segment(10.0, v0 + dv, 0.0))
    )


def test_a_speed_step_is_planned_as_the_ramp_at_the_lean_limit():
    # A 0.8 m/s step at 5 s, a = 1.38 m/s^2: a ramp of T = dv / a centred on it. The offset
    # is the reference's distance less the ramp's (integrated here on a fine grid) and
    # peaks at dv^2 / (8 a) at the step: no speed so bounded keeps closer.
    dv, a = 0.8, 1.38
    T = dv / a
    law = make_controller("lean", accel=a)
    reference = _step(dv)
    grid = np.linspace(3.0, 7.0, 40001)
    ramp = 0.2 + dv * np.clip((grid - 5.0) / T + 0.5, 0.0, 1.0)
    plans = [law.plan(reference, t, *reference.velocity(t)) for t in grid]
    v, w, offset, accel = (np.array(c) for c in zip(*plans, strict=True))
    np.testing.assert_allclose(v, ramp, atol=1e-12)
    inside = np.abs(grid - 5.0) < 0.5 * T - 1e-9
    np.testing.assert_allclose(accel[inside], a, rtol=1e-12)
    assert np.all(accel[np.abs(grid - 5.0) > 0.5 * T + 1e-9] == 0.0) and np.all(w == 0.0)
    d_ramp = np.concatenate([[0.0], np.cumsum(0.5 * (ramp[1:] + ramp[:-1]) * np.diff(grid))])
    d_ref = np.array([reference.distance(t)[0] for t in grid]) - reference.distance(3.0)[0]
    np.testing.assert_allclose(offset, d_ref - d_ramp, atol=1e-8)  # the trapezoid rule's error
    assert abs(law.plan(reference, 5.0, 1.0, 0.0)[2]) == pytest.approx(dv**2 / (8 * a), rel=1e-12)


def test_on_the_kinematic_plant_the_law_is_feedforward():
    scenario = twr.load_scenario("stop-go").replace(duration=8.0)
    lean = twr.simulate(scenario, plant="kinematic", controller="lean").log
    ff = twr.simulate(scenario, plant="kinematic", controller="feedforward").log
    for column in twr.LOG_COLUMNS:
        np.testing.assert_array_equal(lean[column], ff[column], err_msg=column)


def test_the_lean_time_is_the_pendulums_with_its_wheels_driven():
    # With the wheels' acceleration prescribed, the planar wheeled pendulum's pitch solves
    # (I + M h^2 + r M h) theta'' = M g h theta - ...: p^2 = M g h / (I + M h^2 + r M h).
    # The design's model is its exact ZOH discretization, so its logarithm gives p back
    # to rounding.
    m, h, i, r, g = (_TWR[k] for k in ("body_mass", "body_com_height", "body_pitch_inertia",
                                       "wheel_radius", "gravity"))  # fmt: skip
    p = math.sqrt(m * g * h / (i + m * h * h + r * m * h))
    assert lean_model(_design()).tau == pytest.approx(1.0 / p, rel=1e-9)


def _linear_run(law, reference, duration):
    """Returns TWR-B's distance less TWR-A's, m, at every outer update of ``law`` (100 Hz)
    on TWR-A's linear model, stepped exactly on its own grid through the stock shaper
    and inner law, along a straight reference (so the posture is the distance)."""
    design = _design()
    inner = BalanceController(design, trim_pitch_limit=abs(design.trim[0]) * 1.38)
    pole = unstable_pole(design.A, _DT)
    limits = CommandLimits(2.0, 3.0, 1.38, 0.69, 2.8, 200.0)
    shaper = CommandShaper(limits, _DT, lead_zero=pole, ramp_time=2.0 / pole)
    v0 = reference.velocity(0.0)[0]
    shaper.reset(v0)
    s, x, errors = np.array([0.0, 0.0, v0, 0.0]), 0.0, []
    for k in range(round(duration / 0.01)):
        t = 0.01 * k
        x_b, y_b, psi_b, v_b, w_b = reference.state(t)
        errors.append(x_b - x)
        obs = Observation(t, (x, 0.0, 0.0), (x_b, y_b, psi_b), v_b, w_b, reference)
        v, _, a = law.command(obs)
        for _ in range(5):
            v_ref, w_ref = shape_command(*shaper.kernel_inputs, v, 0.0, a)
            torques = inner.step(s, v_ref, w_ref, shaper.accel + a)
            x += _DT * s[2]  # the speed held over the step with the torque
            s = design.A @ s + design.B @ torques
    return np.abs(np.array(errors))


def test_on_the_linear_model_the_lean_ahead_follows_a_stop_and_a_start():
    # The design claim, on TWR-A's linear model (no MuJoCo): leaning ahead by the
    # pendulum's own time constant, with the speed reference offset by what that lean
    # needs, the robot follows a stop and a start at 0.5 m/s^2 (within every limit, so
    # the plan is the reference) to within the offset's passage through the shaper's
    # lead at the 100 Hz hold, under 1 cm. Without the lean model (the acceleration fed
    # as it is) it falls behind at every change of acceleration: more than 5 times more.
    reference = ref.Reference((0.0, 0.0, 0.0), (
        ref.Segment(2.0, 0.8, 0.0), ref.Segment(1.6, 0.8, 0.0, v_end=0.0),
        ref.Segment(1.4, 0.0, 0.0), ref.Segment(2.4, 0.0, 0.0, v_end=1.2),
        ref.Segment(2.6, 1.2, 0.0),
    ))  # fmt: skip
    leaning = make_controller("lean", accel=1.38, lean=lean_model(_design()))
    plain = make_controller("lean", accel=1.38)
    led, late = _linear_run(leaning, reference, 10.0), _linear_run(plain, reference, 10.0)
    assert led.max() < 0.01 and late.max() > 5 * led.max()


def _metrics(name, kind, model=None, **changes):
    scenario = twr.load_scenario(name).with_controller(kind=kind)
    if model is not None:
        scenario = sc.with_model(scenario, model)
    return twr.simulate(scenario.replace(**changes)).metrics


@pytest.mark.parametrize("model", [None, "mini", str(LOW)])
def test_lean_is_at_least_feedforward_on_paper_1_and_far_better_on_a_stop(model):
    # paper-1 holds its speed: there lean is feedforward. On a stop and restart from
    # 0.8 m/s feedforward asks for a step and catches up (0.3-0.5 m behind) while lean
    # plans the stop within the bound's 1.5 on every robot (the bound is the same: it
    # is the lean limit's, g tan 8 deg, whatever the robot).
    for name, factor in (("paper-1", 1.0), ("stop-go", 0.5)):
        lean, ff = _metrics(name, "lean", model), _metrics(name, "feedforward", model)
        assert not lean["fell"] and not lean["tracking_lost"]
        assert lean["max_position_error_m"] <= factor * ff["max_position_error_m"] + 1e-12
    scenario = twr.load_scenario("stop-go")
    accel = twr.make_plant("mujoco", scenario).limits.accel_max
    bound = speed_step_bound(scenario.reference.build(), scenario.duration, accel)
    assert lean["max_position_error_m"] <= 1.5 * bound


def test_the_compiled_loop_runs_lean_as_the_python_loop_does():
    # The plan is taken for every update before a compiled run and at each update in
    # Python: the same plan, kernels and order, bit for bit.
    scenario = twr.load_scenario("stop-go").with_controller(kind="lean").replace(duration=7.0)
    compiled = twr.simulate(scenario)
    stepped = twr.simulate(scenario, on_update=lambda t, plant, pb: None)
    assert compiled.metrics["engine"] == "jit"
    for column in twr.LOG_COLUMNS:
        np.testing.assert_array_equal(compiled.log[column], stepped.log[column], err_msg=column)


_SAME_RUN = """
import sys, numpy as np, twr
s = twr.load_scenario("sine-speed").with_controller(kind="lean").replace(duration=2.0)
r = twr.simulate(s)
np.save(sys.argv[1], np.column_stack([r.log[c] for c in twr.LOG_COLUMNS]))
print(r.metrics["engine"])
"""


def test_compiled_and_interpreted_lean_runs_agree(tmp_path):
    # The acceleration fed forward through the compiled kernels and through the same
    # source in Python (NUMBA_DISABLE_JIT=1): the same libm and MuJoCo, so rounding
    # apart; 1e-9 is far above it and far below any physical difference.
    assert_engines_agree(tmp_path, _SAME_RUN)

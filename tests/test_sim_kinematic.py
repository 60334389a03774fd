"""The paper's results on the kinematic plant (the oracle), and the loop against an ODE solver."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twr import config as sc
from twr.control.laws import make_controller
from twr.control.observation import Observation
from twr.core import kinematics as kin
from twr.experiments import paper
from twr.sim.run import simulate


@pytest.fixture(scope="module")
def batches():
    return paper.run_batches()


def test_paper_1_error_amplitudes_match_section_iv(batches):
    # Section IV: x_e about 0.025 m, y_e about 0.034 m, psi_e about 3.0 deg. "About" read as
    # +-0.3 deg and 0.02-0.04 m, the ranges of the issue; the figure is read off a plot.
    m = batches["paper-1"].metrics
    assert 2.7 <= m["max_heading_error_deg"] <= 3.3
    assert 0.02 <= m["max_abs_error_x_m"] <= 0.04
    assert 0.02 <= m["max_abs_error_y_m"] <= 0.04
    assert m["final_position_error_m"] < 1e-6  # and it vanishes


def test_feedforward_from_identical_start_is_exact():
    # z = 0 is an equilibrium of eqs. (23)-(25) with u = (v_b, w_b); with both robots on
    # exact arcs only round-off remains (~1e-14 m over 2000 steps); 1e-9 m leaves room.
    s = sc.BUILTIN["paper-1"][1].with_controller(kind="feedforward")
    m = simulate(s, plant="kinematic").metrics
    assert m["max_position_error_m"] < 1e-9
    assert m["max_heading_error_deg"] < 1e-7


def test_paper_2_converges_without_oscillation(batches):
    result = batches["paper-2"]
    assert result.metrics["final_position_error_m"] < 1e-3
    log = result.log
    straight = log["t"] < 5.0  # the reference runs straight for its first 5 s
    distance = np.hypot(log["e_x"], log["e_y"])[straight]
    # Real closed-loop eigenvalues: no overshoot, the distance only shrinks. A 1e-12 m
    # slack absorbs round-off once the error is near zero.
    assert np.all(np.diff(distance) <= 1e-12)


def test_sampled_loop_matches_continuous_closed_loop():
    # Independent integration: the continuous-time closed loop A' = (u = u_q - K z), B' = ref,
    # solved by RK45. The 1 kHz zero-order-hold loop differs by O(dt) = 1e-3 relative:
    # 2e-4 m on errors of 2.5e-2 m is that bound with margin.
    s = paper.paper_scenario("paper-1")
    log = simulate(s, plant="kinematic").log
    controller = make_controller("paper")
    reference = s.reference.build()

    def rhs(t, pa):
        vb, wb = reference.velocity(t)
        pb = tuple(reference.posture(t))
        u = controller.command(Observation(t, tuple(pa), pb, vb, wb, reference))
        return kin.unicycle_rates(pa, u[0], u[1])

    t_eval = log["t"][::50]
    sol = solve_ivp(
        rhs,
        (0, t_eval[-1]),
        np.array(s.robot.start),
        t_eval=t_eval,
        rtol=1e-9,
        atol=1e-10,
        max_step=0.01,
    )
    ex = np.array([reference.posture(t)[0] for t in t_eval]) - sol.y[0]
    ey = np.array([reference.posture(t)[1] for t in t_eval]) - sol.y[1]
    np.testing.assert_allclose(log["e_x"][::50], ex, atol=2e-4)
    np.testing.assert_allclose(log["e_y"][::50], ey, atol=2e-4)


@pytest.mark.parametrize("kind", ["feedforward", "scheduled", "kanayama"])
def test_every_controller_converges_from_an_offset_start(kind):
    # Lyapunov/LQR stable laws: from 0.5 m off and 20 deg askew, the error is gone in 20 s.
    s = (
        sc.BUILTIN["paper-1"][1]
        .replace(robot=sc.RobotConfig(start=(1.5, 0.5, math.radians(110)), speed=1.0))
        .with_controller(kind=kind)
    )
    m = simulate(s, plant="kinematic").metrics
    assert m["final_position_error_m"] < 1e-3
    assert m["settling_time_s"] is not None

"""The laws' kernels: the closed-form scheduled gain, the two bounds against their
definitions, Kanayama's poles, preview's plan, and one source compiled or not."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from twr.control import laws as trk
from twr.control.laws.base import KANAYAMA, bounded_command, heading_bounded, heading_gain, law
from twr.control.laws.lqr import speed_gain
from twr.core.kinematics import error_dynamics, error_jacobians
from twr.core.reference import Reference, Segment


def _closed_form(v, q, r):
    kx, ky, kpsi = speed_gain(v, *q, *r)
    return np.array([[kx, 0.0, 0.0], [0.0, ky, kpsi]])


def test_the_scheduled_gain_is_the_riccati_solution_at_v_0():
    # Random weights (q_3 sometimes 0) and speeds of both signs: the closed form against
    # scipy's Riccati solver (lqr_gain) and python-control's lqr. The Schur method both
    # use is backward stable, so they differ from the exact gain by eps (2.2e-16) times
    # the Riccati equation's condition, which weights spanning five decades keep far
    # below 1e4 (measured: 30 eps). 1e-12 of the largest entry allows that; a wrong sign
    # or factor fails by eleven orders.
    import control

    rng = np.random.default_rng(5)
    for _ in range(100):
        q = tuple(rng.uniform(0.01, 1000.0, 3) * (1.0, 1.0, float(rng.uniform() > 0.2)))
        r = tuple(rng.uniform(0.01, 50.0, 2))
        v = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 3.0))
        expect = _closed_form(v, q, r)
        scale = np.abs(expect).max()
        a, b = error_jacobians(np.zeros(3), np.array([v, 0.0]), v)
        k_control, _, _ = control.lqr(a, b, np.diag(q), np.diag(r))
        for k in (trk.lqr_gain(v, 0.0, q, r)[0], k_control):
            np.testing.assert_allclose(k, expect, rtol=0, atol=1e-12 * scale)


def test_the_scheduled_gain_has_the_paper_eigenvalues_at_the_paper_point():
    # The closed loop's poles are K_11 and the roots of s^2 - K_23 s + |v K_22|; at the
    # paper's point they are the published eigenvalues of eq. (54), to its 4 decimals.
    from twr.experiments import paper

    kx, ky, kpsi = speed_gain(1.0, *trk.PAPER_Q, *trk.PAPER_R)
    poles = np.concatenate([[kx], np.roots([1.0, -kpsi, abs(ky)])])
    np.testing.assert_allclose(np.sort(poles), np.sort(paper.PUBLISHED_EIGENVALUES), atol=1e-4)


def test_a_gain_designed_at_the_turn_rate_couples_speed_to_the_lateral_error():
    # Why the scheduled law designs at (v_b, 0): at (0.3 m/s, -0.6 rad/s), a slow tight
    # circle, the full design corrects the lateral error through the speed command by
    # several m/s per metre (-4.6 1/s), which a balancing robot, whose speed answers far
    # later than its yaw rate, turns into a limit cycle. The speed-only gain has none.
    k_turn, _ = trk.lqr_gain(0.3, -0.6)
    assert k_turn[0, 1] < -1.0
    assert _closed_form(0.3, trk.PAPER_Q, trk.PAPER_R)[0, 1] == 0.0


def _feedforward(**bounds):
    return trk.make_controller("feedforward", **bounds)


@pytest.mark.parametrize("z2", [0.0, 0.3])
def test_the_braking_bound_acts_beyond_2a_over_kx_squared(z2):
    # The along-track correction v - v_ff (v_ff: the law at z_1 = 0) is bounded by
    # sqrt(2 a |z_1|). The law's correction is -K_11 z_1, so the bound acts from
    # |z_1| = 2 a / K_11^2 (4.6 cm for the paper's gain at a = 0.69 m/s^2): within it
    # the bounded law is the law, beyond it the correction is the bound.
    a = 0.69
    bounded, free = _feedforward(braking_accel=a), _feedforward()
    kx = -bounded.K[0, 0]
    edge = 2.0 * a / kx**2
    for z1 in (-1.1 * edge, -0.9 * edge, 0.5 * edge, 0.9 * edge, 1.1 * edge, 4.0):
        args = (z1, z2, 0.1, 0.8, 0.2)
        v, w = bounded_command(*bounded.kernel_inputs, *args)
        v_law, w_law = bounded_command(*free.kernel_inputs, *args)
        v_ff = law(free.code, free.gains, 0.0, z2, 0.1, 0.8, 0.2)[0]
        assert w == w_law  # the bound leaves the yaw rate alone
        if abs(z1) < edge:
            assert v == v_law
        else:
            # rounding of v_ff + (v - v_ff): a few eps of the command
            assert v - v_ff == pytest.approx(math.copysign(math.sqrt(2 * a * abs(z1)), z1),
                                             rel=1e-12, abs=1e-14)  # fmt: skip
            assert abs(v - v_ff) < abs(v_law - v_ff)


def test_the_heading_bound_keeps_the_gain_at_the_limit_and_the_braking_bound_true_z1():
    # Far off, the error the law sees is scaled to where its heading gain meets the
    # limit; the braking bound still takes the true z_1: the command is the law at the
    # scaled error, its correction bounded by sqrt(2 a |z_1|) of the true one.
    a, limit = 0.69, 40.0
    c = _feedforward(braking_accel=a, heading_gain_max=limit)
    z, vw = (6.0, -3.0, 0.2), (0.8, 0.0)
    s1, s2 = heading_bounded(c.code, c.gains, limit, *z, *vw)
    assert abs(heading_gain(c.code, c.gains, s1, s2, z[2], *vw)) == pytest.approx(limit, abs=1e-6)
    v, w = bounded_command(*c.kernel_inputs, *z, *vw)
    v_seen, w_seen = law(c.code, c.gains, s1, s2, z[2], *vw)
    v_ff = law(c.code, c.gains, 0.0, s2, z[2], *vw)[0]
    assert w == w_seen
    bound = math.sqrt(2 * a * z[0])
    assert v == pytest.approx(v_ff + min(max(v_seen - v_ff, -bound), bound), abs=1e-15)


def test_kanayamas_lateral_error_is_critically_damped_at_every_speed():
    # Linearized about z = 0 on a straight reference, z_2' = v z_3 and z_3' = -w_a
    # give s^2 + v K_theta s + v^2 K_y, a double pole at -v sqrt(K_y) when K_theta =
    # 2 sqrt(K_y) (the default gains); the along-track pole is -K_x. The Jacobian of the
    # closed loop is taken by central differences (step 1e-6: error 1e-10 of its entries).
    kx, ky, kth = trk.KANAYAMA_GAINS
    assert kth == pytest.approx(2.0 * math.sqrt(ky))
    gains = trk.make_controller("kanayama").gains

    def closed_loop(z, v):
        u = law(KANAYAMA, gains, *z, v, 0.0)
        return error_dynamics(z, u, v, 0.0)

    h = 1e-6
    for v in (0.3, 1.0, 2.0):
        jac = np.column_stack([
            (closed_loop(np.eye(3)[i] * h, v) - closed_loop(-np.eye(3)[i] * h, v)) / (2 * h)
            for i in range(3)
        ])  # fmt: skip
        assert jac[0, 0] == pytest.approx(-kx, abs=1e-6)
        lateral = jac[1:, 1:]
        assert np.trace(lateral) == pytest.approx(-2.0 * v * math.sqrt(ky), abs=1e-6)
        assert np.linalg.det(lateral) == pytest.approx(v**2 * ky, rel=1e-6)


def test_previews_plan_is_the_window_average_of_the_reference_ahead():
    # A stop from 0.8 m/s at t = 5 s: the plan is a ramp of slope 0.8 / T ending at
    # 5 - D + T/2, and its along-track offset, d_b minus its window mean, peaks at the
    # closed form dv T / 8 at the stop (the reference's distance is exact: 1e-12 m).
    window, delay = 1.2, 0.45
    pv = trk.make_controller("preview", window=window, speed_delay=delay)
    ref = Reference((0.0, 0.0, 0.0), [Segment(5.0, 0.8, 0.0), Segment(3.0, 0.0, 0.0)])
    for t in np.linspace(3.0, 7.0, 81):
        v_p, offset = pv.speed_plan(ref, t)
        ramp = min(max((5.0 - delay + window / 2 - t) / window, 0.0), 1.0)
        assert v_p == pytest.approx(0.8 * ramp, abs=1e-12)
    offsets = [abs(pv.speed_plan(ref, t)[1]) for t in np.linspace(4.0, 6.0, 201)]
    assert max(offsets) == pytest.approx(0.8 * window / 8, abs=1e-12)


_GRID = """
import json, sys
import numpy as np
from twr.control import laws
from twr.control.laws.base import bounded_command
from twr.core import jit

rng = np.random.default_rng(3)
out = {"engine": jit.ENGINE}
for kind in ("paper", "feedforward", "scheduled", "kanayama"):
    c = laws.make_controller(kind, braking_accel=0.69, heading_gain_max=48.0)
    rows = []
    for z1, z2, z3, v_b, w_b in rng.uniform(-4.0, 4.0, (300, 5)) * (1, 1, 0.5, 0.5, 0.2):
        rows.append(bounded_command(*c.kernel_inputs, z1, z2, z3, v_b, w_b))
    out[kind] = rows
json.dump(out, sys.stdout)
"""


def _grid(disable_jit: str) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": disable_jit}
    done = subprocess.run(
        [sys.executable, "-c", _GRID], capture_output=True, text=True, env=env, timeout=600
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_compiled_and_uncompiled_laws_agree():
    # The same source run by numba and by the interpreter does the same IEEE double
    # operations in the same order; only libm's cos and sin against LLVM's may differ
    # in the last bit, which the heading bound's central difference (over 2e-4 rad)
    # can raise to 1e-12 of the command. Near and far errors, both bounds active.
    compiled, python = _grid("0"), _grid("1")
    assert (compiled.pop("engine"), python.pop("engine")) == ("jit", "python")
    for kind, rows in compiled.items():
        np.testing.assert_allclose(python[kind], rows, rtol=1e-12, atol=1e-12, err_msg=kind)

"""Tracking controllers: the paper's published gain, closed forms and limits."""

import math

import numpy as np
import pytest

from twr.control import laws as trk
from twr.control.laws.base import heading_bounded, heading_gain
from twr.control.observation import Observation
from twr.core import reference as ref
from twr.core.errors import ConfigError, DesignError
from twr.experiments import paper


def _command(law, posture_a, posture_b, v_b, w_b):
    """Returns the law's command (v, w) for one observation: TWR-B at ``posture_b``,
    driving on at ``(v_b, w_b)``."""
    reference = ref.Reference(posture_b, (ref.Segment(1.0, v_b, w_b),))
    obs = Observation(0.0, tuple(posture_a), tuple(posture_b), v_b, w_b, reference)
    return law.command(obs)[:2]


def test_paper_gain_and_eigenvalues_match_eq_54():
    # The paper prints K and the eigenvalues to 4 decimals: agreement to 1e-4.
    k, eig = paper.design()
    np.testing.assert_allclose(k, paper.PUBLISHED_K, atol=1e-4)
    np.testing.assert_allclose(np.sort(eig.real), np.sort(paper.PUBLISHED_EIGENVALUES), atol=1e-4)
    assert np.allclose(eig.imag, 0.0), "the paper's point: all eigenvalues real"


def test_longitudinal_gain_is_closed_form_sqrt_q_over_r():
    # The x channel decouples at the design point: a scalar integrator z1' = -u1,
    # whose Riccati solution is P = sqrt(q r), so K11 = -sqrt(q / r) (sign from B = -1).
    for q, r in ((300.0, 10.0), (7.0, 0.3)):
        k, _ = trk.lqr_gain(1.0, 0.0, (q, 500.0, 100.0), (r, 1.0))
        assert k[0, 0] == pytest.approx(-math.sqrt(q / r), rel=1e-9)


def test_gain_equals_python_control_lqr():
    # lqr_gain solves the Riccati equation with scipy as python-control's lqr does when
    # slycot is absent: on random operating points and weights (Q may be singular) the
    # gain and eigenvalues agree to rounding. 1e-9 relative, not bitwise: with slycot
    # installed python-control solves by another algorithm (SLICOT sb02md).
    import control

    from twr.core.kinematics import error_jacobians

    rng = np.random.default_rng(7)
    points = [(1.0, 0.0, trk.PAPER_Q, trk.PAPER_R)]
    for _ in range(40):
        q = tuple(rng.uniform(0.0, 1000.0, 3) * (rng.uniform(size=3) > 0.2))
        points.append((*rng.uniform(-2.0, 2.0, 2), q, tuple(rng.uniform(0.01, 50.0, 2))))
    refused = 0
    for v, w, q, r in points:
        a, b = error_jacobians(np.zeros(3), np.array([v, w]), v)
        try:
            k_ref, _, eig_ref = control.lqr(a, b, np.diag(q), np.diag(r))
        except Exception:  # no stabilizing solution: lqr_gain must refuse it too
            k_ref = None
        if k_ref is None or not np.all(np.real(eig_ref) < 0.0):
            refused += 1
            with pytest.raises(DesignError):
                trk.lqr_gain(v, w, q, r)
            continue
        k, eig = trk.lqr_gain(v, w, q, r)
        np.testing.assert_allclose(k, k_ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(eig_ref), rtol=1e-9)
    assert refused < len(points) // 2, "most points must be compared, not refused"


def test_feedforward_zero_error_gives_reference_velocity():
    c = trk.make_controller("feedforward")
    p = np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(_command(c, p, p, 0.7, -0.4), [0.7, -0.4], atol=1e-15)


def test_paper_law_ignores_reference_velocity():
    c = trk.make_controller("paper")
    p = np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(_command(c, p, p, 0.7, -0.4), [1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("kind", ["paper", "feedforward", "scheduled"])
def test_linear_laws_are_eq_32_as_a_matrix_product(kind):
    # u = u_q - K z, eq. (32), with z = R_AI (xi_b - xi_a) and K from the law's own design
    # point, computed here by numpy matrix products: only rounding differs (1e-12).
    c = trk.make_controller(kind)
    rng = np.random.default_rng(3)
    pas, pbs = rng.uniform(-3, 3, (2, 16, 3))
    for pa, pb, (vb, wb) in zip(pas, pbs, rng.uniform(0.2, 1.5, (16, 2)), strict=True):
        diff = pb - pa
        diff[2] = np.angle(np.exp(1j * diff[2]))
        z = np.array([[np.cos(pa[2]), np.sin(pa[2]), 0], [-np.sin(pa[2]), np.cos(pa[2]), 0],
                      [0, 0, 1]]) @ diff  # fmt: skip
        u_q = (1.0, 0.0) if kind == "paper" else (vb, wb)
        k = trk.lqr_gain(*(trk.PAPER_DESIGN_POINT if kind != "scheduled" else (vb, 0.0)))[0]
        np.testing.assert_allclose(_command(c, pa, pb, vb, wb), u_q - k @ z, atol=1e-12)


def test_braking_bound_is_the_stopping_speed():
    # Far behind on the path (z_1 = 4 m), the along-track correction is the speed from
    # which the robot stops within z_1 at braking_accel: sqrt(2 a z_1), a closed form.
    a = 0.69
    c = trk.make_controller("feedforward", braking_accel=a)
    v, w = _command(c, [0.0, 0.0, 0.0], [4.0, 0.0, 0.0], 0.5, 0.0)
    assert v == pytest.approx(0.5 + np.sqrt(2 * a * 4.0), rel=1e-12)
    assert w == pytest.approx(0.0, abs=1e-12)


def test_the_plant_not_the_law_limits_the_command():
    # Far off, the law asks for more than the limits; the plant clips it to them. A law
    # takes no limits of its own.
    from twr.sim.kinematic import KinematicPlant

    u = _command(trk.make_controller("paper"), [0, 0, 0], [10, 10, 1.0], 1.0, 0.0)
    assert abs(u[0]) > 0.5 and abs(u[1]) > 0.25
    v, w = KinematicPlant(1e-3, v_max=0.5, w_max=0.25).limit_command(*u)
    assert (abs(v), abs(w)) == (0.5, 0.25) and np.sign(v) == np.sign(u[0])
    with pytest.raises(TypeError, match="v_max"):
        trk.make_controller("paper", v_max=0.5)


def test_scheduled_at_standstill_is_finite_and_stabilizing():
    c = trk.make_controller("scheduled")
    u = _command(c, [0.0, 0.0, 0.0], [0.1, 0.2, 0.3], 0.0, 0.0)
    assert np.all(np.isfinite(u))
    with pytest.raises(DesignError):
        trk.lqr_gain(0.0, 0.0)  # the uncontrollable point itself is refused loudly


def test_scheduled_gain_equals_paper_gain_at_paper_point():
    c = trk.make_controller("scheduled")
    p, q = np.array([1.0, 1.0, 0.2]), np.array([1.1, 0.9, 0.3])
    ff = trk.make_controller("feedforward")
    np.testing.assert_allclose(_command(c, p, q, 1.0, 0.0), _command(ff, p, q, 1.0, 0.0), atol=1e-9)


def test_bad_weights_and_kind_raise_config_errors():
    with pytest.raises(ConfigError, match="controller.R"):
        trk.make_controller("paper", R=(10.0, -1.0))
    with pytest.raises(ConfigError, match="controller.Q"):
        trk.make_controller("paper", Q=(1.0, math.nan, 1.0))
    with pytest.raises(ConfigError, match="controller.kind"):
        trk.make_controller("pid")


def test_lqr_gain_refuses_weights_it_cannot_use():
    # Callers of the public function get a DesignError, not a numpy error, for weights
    # that are not two numbers for R (the controllers check theirs before, as ConfigError).
    for r in ((1.0,), ("a", 1.0), None):
        with pytest.raises(DesignError, match="LQR failed"):
            trk.lqr_gain(1.0, 0.0, trk.PAPER_Q, r)


def _heading_gain(law, z, v_b, w_b):
    return heading_gain(law.code, law.gains, *z, v_b, w_b)


def _heading_bounded(law, z, v_b, w_b):
    s1, s2 = heading_bounded(law.code, law.gains, law.heading_gain_max, *z, v_b, w_b)
    return (s1, s2, z[2])


def test_heading_gain_is_the_closed_form_of_eq_32():
    # w = w_q - (j0 z1 + j1 z2 + j2 z3); turning TWR-A by d moves z by (z2, -z1, -1) d,
    # so dw/dpsi_a = j1 z1 - j0 z2 + j2. The central difference (1e-4 rad) of a law linear
    # in z is exact but for sin(d) / d - 1 = 2e-9 and rounding: 1e-6 1/s is ample.
    law = trk.make_controller("feedforward")
    (j0, j1, j2) = law.K[1]
    for z in ((0.0, 0.0, 0.0), (3.0, -1.0, 0.4), (-2.0, 4.0, -1.0)):
        expect = j1 * z[0] - j0 * z[1] + j2
        assert _heading_gain(law, z, 1.0, 0.0) == pytest.approx(expect, abs=1e-6)


def test_kanayamas_heading_gain_is_its_derivative():
    # w = w_b + v_b K_y z2 + |v_b| K_theta sin z3; turning TWR-A by d moves z2 by -z1 d
    # and z3 by -d, so dw/dpsi_a = -v_b K_y z1 - |v_b| K_theta cos z3. The central
    # difference's truncation is below |v_b| (K_y |z1| + K_theta) d^2 / 6, 2e-7 1/s
    # here, its rounding eps |w| / d about 1e-10: 1e-6 1/s is ample.
    law = trk.make_controller("kanayama")
    kx, ky, kth = trk.KANAYAMA_GAINS
    for z, v_b in (((0.0, 0.0, 0.0), 1.0), ((3.0, -1.0, 0.4), -0.7), ((-2.0, 4.0, -1.0), 2.0)):
        expect = -v_b * ky * z[0] - abs(v_b) * kth * math.cos(z[2])
        assert _heading_gain(law, z, v_b, 0.3) == pytest.approx(expect, abs=1e-6)


def test_heading_gain_limit_is_the_60_deg_phase_margin_of_a_delayed_integrator():
    # Integrator G/s behind a delay T: crossover at G, phase margin pi/2 - G T.
    g = trk.heading_gain_limit(0.01, 0.006)
    assert math.pi / 2 - g * (0.005 + 0.006) == pytest.approx(math.pi / 3)
    assert trk.heading_gain_limit(0.0, 0.0) == math.inf


@pytest.mark.parametrize("kind", ["paper", "feedforward", "scheduled", "kanayama"])
def test_far_errors_are_seen_at_the_distance_where_the_heading_gain_meets_its_limit(kind):
    # Far away the heading gain of every law exceeds the limit; the error the law sees is
    # scaled so that the gain equals the limit (to the finite difference's 1e-6), its
    # direction kept. Near the path the law is untouched.
    limit = 40.0
    law = trk.make_controller(kind, heading_gain_max=limit)
    far = (5.0, -4.0, 0.3)
    assert abs(_heading_gain(law, far, 1.0, 0.0)) > limit
    seen = _heading_bounded(law, far, 1.0, 0.0)
    assert abs(_heading_gain(law, seen, 1.0, 0.0)) == pytest.approx(limit, abs=1e-6)
    assert seen[0] / far[0] == pytest.approx(seen[1] / far[1]) and 0 < seen[0] / far[0] < 1
    near = (0.05, -0.02, 0.01)
    assert _heading_bounded(law, near, 1.0, 0.0) == near
    assert _heading_bounded(trk.make_controller(kind), far, 1.0, 0.0) == far  # no limit

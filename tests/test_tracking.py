"""Tracking controllers: the paper's published gain, closed forms, limits and batches."""

import math

import numpy as np
import pytest

from twr import paper
from twr import tracking as trk
from twr.errors import ConfigError, DesignError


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

    from twr.kinematics import error_jacobians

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
    np.testing.assert_allclose(c.command(p, p, 0.7, -0.4), [0.7, -0.4], atol=1e-15)


def test_paper_law_ignores_reference_velocity():
    c = trk.make_controller("paper")
    p = np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(c.command(p, p, 0.7, -0.4), [1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize("kind", trk.KINDS)
def test_batch_equals_single(kind):
    c = trk.make_controller(kind)
    rng = np.random.default_rng(3)
    pa, pb = rng.uniform(-3, 3, (2, 16, 3))
    vb, wb = rng.uniform(-1.5, 1.5, (2, 16))
    batch = c.command(pa, pb, vb, wb)
    assert batch.shape == (16, 2)
    for i in range(16):
        np.testing.assert_allclose(c.command(pa[i], pb[i], vb[i], wb[i]), batch[i], atol=1e-12)


def test_limits_clip():
    c = trk.make_controller("paper", v_max=0.5, w_max=0.25)
    u = c.command([0, 0, 0], [10, 10, 1.0], 1.0, 0.0)
    assert abs(u[0]) == pytest.approx(0.5) and abs(u[1]) == pytest.approx(0.25)


def test_scheduled_at_standstill_is_finite_and_stabilizing():
    c = trk.make_controller("scheduled")
    u = c.command([0.0, 0.0, 0.0], [0.1, 0.2, 0.3], 0.0, 0.0)
    assert np.all(np.isfinite(u))
    with pytest.raises(DesignError):
        trk.lqr_gain(0.0, 0.0)  # the uncontrollable point itself is refused loudly


def test_scheduled_gain_equals_paper_gain_at_paper_point():
    c = trk.make_controller("scheduled")
    p, q = np.array([1.0, 1.0, 0.2]), np.array([1.1, 0.9, 0.3])
    ff = trk.make_controller("feedforward")
    np.testing.assert_allclose(c.command(p, q, 1.0, 0.0), ff.command(p, q, 1.0, 0.0), atol=1e-9)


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

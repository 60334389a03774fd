"""Kinematics against independent checks: finite differences and numerical integration."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twr.core import kinematics as kin


def test_wrap_angle_range_and_pi():
    # (-pi, pi]: +pi stays, -pi maps to +pi, and wrapping does not change the angle mod 2 pi.
    angles = np.linspace(-20, 20, 4001)
    wrapped = kin.wrap_angle(angles)
    assert np.all(wrapped > -np.pi) and np.all(wrapped <= np.pi)
    np.testing.assert_allclose(np.exp(1j * wrapped), np.exp(1j * angles), atol=1e-12)
    assert kin.wrap_angle(np.pi) == pytest.approx(np.pi)
    assert kin.wrap_angle(-np.pi) == pytest.approx(np.pi)


@pytest.mark.parametrize("w", [0.0, 0.7874, -2.5, 1e-9])
def test_exact_arc_matches_numerical_integration(w):
    # RK45 at rtol 1e-11 on eq. (2) is an independent integration; agreement to 1e-8 m
    # is well above its error and far below any effect we measure.
    p0 = np.array([1.0, -2.0, 0.3])
    v, dt = 1.3, 2.7
    sol = solve_ivp(lambda t, p: kin.unicycle_rates(p, v, w), (0, dt), p0, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(kin.unicycle_advance(p0, v, w, dt), sol.y[:, -1], atol=1e-8)


def test_body_error_at_90_degrees_is_eq_13():
    # Eq. (13): with psi_a = 90 deg, z = (y~, -x~, psi~).
    pa = np.array([1.0, 1.0, np.pi / 2])
    pb = np.array([1.3, 0.4, np.pi / 2 + 0.2])
    z = kin.body_error(pa, pb)
    np.testing.assert_allclose(z, [-0.6, -0.3, 0.2], atol=1e-12)


def test_body_error_equals_rotation_matrix_product():
    # Eq. (11) written as the matrix product R_AI (xi_b - xi_a); rounding only (1e-12).
    rng = np.random.default_rng(0)
    for pa, pb in zip(rng.uniform(-5, 5, (50, 3)), rng.uniform(-5, 5, (50, 3)), strict=True):
        z = kin.body_error(pa.tolist(), pb.tolist())
        diff = pb - pa
        diff[2] = kin.wrap_angle(diff[2])
        np.testing.assert_allclose(z, kin.rotation_ai(pa[2]) @ diff, atol=1e-12)
        assert abs(z[2]) <= np.pi


def test_error_dynamics_match_finite_difference_along_motion():
    # Move both robots along exact arcs with arbitrary (held) velocities and compare the
    # central difference of z(t) with f(z, u) of eq. (19). The difference is O(h^2) with
    # h = 1e-5 s and rates of order 1: a 1e-7 tolerance leaves a wide margin.
    rng = np.random.default_rng(1)
    for _ in range(20):
        pa = rng.uniform(-3, 3, 3)
        pb = pa + rng.uniform(-1, 1, 3)
        va, wa, vb, wb = rng.uniform(-2, 2, 4)
        h = 1e-5
        z_plus = kin.body_error(
            kin.unicycle_advance(pa, va, wa, h), kin.unicycle_advance(pb, vb, wb, h)
        )
        z_minus = kin.body_error(
            kin.unicycle_advance(pa, va, wa, -h), kin.unicycle_advance(pb, vb, wb, -h)
        )
        numeric = (np.array(z_plus) - np.array(z_minus)) / (2 * h)
        z = kin.body_error(pa, pb)
        np.testing.assert_allclose(kin.error_dynamics(z, [va, wa], vb, wb), numeric, atol=1e-7)


def test_jacobians_match_finite_difference_of_f():
    rng = np.random.default_rng(2)
    for _ in range(20):
        z = rng.uniform(-1, 1, 3)
        u = rng.uniform(-2, 2, 2)
        vb, wb = rng.uniform(-2, 2, 2)
        a, b = kin.error_jacobians(z, u, vb)
        h = 1e-6
        a_num = np.column_stack(
            [
                (
                    kin.error_dynamics(z + h * e, u, vb, wb)
                    - kin.error_dynamics(z - h * e, u, vb, wb)
                )
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        b_num = np.column_stack(
            [
                (
                    kin.error_dynamics(z, u + h * e, vb, wb)
                    - kin.error_dynamics(z, u - h * e, vb, wb)
                )
                / (2 * h)
                for e in np.eye(2)
            ]
        )
        # Central differences of smooth trigonometric terms: error ~h^2, far below 1e-8.
        np.testing.assert_allclose(a, a_num, atol=1e-8)
        np.testing.assert_allclose(b, b_num, atol=1e-8)


def test_jacobians_at_paper_point_are_printed_matrices():
    # The matrices printed under eq. (52).
    a, b = kin.error_jacobians(np.zeros(3), [1.0, 0.0], 1.0)
    np.testing.assert_array_equal(a, [[0, 0, 0], [0, 0, 1], [0, 0, 0]])
    np.testing.assert_array_equal(b, [[-1, 0], [0, 0], [0, -1]])


def test_jacobians_batch():
    z = np.zeros((4, 3))
    u = np.array([[1.0, 0.0], [0.5, 0.2], [0.0, 0.0], [2.0, -1.0]])
    a, b = kin.error_jacobians(z, u, u[:, 0])
    assert a.shape == (4, 3, 3) and b.shape == (4, 3, 2)
    for i in range(4):
        ai, bi = kin.error_jacobians(z[i], u[i], u[i, 0])
        np.testing.assert_array_equal(a[i], ai)
        np.testing.assert_array_equal(b[i], bi)

"""The reference trajectory against independent integration and geometry."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twr.core import kinematics as kin
from twr.core import reference as ref


def test_segments_match_numerical_integration_across_breakpoints():
    segs = (ref.Segment(1.5, 1.0, 0.0), ref.Segment(2.0, 0.8, 0.6), ref.Segment(1.0, -0.5, -1.2))
    r = ref.Reference((1.0, 2.0, 0.4), segs)

    def rates(t, p):
        return kin.unicycle_rates(p, *r.velocity(t))

    # Integrate each segment separately so RK45 never straddles a velocity jump.
    p = np.array([1.0, 2.0, 0.4])
    t0 = 0.0
    for seg in segs:
        sol = solve_ivp(rates, (t0, t0 + seg.duration - 1e-12), p, rtol=1e-11, atol=1e-12)
        p = sol.y[:, -1]
        t0 += seg.duration
    expected = p
    got = r.posture(4.5 - 1e-12)
    np.testing.assert_allclose(got[:2], expected[:2], atol=1e-7)
    assert math.isclose(kin.wrap_angle(got[2] - expected[2]), 0.0, abs_tol=1e-7)
    # Past the last segment, the last holds.
    assert r.velocity(100.0) == (-0.5, -1.2)


def test_circle_closes_and_has_the_radius():
    segs = ref.circle_segments(v=0.9, radius=1.27)
    r = ref.Reference((0.0, 0.0, 0.0), segs)
    t = np.linspace(0, segs[0].duration, 50)
    pts = np.array([r.posture(x) for x in t])
    centre = np.array([0.0, 1.27])  # a left turn from heading 0 curves toward +y
    np.testing.assert_allclose(np.hypot(*(pts[:, :2] - centre).T), 1.27, atol=1e-12)
    np.testing.assert_allclose(pts[-1], [0.0, 0.0, 0.0], atol=1e-9)


def test_figure8_is_periodic_and_crosses_at_start():
    r = ref.Reference((2.0, -1.0, 0.5), ref.figure8_segments(v=0.8, radius=1.5), periodic=True)
    for cycles in (1, 2, 3):
        np.testing.assert_allclose(r.posture(cycles * r.period), [2.0, -1.0, 0.5], atol=1e-9)
    # Half-way the robot is back at the start, now turning the other way.
    np.testing.assert_allclose(r.posture(r.period / 2), [2.0, -1.0, 0.5], atol=1e-9)
    assert r.velocity(0.1)[1] > 0 > r.velocity(r.period / 2 + 0.1)[1]
    # The point a quarter period in is the far side of the left lobe: 2 r from the start.
    far = r.posture(r.period / 4)
    assert math.isclose(math.hypot(far[0] - 2.0, far[1] + 1.0), 3.0, rel_tol=1e-9)


def test_a_speed_ramp_on_a_line_is_the_closed_form_of_constant_acceleration():
    # x = v0 t + a t^2 / 2, the distance's integral v0 t^2 / 2 + a t^3 / 6; past the ramp
    # the end speed holds. Rounding only: 1e-12.
    r = ref.Reference((0.0, 0.0, 0.0), (ref.Segment(2.0, 0.5, 0.0, v_end=1.5),))
    for t in (0.0, 0.7, 2.0):
        a = 0.5
        assert r.state(t)[0] == pytest.approx(0.5 * t + 0.5 * a * t * t, abs=1e-12)
        assert r.velocity(t) == pytest.approx((0.5 + a * t, 0.0), abs=1e-12)
        assert r.acceleration(t) == a
        d, e = r.distance(t)
        assert d == pytest.approx(0.5 * t + a * t * t / 2, abs=1e-12)
        assert e == pytest.approx(0.5 * t * t / 2 + a * t**3 / 6, abs=1e-12)
    assert r.velocity(5.0) == (1.5, 0.0) and r.acceleration(5.0) == 0.0
    assert r.state(5.0)[0] == pytest.approx(2.0 + 1.5 * 3.0, abs=1e-12)


@pytest.mark.parametrize("w", [0.8, -1.3, 2e-5, 0.0])
def test_a_speed_ramp_in_a_turn_matches_numerical_integration(w):
    # Independent integration of eq. (3) at v = v0 + a t, w constant, through a ramp
    # that crosses zero speed; 1e-8 m is RK45's tolerance here. w = 2e-5 rad/s takes the
    # series branch of the closed form.
    seg = ref.Segment(3.0, -0.4, w, v_end=1.1)
    r = ref.Reference((1.0, -2.0, 0.3), (seg,))

    def rates(t, p):
        return kin.unicycle_rates(p, -0.4 + seg.accel * t, w)

    sol = solve_ivp(rates, (0.0, 3.0), [1.0, -2.0, 0.3], rtol=1e-12, atol=1e-12, dense_output=True)
    for t in (0.5, 1.7, 3.0):
        got = r.state(t)
        np.testing.assert_allclose(got[:2], sol.sol(t)[:2], atol=1e-8)
        assert math.isclose(kin.wrap_angle(got[2] - sol.sol(t)[2]), 0.0, abs_tol=1e-9)


def test_pieces_cover_the_run_and_hold_the_last_speed():
    r = ref.Reference((0.0, 0.0, 0.0), (ref.Segment(1.0, 0.0, 0.0, v_end=1.0),))
    pieces = r.pieces(4.0)
    assert [t for t, _ in pieces] == [0.0, 1.0]
    assert pieces[1][1] == ref.Segment(3.0, 1.0, 0.0)

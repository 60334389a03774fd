"""Waypoint paths and sampled trajectories against their closed forms."""

import math

import numpy as np
import pytest

from twr.core import reference as ref
from twr.core.kinematics import wrap_angle
from twr.core.reference.sampled import SampledTrajectory


def _square(radius=0.0, speed=0.3, accel=0.5, turn_rate=0.5):
    pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
    start, segs = ref.waypoint_segments(
        pts, speed=speed, corner_radius=radius, accel=accel, turn_rate=turn_rate
    )
    return ref.Reference(start, segs), segs


def test_a_square_turned_on_the_spot_takes_the_closed_form_time_and_closes():
    # Each 1 m side: up to 0.3 m/s at 0.5 m/s^2 (0.6 s, 0.09 m), 0.82 m at 0.3 m/s, down
    # again; each corner a quarter turn at 0.5 rad/s (pi s). Four sides, three corners.
    r, segs = _square()
    side = 2 * 0.6 + 0.82 / 0.3
    total = sum(s.duration for s in segs)
    assert total == pytest.approx(4 * side + 3 * math.pi, rel=1e-12)
    x, y, psi, v, w = r.state(total)
    assert (x, y) == pytest.approx((0.0, 0.0), abs=1e-12) and v == 0.0 and w == 0.0
    assert wrap_angle(psi - 1.5 * math.pi) == pytest.approx(0.0, abs=1e-12)
    # At rest and turning at each corner: the first corner is at (1, 0), facing +x then +y.
    t_corner = side + 0.5 * math.pi
    x, y, psi, v, w = r.state(t_corner)
    assert (x, y, v, w) == pytest.approx((1.0, 0.0, 0.0, 0.5), abs=1e-12)
    assert psi == pytest.approx(math.pi / 4, abs=1e-12)


def test_a_rounded_corner_is_an_arc_of_the_radius_about_its_centre():
    # A rectangle 2 m x 1 m with 0.3 m corners at 0.8 m/s: the first corner's arc is
    # centred at (2 - 0.3, 0.3); on it the yaw rate is v / r.
    pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
    start, segs = ref.waypoint_segments(pts, speed=0.8, corner_radius=0.3, accel=0.5, turn_rate=1)
    r = ref.Reference(start, segs)
    t = 0.0
    for s in segs:
        if s.w != 0.0:
            break
        t += s.duration
    centre = np.array([1.7, 0.3])
    for tau in np.linspace(0.0, s.duration, 7)[:-1]:  # the arc's own times
        x, y, _, v, w = r.state(t + tau)
        assert math.hypot(x - centre[0], y - centre[1]) == pytest.approx(0.3, abs=1e-12)
        assert w == pytest.approx(v / 0.3, rel=1e-12) and v == pytest.approx(0.8)
    total = sum(s.duration for s in segs)
    assert r.state(total)[:2] == pytest.approx((0.0, 0.0), abs=1e-12)
    assert max(abs(s.accel) for s in segs) == pytest.approx(0.5, rel=1e-12)


def test_waypoints_that_cannot_be_driven_name_the_waypoint():
    with pytest.raises(ValueError, match="waypoint 1 repeats waypoint 0"):
        ref.waypoint_segments([[0, 0], [0, 0]], speed=1, corner_radius=0, accel=1, turn_rate=1)
    with pytest.raises(ValueError, match="does not fit between waypoints 0 and 1"):
        ref.waypoint_segments(
            [[0, 0], [0.1, 0], [0.1, 1]], speed=1, corner_radius=0.5, accel=1, turn_rate=1
        )
    with pytest.raises(ValueError, match="waypoint 1 turns back on itself"):
        ref.waypoint_segments(
            [[0, 0], [1, 0], [0, 0]], speed=1, corner_radius=0.2, accel=1, turn_rate=1
        )


def _sampled_circle(radius=1.5, v=1.0, rate=50.0, seconds=20.0, backwards=False):
    t = np.arange(0.0, seconds, 1.0 / rate)
    phase = v * t / radius
    x, y = radius * np.sin(phase), radius * (1.0 - np.cos(phase))
    psi = phase
    if backwards:  # the same positions in reverse order, facing as when driven forwards
        x, y, psi = x[::-1].copy(), y[::-1].copy(), phase[::-1].copy()
    return t, x, y, psi


def test_the_spline_of_a_sampled_circle_has_its_speed_and_yaw_rate():
    # A circle of 1.5 m at 1 m/s sampled at 50 Hz: the interpolating cubic's derivatives
    # err by O(h^3) in the speed and O(h^2) in the curvature (h = 2 cm of arc): 1e-8 m/s,
    # and 1e-5 rad/s inside; the not-a-knot ends' yaw rate errs about ten times more,
    # within 1e-4 rad/s.
    t, x, y, _ = _sampled_circle()
    s = SampledTrajectory(t, x, y)
    for tt in np.linspace(0.0, t[-1], 97):
        _, _, psi, v, w = s.state(tt)
        inside = 0.2 < tt < t[-1] - 0.2
        assert v == pytest.approx(1.0, abs=1e-8)
        assert w == pytest.approx(1.0 / 1.5, abs=1e-5 if inside else 1e-4)
        assert wrap_angle(psi - tt / 1.5) == pytest.approx(0.0, abs=1e-7 if inside else 1e-6)
    d, e = s.distance(10.0)
    assert d == pytest.approx(10.0, abs=1e-7) and e == pytest.approx(50.0, abs=1e-6)


def test_a_heading_column_makes_a_reversing_trajectory_drive_backwards():
    # The same circle driven backwards: headings point against the motion, v < 0.
    t, x, y, psi = _sampled_circle(backwards=True)
    s = SampledTrajectory(t, x, y, psi=psi)
    for tt in np.linspace(1.0, t[-1] - 1.0, 11):
        assert s.velocity(tt)[0] == pytest.approx(-1.0, abs=1e-6)


def test_past_the_last_sample_its_speed_and_yaw_rate_hold():
    t, x, y, _ = _sampled_circle(seconds=5.0)
    s = SampledTrajectory(t, x, y)
    end = s.state(s.period)
    later = s.state(s.period + 1.0)
    assert later[3:] == pytest.approx(end[3:], abs=1e-12)
    # On the circle still, within the end's yaw-rate error (1e-4 rad/s) over 1 s.
    assert math.hypot(later[0] - 0.0, later[1] - 1.5) == pytest.approx(1.5, abs=2e-4)

"""The reference kinds of [reference] against closed forms: ramps, waypoint lines, the
steps a plan reads, and the feasibility check on pieces."""

import math
import warnings

import numpy as np
import pytest

import twr
from twr import config as sc
from twr.control.feasibility import reference_violations
from twr.control.limits import CommandLimits
from twr.core import reference as ref
from twr.core.errors import ConfigError


def _reference(**table):
    return sc.from_dict({"reference": table}).reference


def test_a_ramp_segment_is_constant_acceleration_on_a_line():
    # v = v0 + a t, x = v0 t + a t^2 / 2 (a = 0.4 m/s^2), then the end speed holds.
    r = _reference(start=[1.0, 2.0, 0.0], segments=[{"duration": 3.0, "v": 0.3, "v_end": 1.5}])
    reference = r.build()
    for t in (0.0, 0.7, 3.0):
        x, y, psi, v, w = reference.state(t)
        assert (x, y, v, w) == pytest.approx((1.0 + 0.3 * t + 0.2 * t * t, 2.0, 0.3 + 0.4 * t, 0.0))
        assert reference.acceleration(t + 1e-9 if t < 3.0 else t - 1e-9) == pytest.approx(0.4)
    x, _, _, v, _ = reference.state(5.0)
    assert (x, v) == pytest.approx((1.0 + 0.9 + 1.8 + 3.0, 1.5)) and reference.acceleration(
        5.0
    ) == 0.0
    doc = sc.to_dict(sc.from_dict({"reference": {"segments": [{"v": 0.3, "v_end": 1.5}]}}))
    assert doc["reference"]["segments"][0]["v_end"] == 1.5


def test_two_waypoints_are_the_trapezoid_from_rest_to_rest():
    # 2 m at 0.8 m/s, ramps of 0.5 m/s^2: 1.6 s and 0.64 m each way, 0.72 m at cruise in
    # 0.9 s, after a 1 s wait; heading along the leg (+y).
    r = _reference(waypoints=[[0.0, 0.0], [0.0, 2.0]], speed=0.8, accel=0.5, wait=1.0)
    assert r.start == pytest.approx((0.0, 0.0, math.pi / 2))
    reference = r.build()
    ends = [1.0, 2.6, 3.5, 5.1]
    assert sum(s.duration for s in r.segments) == pytest.approx(ends[-1])
    for t, y, v in [(1.0, 0.0, 0.0), (1.8, 0.16, 0.4), (3.0, 0.64 + 0.32, 0.8),
                    (4.3, 2.0 - 0.16, 0.4), (6.0, 2.0, 0.0)]:  # fmt: skip
        x_b, y_b, psi, v_b, _ = reference.state(t)
        assert (x_b, y_b, v_b) == pytest.approx((0.0, y, v), abs=1e-12)
    # A leg too short for the cruise speed peaks where the ramps meet: sqrt(a L).
    short = _reference(waypoints=[[0.0, 0.0], [0.5, 0.0]], speed=0.8, accel=0.5).build()
    assert short.state(1.0)[3] == pytest.approx(math.sqrt(0.25))


def test_a_bad_waypoint_path_names_its_field():
    with pytest.raises(ConfigError, match=r"^reference\.waypoints: waypoint 2 repeats"):
        _reference(waypoints=[[0, 0], [1, 0], [1, 0]])
    with pytest.raises(ConfigError, match=r"^reference\.waypoints: corner_radius 2 m"):
        _reference(waypoints=[[0, 0], [1, 0], [1, 1]], corner_radius=2.0)
    with pytest.raises(ConfigError, match=r"^reference\.waypoints"):
        _reference(waypoints=[[0, 0]])
    with pytest.raises(ConfigError, match=r"^reference\.corner_radius: is a key of waypoints"):
        _reference(corner_radius=0.3)


def _periodic():
    return ref.Reference((0.0, 0.0, 0.0), [
        ref.Segment(1.0, 0.5, 0.0, v_end=1.0), ref.Segment(2.0, 1.2, 0.0, v_end=0.2),
        ref.Segment(1.0, 0.3, 0.0, v_end=1.0),  # into the first again: a 0.5 m/s step
    ], periodic=True)  # fmt: skip


@pytest.mark.parametrize("periodic", [False, True])
def test_the_steps_are_where_velocity_and_acceleration_jump(periodic):
    # Independently of how they are stored: the jumps of velocity() and acceleration()
    # across each instant, read 1e-9 s either side (the pieces are linear, so the only
    # difference at that scale is the jump, to 1e-8).
    r = _periodic()
    if not periodic:
        r = ref.Reference(r.start, r.segments)
    eps = 1e-9
    grid = np.round(np.arange(0.0, 9.0, 0.5), 12)
    speed = {t: r.velocity(t + eps)[0] - r.velocity(t - eps)[0] for t in grid if t > 0}
    accel = {t: r.acceleration(t + eps) - r.acceleration(t - eps) for t in grid}
    accel[0.0] = r.acceleration(eps)  # from none before the start
    steps = dict(r.speed_steps(0.0, 9.0))
    times, changes = r.acceleration_steps(0.0, 9.0)
    for t in grid:
        assert steps.get(t, 0.0) == pytest.approx(speed.get(t, 0.0), abs=1e-8), t
        found = dict(zip(times.tolist(), changes.tolist(), strict=True)).get(t, 0.0)
        assert found == pytest.approx(accel[t], abs=1e-8), t
    assert r.largest_speed_step() == pytest.approx(0.2 if not periodic else 0.5)


def test_a_sampled_trajectorys_acceleration_steps_add_up_to_its_pieces():
    # The sum of the steps up to a time is the acceleration of the piece there.
    t = np.linspace(0.0, 4.0, 41)
    sampled = ref.SampledTrajectory(t, 0.5 * t + 0.1 * t**2, np.sin(t))
    times, changes = sampled.acceleration_steps(-1.0, 10.0)
    for start, seg in sampled.pieces(4.0)[::7]:
        assert np.sum(changes[times <= start]) == pytest.approx(seg.accel, abs=1e-9)
    assert np.sum(changes) == pytest.approx(0.0, abs=1e-9)  # none again after the end
    assert sampled.speed_steps(-1.0, 10.0) == [] and sampled.largest_speed_step() == 0.0


_LIMITS = CommandLimits(
    v_max=2.0, w_max=3.0, accel_max=1.0, braking_accel=0.5, lateral_accel_max=2.0,
    yaw_accel_max=200.0,
)  # fmt: skip


def test_feasibility_reads_ramps_and_steps():
    r = ref.Reference((0.0, 0.0, 0.0), [
        ref.Segment(1.0, 0.0, 0.0, v_end=1.5),  # 1.5 m/s^2 beyond the 1 m/s^2
        ref.Segment(0.5, 1.5, 0.0),
        ref.Segment(2.0, 0.5, 0.0),  # a 1 m/s step needs 1 s, the segment lasts 2 s: fine
        ref.Segment(0.5, 1.5, 0.0),  # a 1 m/s step in 0.5 s: too fast
        ref.Segment(1.0, 1.5, 0.0, v_end=2.5),  # beyond v_max at its end, and held so
    ])  # fmt: skip
    found = reference_violations(r, 6.0, _LIMITS)
    assert found[0].startswith("at 0 s: an acceleration of 1.5 m/s^2")
    assert found[1].startswith("at 3.5 s: a speed change of 1 m/s needs 1 s")
    assert found[2].startswith("from 4 s to 6 s: speed 2.5 m/s beyond v_max")
    assert len(found) == 3


def test_a_sampled_stretch_beyond_a_limit_is_one_line():
    # A circle of 0.5 m at 1.2 m/s on a 0.1 s grid: 2.4 rad/s, 2.88 m/s^2 lateral, beyond
    # the rollover limit throughout: one line from its first piece to the end.
    t = np.arange(0.0, 3.0 + 1e-9, 0.1)
    sampled = ref.SampledTrajectory(t, 0.5 * np.sin(2.4 * t), 0.5 * (1 - np.cos(2.4 * t)))
    found = reference_violations(sampled, 3.0, _LIMITS)
    assert len(found) == 1 and found[0].startswith("from 0 s to 3 s: lateral acceleration")


def test_every_shipped_reference_is_feasible_on_the_balancing_robot():
    for name in ("square", "rectangle", "figure8-csv", "sine-speed"):
        scenario = twr.load_scenario(name).replace(duration=1.0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a feasible reference warns of nothing
            plant = twr.make_plant("mujoco", scenario)
            full = twr.load_scenario(name)
            assert reference_violations(full.reference.build(), full.duration, plant.limits) == []

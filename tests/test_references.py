"""References users give: reversals, stops, speed steps, and honest verdicts on them."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import quad

import twr
from twr import config as sc
from twr.core.errors import TwrWarning
from twr.core.reference import Reference, Segment


def _scenario(name: str, **controller) -> sc.Scenario:
    return twr.load_scenario(name).with_controller(**controller)


def _heading_after_convergence(result) -> float:
    """Returns the largest heading error, deg, once the position error first fell below 5 cm."""
    pos = np.hypot(result.log["e_x"], result.log["e_y"])
    first = int(np.argmax(pos < 0.05))
    return float(np.max(np.abs(np.degrees(result.log["e_psi"][first:]))))


@pytest.mark.parametrize("kind", ["feedforward", "scheduled", "kanayama", "preview"])
@pytest.mark.parametrize("plant", ["kinematic", "mujoco"])
def test_a_reversal_is_tracked_without_turning_round(kind, plant):
    # Driving backwards flips the sign of the lateral error dynamics; a gain designed for
    # forward driving turns the robot round (180 deg of heading error, the robot
    # alongside its reference). The direction-aware laws keep the heading: 45 deg is
    # the bound of a robot that never turned round, and the robot ends on the
    # reference: 2 cm (the balancing robot's residual after 35 s backwards is 1e-4 m),
    # 5 cm for Kanayama's law, whose K_x = 10 1/s limit-cycles by 4 cm on this robot.
    result = twr.simulate(_scenario("reversal", kind=kind), plant=plant)
    assert not result.fell and not result.metrics["tracking_lost"]
    assert _heading_after_convergence(result) <= 45.0
    bound = 0.05 if kind == "kanayama" else 0.02
    assert result.metrics["final_position_error_m"] <= bound


def test_preview_beats_feedforward_on_stop_and_go():
    # Without preview the balancing robot answers the stop late and overshoots it by
    # its braking distance plus its lean delay (0.6 m); knowing the stop is coming, it
    # brakes early. The bound a robot with acceleration a can reach is dv^2 / (8 a):
    # 0.058 m at the lean limit of 1.38 m/s^2; the law's window spreads the stop
    # over more than the lean limit needs, so its error is a little above that.
    ff = twr.simulate(_scenario("stop-go", kind="feedforward")).metrics
    pv = twr.simulate(_scenario("stop-go", kind="preview")).metrics
    assert not pv["fell"]
    assert pv["max_position_error_m"] < 0.5 * ff["max_position_error_m"]
    assert pv["max_position_error_m"] > 0.8**2 / (8 * 1.38)  # nothing beats physics


def test_preview_is_feedforward_on_the_kinematic_plant():
    # The unicycle has no lag and no acceleration limit: preview has nothing to plan.
    for name in ("stop-go", "speed-steps", "paper-1"):
        ff = twr.simulate(_scenario(name, kind="feedforward"), plant="kinematic").log
        pv = twr.simulate(_scenario(name, kind="preview"), plant="kinematic").log
        np.testing.assert_allclose(pv["e_x"], ff["e_x"], atol=1e-12)


def test_distance_is_the_integral_of_the_speed():
    # Closed forms of the signed distance and its integral against quadrature, through
    # a periodic reference's later cycles and before its start (the first speed held).
    ref = Reference((0, 0, 0), [Segment(2.0, 1.0, 0.3), Segment(1.5, -0.5, 0.0)], periodic=True)
    for t in (-0.7, 0.5, 2.5, 3.4, 9.3, 17.2):
        lo, hi = min(0.0, t), max(0.0, t)
        sign = 1.0 if t >= 0 else -1.0
        edges = [k * 1.75 + x for k in range(11) for x in (0.0, 2.0) if lo < k * 1.75 + x < hi]
        kw = {"limit": 200, "points": edges or None}
        v = quad(lambda s: ref.velocity(s)[0] if s >= 0 else 1.0, lo, hi, **kw)[0]
        e = quad(lambda s: ref.distance(s)[0], lo, hi, **kw)[0]
        d, integral = ref.distance(t)
        assert d == pytest.approx(sign * v, abs=1e-7)
        assert integral == pytest.approx(sign * e, abs=1e-5)


def _straight(v: float, w: float = 0.0, duration: float = 4.0) -> sc.Scenario:
    doc = sc.to_dict(twr.load_scenario("paper-1"))
    doc["duration"] = duration
    doc["reference"] = {
        "start": [0.0, 0.0, 0.0],
        "segments": [{"duration": duration, "v": v, "w": w}],
    }
    doc["robot"]["start"], doc["robot"]["speed"] = [0.0, 0.0, 0.0], 0.0
    return sc.from_dict(doc)


@pytest.mark.parametrize(
    ("v", "w", "limit"),
    [(3.0, 0.0, "v_max"), (1.0, 3.0, "rollover"), (0.5, 3.5, "w_max")],
)
def test_an_infeasible_reference_is_flagged_with_its_limit(v, w, limit):
    with pytest.warns(TwrWarning, match=limit):
        result = twr.simulate(_straight(v, w, duration=1.0))
    assert result.metrics["reference_feasible"] is False


def test_a_speed_change_faster_than_the_lean_allows_is_infeasible():
    # 0 -> 2 m/s needs 1.45 s at g tan(8 deg) = 1.38 m/s^2; a 1 s segment cannot hold it.
    doc = sc.to_dict(_straight(0.0))
    doc["reference"]["segments"] = [
        {"duration": 1.0, "v": 0.0, "w": 0.0},
        {"duration": 1.0, "v": 2.0, "w": 0.0},
        {"duration": 1.0, "v": 0.0, "w": 0.0},
    ]
    with pytest.warns(TwrWarning, match="lean-limited"):
        m = twr.simulate(sc.from_dict(doc)).metrics
    assert not m["reference_feasible"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a feasible reference warns of nothing
        assert twr.simulate(_scenario("stop-go")).metrics["reference_feasible"]


def test_a_reference_out_of_reach_is_lost():
    # At 3 m/s from a standing start on the reference the robot, held to 2 m/s, is lost
    # once the error passes twice the start's (0) plus 1 m for good: near 1/3 s (the
    # reference's own 3 m/s; a little earlier, as the balancing robot first rolls back),
    # and before 1 s.
    with pytest.warns(TwrWarning):
        m = twr.simulate(_straight(3.0, duration=6.0)).metrics
    assert m["tracking_lost"] and 0.25 <= m["tracking_lost_time_s"] < 1.0
    assert not twr.simulate(_scenario("paper-2")).metrics["tracking_lost"]  # large but closing


def test_the_kinematic_plant_says_which_tables_it_ignores():
    doc = sc.to_dict(twr.load_scenario("paper-1"))
    doc["duration"] = 0.5
    doc["ground"] = {"slope_deg": 3.0}
    doc["push"] = [{"force_n": 5.0}]
    with pytest.warns(TwrWarning, match=r"\[\[push\]\], \[ground\]"):
        twr.simulate(sc.from_dict(doc), plant="kinematic")


@pytest.mark.parametrize("kind", ["feedforward", "scheduled", "kanayama", "preview"])
def test_a_slow_tight_circle_is_tracked_on_the_balancing_robot(kind):
    # 0.3 m/s on a 0.5 m radius (w = -0.6 rad/s), TWR-A at rest 0.36 m off. The speed
    # follows its command 0.45 s late, the yaw rate in 6 ms: a law that corrects the
    # lateral error through the speed (the LQR designed at the turn rate too) grew 1-3 m
    # oscillations here and never settled (measured: RMS 1.4 m, final 1.3 m). Every law
    # settles within the run: 5 cm at the end is the metrics' settling band.
    doc = sc.to_dict(twr.load_scenario("paper-1"))
    doc["reference"] = {
        "start": [0.0, 0.0, 0.0],
        "segments": [{"duration": 20.0, "v": 0.3, "w": -0.6}],
    }
    doc["robot"].update(start=[-0.3, 0.2, 0.0], speed=0.0)
    doc["controller"]["kind"] = kind
    metrics = twr.simulate(sc.from_dict(doc)).metrics
    assert not metrics["fell"]
    assert metrics["final_position_error_m"] < 0.05
    assert metrics["rms_position_error_m"] < 0.2  # the start's 0.36 m, caught up once


@pytest.mark.parametrize(
    ("name", "kind", "goal"),
    [("reversal-turn", "feedforward", 0.50), ("speed-steps", "preview", 0.37)],
)
def test_a_speed_change_is_led_by_the_lean(name, kind, goal):
    # A speed change is a catch-up at the lean-limited acceleration, and what decides it
    # is how soon the robot leans. With the shaper's acceleration reference the inner
    # loop leans as a long ramp begins, and the RMS errors meet the goals of
    # BENCHMARKS.md (0.50 m and 0.37 m). Without it (ramp_time = inf) the lean waits for
    # a speed error to build: more than 15 % more RMS error (measured 0.58 against
    # 0.35 m, and 0.39 against 0.32 m).
    from twr.sim.run import make_plant

    scenario = _scenario(name, kind=kind)
    plant = make_plant("mujoco", scenario)
    led = twr.simulate(scenario, plant=plant).metrics
    plant = make_plant("mujoco", scenario)
    plant.shaper.ramp_time = float("inf")
    late = twr.simulate(scenario, plant=plant).metrics
    assert not led["fell"] and not led["tracking_lost"]
    assert led["rms_position_error_m"] <= goal
    assert led["rms_position_error_m"] < late["rms_position_error_m"] / 1.15
    assert led["final_position_error_m"] < 0.02

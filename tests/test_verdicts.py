"""A run's verdict is never kinder than the truth: TRACKING, NOT CONVERGED, LOST or FELL."""

import math
import warnings

import pytest

import twr
from twr.control.reach import reach_distance
from twr.core.errors import TwrWarning
from twr.sim import metrics as met


def _chase(gap: float, v_ref: float, duration: float = 20.0) -> twr.Scenario:
    """TWR-B drives straight along +x at ``v_ref`` m/s; TWR-A starts ``gap`` m behind, at rest."""
    return twr.Scenario(
        name="chase",
        duration=duration,
        reference={"start": (0.0, 0.0, 0.0), "segments": [{"duration": 1.0, "v": v_ref}]},
        robot={"start": (-gap, 0.0, 0.0), "speed": 0.0},
        controller={"kind": "feedforward"},
    )


def _run(scenario, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = twr.simulate(scenario, **kw)
    return result, [str(w.message) for w in caught if issubclass(w.category, TwrWarning)]


def test_a_reference_never_caught_up_is_not_converged_and_warned_up_front():
    # 10 m behind a reference at 1.95 m/s with v_max = 2 m/s: closing at 0.05 m/s at
    # best, the gap needs 200 s; in 20 s it cannot close. Neither lost (the error stays
    # within twice the start's plus 1 m) nor tracking: NOT CONVERGED, and said before.
    result, said = _run(_chase(10.0, 1.95), plant="kinematic")
    m = result.metrics
    assert m["verdict"] == "NOT CONVERGED" and not m["converged"]
    assert not m["fell"] and not m["tracking_lost"] and m["final_position_error_m"] > 5.0
    assert any(line.startswith("reference out of reach") for line in said), said


def test_a_reachable_reference_is_not_warned_and_tracks():
    # 1 m behind at 1 m/s: the kinematic robot at 2 m/s closes it in about 1 s.
    result, said = _run(_chase(1.0, 1.0), plant="kinematic")
    assert result.metrics["verdict"] == "TRACKING" and result.metrics["converged"]
    assert not any("out of reach" in line for line in said), said


def test_the_reach_bound_is_the_kinematics_of_a_limited_robot():
    # Closed form: from 0.5 m/s at 1 m/s^2 up to 2 m/s takes 1.5 s and 1.875 m; then 2 m/s.
    assert reach_distance(1.0, 0.5, 2.0, 1.0) == pytest.approx(0.5 + 0.5)
    assert reach_distance(1.5, 0.5, 2.0, 1.0) == pytest.approx(0.75 + 1.125)
    assert reach_distance(3.5, 0.5, 2.0, 1.0) == pytest.approx(1.875 + 4.0)
    assert reach_distance(2.0, 1.0, 2.0, math.inf) == pytest.approx(4.0)


def test_the_reach_warning_is_never_false():
    # Just reachable: TWR-B at 1.5 m/s, 8 m ahead, 20 s. At v_max the gap closes at
    # 0.5 m/s, in 16 s: reachable, so no warning (the kinematic robot then tracks).
    result, said = _run(_chase(8.0, 1.5), plant="kinematic")
    assert not any("out of reach" in line for line in said), said
    assert result.metrics["verdict"] == "TRACKING"


def test_a_lost_run_says_lost():
    # A reference at 3 m/s runs away from a robot limited to 2 m/s: lost for good.
    result, said = _run(_chase(0.0, 3.0, duration=10.0), plant="kinematic")
    assert result.metrics["verdict"] == "LOST" and result.metrics["tracking_lost"]
    assert any("infeasible" in line for line in said), said


def test_a_fall_outranks_every_other_verdict():
    assert met.verdict(fell=True, lost=True, settled=True) == "FELL"
    assert met.verdict(fell=False, lost=True, settled=True) == "LOST"
    assert met.verdict(fell=False, lost=False, settled=False) == "NOT CONVERGED"
    assert met.verdict(fell=False, lost=False, settled=True) == "TRACKING"


def test_a_pushed_over_robot_fell():
    # 400 N for 0.1 s (40 N s) is far beyond what the robot survives (about 11 N s).
    scenario = twr.load_scenario("paper-1").replace(
        duration=3.0, pushes=({"force_n": 400.0, "start_s": 1.0, "duration_s": 0.1},)
    )
    result, _ = _run(scenario)
    assert result.metrics["verdict"] == "FELL" and result.fell

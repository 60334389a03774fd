"""Closed-loop tracking on the balancing robot, against the kinematic oracle."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from twr import config as sc
from twr.sim.run import simulate


@pytest.fixture(scope="module")
def runs():
    """The built-in runs used below, each simulated once on each plant that needs it."""
    cases = {
        ("paper-1", "feedforward", "mujoco"),
        ("paper-1", "paper", "mujoco"),
        ("paper-1", "paper", "kinematic"),
        ("paper-2", "feedforward", "mujoco"),
        ("figure8", "feedforward", "mujoco"),
    }
    return {
        case: simulate(sc.BUILTIN[case[0]][1].with_controller(kind=case[1]), plant=case[2]).metrics
        for case in cases
    }


def test_paper_1_feedforward_tracks_tightly(runs):
    # The required bounds: with feedforward the only error is the inner loop's lag in the turn.
    m = runs[("paper-1", "feedforward", "mujoco")]
    assert not m["fell"]
    assert m["max_position_error_m"] <= 0.02
    assert m["max_heading_error_deg"] <= 1.5


def test_paper_1_published_law_and_cost_of_balancing(runs):
    m = runs[("paper-1", "paper", "mujoco")]
    k = runs[("paper-1", "paper", "kinematic")]
    assert not m["fell"]
    assert m["max_position_error_m"] <= 0.06 and m["max_heading_error_deg"] <= 5.0
    # Balancing costs something: the robot must lean before it can turn or speed up, so
    # it trails the ideal unicycle that executes the same law exactly.
    assert m["max_position_error_m"] > k["max_position_error_m"]
    assert m["rms_position_error_m"] > k["rms_position_error_m"]


def test_paper_2_feedforward_catches_up(runs):
    m = runs[("paper-2", "feedforward", "mujoco")]
    assert not m["fell"]
    assert m["final_position_error_m"] <= 0.01
    assert m["settling_time_s"] is not None and m["settling_time_s"] <= 15.0
    assert m["max_pitch_deg"] <= 35.0


def test_figure8_rms(runs):
    m = runs[("figure8", "feedforward", "mujoco")]
    assert not m["fell"] and m["rms_position_error_m"] <= 0.02


@pytest.mark.parametrize("kind", ["scheduled", "kanayama"])
def test_every_controller_runs_on_the_balancing_robot(kind):
    # Not a performance bound: each law closes the loop on this plant without a fall.
    m = simulate(sc.BUILTIN["paper-1"][1].with_controller(kind=kind), plant="mujoco").metrics
    assert not m["fell"]
    assert m["max_position_error_m"] < 0.2


def test_provoked_fall_is_reported_with_outputs(tmp_path):
    # Motors of 0.05 N m cannot hold a 4.8 kg robot asked to catch up 6 m: it must fall.
    (tmp_path / "weak.toml").write_text(
        'name = "weak"\nduration = 10.0\n[robot]\nstart = [-5.0, 2.0, 90.0]\ntorque_limit = 0.05\n'
        '[controller]\nkind = "feedforward"\n'
    )
    out = {k: tmp_path / f"o.{k}" for k in ("json", "csv", "png")}
    proc = subprocess.run(
        [sys.executable, "-m", "twr", "run", str(tmp_path / "weak.toml"), "--metrics",
         str(out["json"]), "--log", str(out["csv"]), "--plot", str(out["png"])],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    m = json.loads(out["json"].read_text())
    assert m["fell"] is True and 0 < m["fall_time_s"] < 10.0
    assert m["duration_s"] == pytest.approx(m["fall_time_s"], abs=1e-9)  # the time actually run
    assert out["csv"].stat().st_size > 0 and out["png"].stat().st_size > 0


def test_inf_limit_refused_on_mujoco():
    from twr.core.errors import ConfigError

    s = sc.BUILTIN["paper-1"][1].with_controller(v_max=float("inf"))
    with pytest.raises(ConfigError, match="controller.v_max"):
        simulate(s, plant="mujoco")


def test_pose_noise_reaches_the_law_but_not_the_log():
    # With 5 mm / 0.25 deg of pose noise the law's commands change, yet the log holds the
    # true path: its second difference over 10 ms is bounded by the robot's acceleration
    # (a few m/s^2 -> ~1e-4 m); logged noise of 5 mm would give ~1e-2 m. The tracking
    # error stays within 10x the noise (the law's gains and the speed lead amplify it).
    base = sc.BUILTIN["paper-1"][1].with_controller(kind="feedforward")
    noisy = sc.from_dict({**sc.to_dict(base), "sensors": {"pose_noise_m": 0.005,
                                                          "pose_noise_deg": 0.25}})  # fmt: skip
    clean = simulate(base, plant="mujoco")
    result = simulate(noisy, plant="mujoco")
    assert not result.fell
    assert result.metrics["rms_position_error_m"] != clean.metrics["rms_position_error_m"]
    x = result.log["x_a"]
    assert np.max(np.abs(np.diff(x, 2))) < 2e-3
    assert result.metrics["rms_position_error_m"] < 0.05


def test_a_far_start_facing_away_saturates_the_yaw_and_still_balances():
    # 8.6 m from TWR-B and facing 120 deg away from it (run 166 of `twr sweep paper-1
    # --n 200 --box 14 14 --seed 1`, its start as drawn), with the heading gain
    # unlimited: the law's yaw demand saturates the wheels in opposition for 0.4 s.
    # Clipping each wheel alone leaves no common torque for pitch and the robot tips
    # over at 6.1 s (measured with allocate_torques made a per-wheel clip); the
    # balance-first allocation keeps it upright and the run settles (at 10.4 s). The
    # chattering transient is sensitive to the start, so the start is the drawn one.
    # 0.05 m is the settling band of the metrics.
    from twr.sim.run import make_plant, scenario_law

    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["controller"]["kind"] = "feedforward"
    doc["robot"]["start"] = [-5.723277785068871, -4.354516661841879, 159.22617329711187]
    scenario = sc.from_dict(doc)
    plant = make_plant("mujoco", scenario)
    law = scenario_law(scenario, plant)
    law.heading_gain_max = math.inf
    metrics = simulate(scenario, plant=plant, controller=law).metrics
    assert metrics["torque_saturation_fraction"] > 0.01  # the yaw demand saturated
    assert not metrics["fell"]
    assert metrics["final_position_error_m"] < 0.05


_FAR_STARTS = (  # runs 56 and 179 of `twr sweep paper-1 --n 200 --box 14 14 --seed 1`
    [7.632725042873578, -3.6587723379360586, 38.08136477132777],
    [7.1438630005723835, -4.190617141251745, 113.37419244242784],
)


@pytest.mark.parametrize("kind", ["paper", "kanayama"])
@pytest.mark.parametrize("start", _FAR_STARTS)
def test_the_heading_gain_limit_is_what_keeps_far_starts_upright(kind, start):
    # 7-9 m from TWR-B. The law's heading gain grows with the distance (about 200 1/s
    # here for the paper's weights) far past what the yaw response holds (48 1/s:
    # half the 10 ms outer period and the 6 ms yaw delay at a 60 deg phase margin): the
    # yaw command chatters between +-w_max and the robot tips over. With the limit the
    # same start settles (0.05 m: the settling band of the metrics).
    from twr.sim.run import make_plant, scenario_law

    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["controller"]["kind"] = kind
    doc["robot"]["start"] = start
    scenario = sc.from_dict(doc)
    bounded = simulate(scenario).metrics
    assert not bounded["fell"] and bounded["final_position_error_m"] < 0.05
    plant = make_plant("mujoco", scenario)
    law = scenario_law(scenario, plant)
    law.heading_gain_max = math.inf
    assert simulate(scenario, plant=plant, controller=law).metrics["fell"]

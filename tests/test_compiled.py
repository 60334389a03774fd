"""The compiled outer loop is the Python loop, kernel for kernel; a Python law still rules."""


import numpy as np
import pytest
from engines import assert_engines_agree

import twr
from twr.core import jit


def _pushed(**tables):
    """paper-2 with a push from behind and one from the world's side, a few seconds."""
    pushes = (
        {"force_n": 40.0, "start_s": 1.5, "duration_s": 0.1},
        {"force_n": 25.0, "start_s": 2.05, "duration_s": 0.2, "frame": "world",
         "direction_deg": 100.0},
    )  # fmt: skip
    return twr.load_scenario("paper-2").replace(duration=4.0, pushes=pushes, **tables)


def _logs_equal(a, b):
    for column in twr.LOG_COLUMNS:
        np.testing.assert_array_equal(a.log[column], b.log[column], err_msg=column)


@pytest.mark.parametrize("law", ["paper", "scheduled", "kanayama", "preview"])
def test_the_compiled_loop_logs_what_the_python_loop_logs(law):
    # A callback at every update keeps the loop in Python (it must see each update);
    # without one a built-in law runs compiled. Same kernels, same order: bit for bit.
    scenario = _pushed().with_controller(kind=law)
    compiled = twr.simulate(scenario)
    stepped = twr.simulate(scenario, on_update=lambda t, plant, pb: None)
    _logs_equal(compiled, stepped)
    assert compiled.metrics["max_pitch_deg"] == stepped.metrics["max_pitch_deg"]


def test_pose_noise_is_drawn_as_the_python_loop_draws_it():
    scenario = _pushed(sensors={"pose_noise_m": 0.002, "pose_noise_deg": 0.2}, seed=3)
    _logs_equal(twr.simulate(scenario), twr.simulate(scenario, on_update=lambda *a: None))


def test_a_fall_ends_the_compiled_loop_where_the_python_loop_ends():
    # 400 N for 0.1 s: far beyond what the robot survives; the last row is at the fall.
    pushes = ({"force_n": 400.0, "start_s": 1.0, "duration_s": 0.1},)
    scenario = twr.load_scenario("paper-1").replace(duration=3.0, pushes=pushes)
    compiled = twr.simulate(scenario)
    stepped = twr.simulate(scenario, on_update=lambda *a: None)
    assert compiled.fell and compiled.metrics["fall_time_s"] == stepped.metrics["fall_time_s"]
    _logs_equal(compiled, stepped)


class _StandStill:
    """A Python law: stand where you are."""

    def command(self, obs):
        return 0.0, 0.0


def test_a_python_law_takes_effect_on_the_compiled_inner_loop():
    # From rest, told to stand still, the balancing robot stays within 5 cm of its start
    # (the LQI's position drift is the integral of a speed error it drives to zero).
    base = twr.load_scenario("paper-1")
    scenario = base.replace(duration=5.0, robot=base.robot.replace(speed=0.0))
    result = twr.simulate(scenario, controller=_StandStill())
    x0, y0, _ = scenario.robot.start
    drift = np.hypot(result.log["x_a"] - x0, result.log["y_a"] - y0)
    assert not result.fell and drift.max() < 0.05


_SAME_RUN = """
import sys, numpy as np, twr
pushes = ({"force_n": 40.0, "start_s": 1.5, "duration_s": 0.1},)
s = twr.load_scenario("paper-2").replace(duration=3.0, pushes=pushes)
s = s.with_controller(kind="preview")
r = twr.simulate(s)
np.save(sys.argv[1], np.column_stack([r.log[c] for c in twr.LOG_COLUMNS]))
print(r.metrics["engine"])
"""


def test_compiled_and_interpreted_runs_agree(tmp_path):
    # The same source run by numba and by Python (NUMBA_DISABLE_JIT=1): the same libm and
    # the same MuJoCo, so the logs agree to rounding; 1e-9 is far above it and far below
    # any physical difference.
    assert_engines_agree(tmp_path, _SAME_RUN)



def test_the_engine_is_named():
    scenario = twr.load_scenario("paper-1").replace(duration=0.2)
    assert twr.simulate(scenario).metrics["engine"] == jit.ENGINE

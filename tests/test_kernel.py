"""The inner control functions: one source, compiled or not; what a user changes takes effect."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import twr
from twr import config as sc
from twr.control.shaping import CommandShaper
from twr.core import jit
from twr.model.files import model_path
from twr.sim.balancing import BalancingPlant

_RUN = """
import json, sys, twr
s = twr.load_scenario("paper-2").replace(duration=3.0)
r = twr.simulate(s, controller=None)
json.dump({"engine": r.metrics["engine"], "log": {k: v.tolist() for k, v in r.log.items()}},
          sys.stdout)
"""


def _run_in_process(environment: dict[str, str]) -> dict:
    env = {**os.environ, **environment}
    done = subprocess.run(
        [sys.executable, "-c", _RUN], capture_output=True, text=True, env=env, timeout=600
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_compiled_and_uncompiled_kernels_give_the_same_run():
    # The same source, run by numba and by the interpreter: both do IEEE double
    # arithmetic in the same order, so the runs agree to rounding; 1e-9 (m, rad, N m)
    # over 3 s of paper-2, a transient with the torques at their limit, leaves room for
    # the last-bit differences of libm against LLVM's intrinsics to grow.
    compiled = _run_in_process({"NUMBA_DISABLE_JIT": "0"})
    python = _run_in_process({"NUMBA_DISABLE_JIT": "1"})
    assert (compiled["engine"], python["engine"]) == ("jit", "python")
    for name, values in compiled["log"].items():
        np.testing.assert_allclose(python["log"][name], values, rtol=0, atol=1e-9, err_msg=name)


class _StandStill:
    """A tracking law that never moves."""

    def __init__(self):
        self.calls = 0

    def reset(self):
        self.calls = 0

    def command(self, obs):
        self.calls += 1
        return 0.0, 0.0


def test_a_user_law_drives_the_balancing_robot():
    # Standing still while TWR-B drives away at 1 m/s: after 4 s the robot, started at
    # rest, is where it started (it only balances; 5 cm is far above the few millimetres
    # of its balancing sway) and the error is the reference's own travel.
    doc = sc.to_dict(twr.load_scenario("paper-1"))
    doc["duration"], doc["robot"]["speed"] = 4.0, 0.0
    scenario = sc.from_dict(doc)
    law = _StandStill()
    result = twr.simulate(scenario, plant="mujoco", controller=law)
    start = np.array(scenario.robot.start[:2])
    end = np.array([result.log["x_a"][-1], result.log["y_a"][-1]])
    assert law.calls == 400  # 100 Hz for 4 s
    assert np.hypot(*(end - start)) < 0.05
    assert not result.fell and result.metrics["controller"] == "_StandStill"
    travel = np.hypot(result.log["x_b"][-1] - 1.0, result.log["y_b"][-1] - 1.0)
    assert travel > 3.5  # the reference left (1 m/s, with a turn)
    assert result.metrics["final_position_error_m"] > 3.0


class _HalfSpeedShaper(CommandShaper):
    """Shapes as the stock shaper, then halves the speed reference."""

    def step(self, v_cmd, w_cmd):
        v, w = super().step(v_cmd, w_cmd)
        return 0.5 * v, w


def _straight(duration: float = 6.0) -> sc.Scenario:
    doc = sc.to_dict(twr.load_scenario("paper-1"))
    doc["duration"] = duration
    doc["reference"] = {"start": [0.0, 0.0, 0.0], "shape": "line", "v": 1.0}
    doc["robot"]["start"] = [0.0, 0.0, 0.0]
    doc["robot"]["speed"] = 0.0
    return sc.from_dict(doc)


def _speed(plant: BalancingPlant, scenario: sc.Scenario, law) -> float:
    result = twr.simulate(scenario, plant=plant, controller=law)
    return float(np.mean(result.log["v_a"][-100:]))  # the last second


class _Constant:
    def command(self, obs):
        return 0.8, 0.0


def test_a_subclassed_shaper_takes_effect():
    # A constant 0.8 m/s command: the stock shaper lets the robot reach it, a shaper that
    # halves the reference makes it drive at 0.4 m/s (the LQI removes steady errors).
    scenario = _straight()
    plant = BalancingPlant(scenario)
    assert _speed(plant, scenario, _Constant()) == pytest.approx(0.8, abs=0.02)
    assert plant.shaper_in_kernel
    plant.shaper = _HalfSpeedShaper(plant.limits, plant.shaper.dt, lead_zero=plant.shaper.lead_zero)
    assert not plant.shaper_in_kernel  # its step is not the kernel's: called from Python
    assert _speed(plant, scenario, _Constant()) == pytest.approx(0.4, abs=0.02)


def test_changed_shaper_limits_take_effect():
    # A lower speed limit set on the running plant's shaper caps the speed it reaches.
    import dataclasses

    scenario = _straight()
    plant = BalancingPlant(scenario)
    plant.shaper.limits = dataclasses.replace(plant.shaper.limits, v_max=0.3)
    assert _speed(plant, scenario, _Constant()) == pytest.approx(0.3, abs=0.02)


def test_metrics_name_the_engine():
    scenario = twr.load_scenario("paper-1").replace(duration=0.5)
    assert twr.simulate(scenario).metrics["engine"] == jit.ENGINE
    assert twr.simulate(scenario, plant="kinematic").metrics["engine"] == "none"


def test_the_library_api_is_visible():
    assert {"load_scenario", "simulate", "RunResult", "Scenario", "__version__"} <= set(dir(twr))


_CONSTANT_SPEED = """
import numpy as np, twr, twr.config
class Constant:
    def command(self, obs):
        return 0.8, 0.0
doc = twr.config.to_dict(twr.load_scenario("paper-1"))
doc.update(duration=6.0)
doc["reference"] = {"start": [0.0, 0.0, 0.0], "shape": "line", "v": 1.0}
doc["robot"].update(start=[0.0, 0.0, 0.0], speed=0.0)
r = twr.simulate(twr.config.from_dict(doc), controller=Constant())
print(float(np.mean(r.log["v_a"][-100:])))
"""


def test_an_edit_to_a_kernel_another_kernel_calls_takes_effect(tmp_path):
    # shape_command (control/shaping.py) is compiled into inner_update (sim/inner.py).
    # numba alone keys the cache of inner_update on its own file, so without the
    # package-wide key the second run would load the stale machine code and still
    # reach 0.8 m/s. The edit caps the shaped speed at a fifth of v_max (2 m/s), 0.4
    # m/s; the LQI removes steady speed errors, so 0.02 m/s is ample for either.
    import shutil

    package = tmp_path / "twr"
    shutil.copytree(
        os.path.dirname(twr.__file__), package, ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copytree(model_path("."), package / "models")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": ""}
    env.pop("NUMBA_DISABLE_JIT", None)

    def speed() -> float:
        done = subprocess.run(
            [sys.executable, "-c", _CONSTANT_SPEED],
            capture_output=True, text=True, env=env, timeout=600, cwd=tmp_path,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        return float(done.stdout.split()[-1])

    assert speed() == pytest.approx(0.8, abs=0.02)
    assert list((package / "sim" / "__pycache__").glob("inner.inner_update-*.nbi"))
    source = package / "control" / "shaping.py"
    text = source.read_text()
    assert "params[_V_MAX]" in text
    source.write_text(text.replace("params[_V_MAX]", "(0.2 * params[_V_MAX])"))
    assert speed() == pytest.approx(0.4, abs=0.02)

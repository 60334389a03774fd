"""The compiled inner loop (twr.compiled, _inner.c) against the Python loop it stands for.

The two are independent implementations of one algorithm (state read, fall checks,
command shaping, LQR/LQI, torques, physics steps). The C twin performs the same IEEE
double operations in the same order (compiled with -ffp-contract=off, no fast-math)
and calls the same libm, so the runs must agree to rounding: every log value within
1e-12 (in practice they are bitwise equal), the same fall step and fall reason.
A wrong index, a swapped wheel or a missed branch shows up as millimetres at least.
"""

import math

import numpy as np
import pytest

from twr import compiled
from twr import scenario as sc
from twr.balance import BalanceController
from twr.balancing_plant import BalancingPlant
from twr.robot import DEFAULT_SCENE
from twr.sim import simulate

_TOL = 1e-12  # rounding only: see the module docstring


def _variant(name: str, **tables) -> sc.Scenario:
    data = sc.to_dict(sc.BUILTIN[name][1])
    for table, values in tables.items():
        data[table] = {**data.get(table, {}), **values}
    return sc.from_dict(data)


def _python_plant(scenario, monkeypatch) -> BalancingPlant:
    plant = BalancingPlant(scenario, inner_loop="python")
    assert plant.inner_loop == "python"
    return plant


def test_environment_switch_keeps_the_python_loop(monkeypatch):
    monkeypatch.setenv("TWR_COMPILED", "0")
    assert BalancingPlant(sc.BUILTIN["paper-1"][1]).inner_loop == "python"


def _compiled_plant(scenario) -> BalancingPlant:
    plant = BalancingPlant(scenario)
    # These machines have a C compiler: a build failure is a bug to see, not to skip.
    assert plant.inner_loop == "compiled", compiled.failure()
    return plant


def _assert_same_run(a, b):
    assert a.log.keys() == b.log.keys()
    for key in a.log:
        np.testing.assert_allclose(a.log[key], b.log[key], rtol=0, atol=_TOL, err_msg=key)
    for key in set(a.metrics) - {"wall_time_s", "realtime_factor"}:
        va, vb = a.metrics[key], b.metrics[key]
        if isinstance(va, float) and isinstance(vb, float) and math.isfinite(va):
            assert va == pytest.approx(vb, abs=1e-9), key  # metrics in deg amplify by 57
        else:
            assert va == vb, key
    assert a.extras["fall_reason"] == b.extras["fall_reason"]


@pytest.mark.parametrize(
    "scenario",
    [
        sc.BUILTIN["paper-1"][1],  # LQI with its reference model, turns
        sc.BUILTIN["paper-2"][1],  # large transient: the shaper's limits all bite
        _variant("paper-1", balance={"integral_weight": 0.0}),  # plain LQR
        _variant("paper-2", robot={"torque_limit": 0.6}),  # saturation, anti-windup
        _variant("paper-1", ground={"slope_deg": 4.0}),  # a simulated robot != nominal
    ],
    ids=["paper-1", "paper-2", "lqr", "saturating", "slope"],
)
def test_compiled_loop_runs_the_python_loop(scenario, monkeypatch):
    _assert_same_run(
        simulate(scenario, plant=_compiled_plant(scenario)),
        simulate(scenario, plant=_python_plant(scenario, monkeypatch)),
    )


def test_compiled_loop_reports_the_same_fall(monkeypatch):
    # 0.25 N m per wheel cannot catch the paper-2 start: the robot falls mid-run.
    scenario = _variant("paper-2", robot={"torque_limit": 0.25})
    a = simulate(scenario, plant=_compiled_plant(scenario))
    b = simulate(scenario, plant=_python_plant(scenario, monkeypatch))
    assert a.metrics["fell"] and "pitch" in a.extras["fall_reason"]
    _assert_same_run(a, b)


def test_compiled_loop_without_reference_model(monkeypatch):
    # The textbook LQI (x_d = s_ref, u_d = 0) is a branch no built-in plant uses.
    scenario = sc.BUILTIN["paper-1"][1]
    runs = []
    for plant in (_compiled_plant(scenario), _python_plant(scenario, monkeypatch)):
        b = plant.balance
        plant.balance = BalanceController(
            b.K, rate_hz=b.rate_hz, torque_limit=b.torque_limit, K_i=b.K_i,
            integral_limit=b.integral_limit,
        )  # fmt: skip
        if plant.inner_loop == "compiled":
            plant._compiled = plant._compiled_loop()  # rebuilt on the new controller
        runs.append(simulate(scenario, plant=plant))
    _assert_same_run(*runs)


def test_compiled_state_reads_back_into_the_python_objects(monkeypatch):
    # After each call the shaper, the balance controller and the plant read as if the
    # Python loop had run: compare them after one outer period of both.
    scenario = sc.BUILTIN["paper-2"][1]
    plants = (_compiled_plant(scenario), _python_plant(scenario, monkeypatch))
    for plant in plants:
        plant.reset(np.array(scenario.robot.start), scenario.robot.speed)
        plant.advance(0.8, 0.5, 7)  # 7 steps: ends between two inner updates
    a, b = plants
    assert (a.shaper.v, a.shaper.w) == pytest.approx((b.shaper.v, b.shaper.w), abs=_TOL)
    assert a.balance.integral == pytest.approx(b.balance.integral, abs=_TOL)
    assert a.balance.model_state == pytest.approx(b.balance.model_state, abs=_TOL)
    assert a.readings() == pytest.approx(b.readings(), abs=_TOL)
    assert a.steps_per_inner == b.steps_per_inner
    assert a._steps_until_inner == b._steps_until_inner == 1
    assert a.saturation_fraction() == b.saturation_fraction()


def test_state_fields_match_the_layout():
    # The plant unpacks the state tuple positionally: its length must be the layout's.
    assert len(compiled.STATE_FIELDS) == 19
    assert compiled.STATE_FIELDS[0] == "shaper_v" and compiled.STATE_FIELDS[-1] == "fall_pitch"
    assert compiled.fall_reason(2, math.radians(31.0)) == "pitch 31.0 deg beyond the limit"


def test_parameters_are_checked():
    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    with pytest.raises(ValueError, match="parameters missing"):
        compiled.InnerLoop({}, plant.robot.model, plant.robot.data, compiled.load())


def test_a_mujoco_error_raises_as_mj_step_does_and_the_process_goes_on():
    # MuJoCo's default handler exits the process; inside the compiled loop an error must
    # come back as mujoco.FatalError, as from mujoco.mj_step. A 4 kB arena cannot hold
    # the wheel contacts (mj_stackAlloc fails on the first step).
    import mujoco

    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    spec = mujoco.MjSpec.from_file(str(DEFAULT_SCENE))
    spec.memory = 4000
    model = spec.compile()
    data = mujoco.MjData(model)
    loop = compiled.InnerLoop(plant._compiled_params(), model, data, compiled.load())
    loop.set_state()
    with pytest.raises(mujoco.FatalError, match="stack"):
        loop.advance(0.0, 0.0, 10)
    # The bindings' own handling is back in place, and the plant still runs.
    with pytest.raises(mujoco.FatalError):
        mujoco.mj_step(model, data)
    run = simulate(sc.BUILTIN["paper-1"][1], plant=plant)
    assert not run.metrics["fell"]


def test_without_a_compiler_the_run_goes_on_in_python(tmp_path):
    # A fresh process, an empty cache and no compiler: one line says why, the run still
    # completes (exit 0) with the same metrics as the compiled loop gives.
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "TWR_CACHE_DIR": str(tmp_path)}
    metrics = tmp_path / "m.json"
    command = ["run", "paper-1", "--duration", "2", "--metrics", str(metrics)]
    done = subprocess.run(
        [sys.executable, "-m", "twr", *command],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if "inner loop runs in Python" in line]
    assert len(notes) == 1 and "no C compiler" in notes[0]
    python = json.loads(metrics.read_text())
    scenario = sc.BUILTIN["paper-1"][1].replace(duration=2.0)
    ours = simulate(scenario, plant=_compiled_plant(scenario)).metrics
    key = "final_position_error_m"
    assert python[key] == pytest.approx(ours[key], abs=_TOL)

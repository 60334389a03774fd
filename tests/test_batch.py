"""Runs on MuJoCo's batch engine (twr.sim.batch, twr.sim.batch_runs, twr.sweep.batch) are
the runs alone: the same kernels on a physics that is bit-identical to one MjData per run."""


import numpy as np
import pytest
from engines import assert_engines_agree

import twr
from twr import config as sc
from twr.sim import batch as lanes
from twr.sim import batch_runs
from twr.sim.balancing import BalancingPlant
from twr.sim.run import scenario_law
from twr.sweep import batch as sweep_batch
from twr.sweep import chunk
from twr.sweep import plan as sweep_plan

pytestmark = pytest.mark.filterwarnings("ignore::twr.TwrWarning")  # the scenarios' reach

_TIMING = ("wall_time_s", "realtime_factor")  # the only values that differ, by design
_PUSHES = (
    {"force_n": 40.0, "start_s": 0.7, "duration_s": 0.1},
    {"force_n": 25.0, "start_s": 1.05, "duration_s": 0.2, "frame": "world", "direction_deg": 100},
)
_BASE = sc.resolve("paper-1").replace(duration=2.0)


def _scenarios() -> dict[str, sc.Scenario]:
    """Runs that differ in every way a lane can: its start, its law, its pushes, its model,
    its ground and step, its pose noise, its length, and a fall."""
    paper2 = sc.resolve("paper-2").replace(duration=1.5)
    return {
        "nominal": _BASE,
        "moved": _BASE.replace(robot=_BASE.robot.replace(start=(0.4, -0.3, 0.7), speed=0.2)),
        "pushed": _BASE.replace(pushes=_PUSHES).with_controller(kind="preview"),
        "falling": _BASE.replace(pushes=({"force_n": 400.0, "start_s": 0.5, "duration_s": 0.1},)),
        "mismatch": paper2.replace(mismatch={"chassis_mass_scale": 1.2, "com_height_scale": 0.9}),
        "slope": paper2.replace(ground={"slope_deg": 4.0, "friction": 0.7}).with_controller(
            kind="kanayama"
        ),
        "noisy": _BASE.replace(sensors={"pose_noise_m": 0.002, "pose_noise_deg": 0.2}, seed=3),
        "fine": _BASE.replace(duration=0.9, simulation=_BASE.simulation.replace(timestep=0.0005)),
    }


def _same_result(got, alone, name):
    for column in twr.LOG_COLUMNS:
        np.testing.assert_array_equal(got.log[column], alone.log[column], err_msg=name)
    for key, value in alone.metrics.items():
        if key not in _TIMING:
            assert got.metrics[key] == value, (name, key)
    assert got.extras == alone.extras, name


def test_runs_in_one_batch_are_the_runs_alone_bit_for_bit():
    # Every kind of lane together, two of them on one shared plant (the nominal runs):
    # each log and metric is simulate()'s alone, to the last bit.
    scenarios = _scenarios()
    shared = BalancingPlant(_BASE)
    jobs = []
    for name, scenario in scenarios.items():
        plant = shared if name in ("nominal", "moved") else BalancingPlant(scenario)
        law = scenario_law(scenario, plant)
        assert batch_runs.takes(plant, law), name
        jobs.append(batch_runs.Job(scenario, plant, law))
    results = batch_runs.run_batched(jobs)
    for (name, scenario), got in zip(scenarios.items(), results, strict=True):
        _same_result(got, twr.simulate(scenario), name)
    assert results[3].fell and not any(r.fell for i, r in enumerate(results) if i != 3)


def test_what_the_batch_cannot_take_is_told():
    kalman = _BASE.replace(estimator=sc.EstimatorConfig(kind="kalman"))
    plant = BalancingPlant(kalman)
    assert not batch_runs.takes(plant, scenario_law(kalman, plant))  # Python per inner update
    plant = BalancingPlant(_BASE)
    law = scenario_law(_BASE, plant)
    assert batch_runs.takes(plant, law)
    assert not batch_runs.takes(plant, object())  # a law of one's own runs in Python


def _plan(base: sc.Scenario, n: int, vary=(), box=(3.0, 3.0)) -> sweep_plan.Plan:
    varies = tuple(sweep_plan.parse_vary(v) for v in vary)
    return sweep_plan.Plan(sc.to_dict(base), n, 4, box, varies, "mujoco", None)


def _without_timing(rows):
    return [{k: v for k, v in r.items() if k not in _TIMING} for r in rows]


@pytest.fixture
def lanes_run(monkeypatch):
    """Records the number of runs each batch of run_batched got."""
    sizes = []
    real = batch_runs.run_batched

    def counting(jobs, *args, **kwargs):
        sizes.append(len(jobs))
        return real(jobs, *args, **kwargs)

    monkeypatch.setattr(batch_runs, "run_batched", counting)
    return sizes


def test_a_chunk_on_the_batch_engine_gives_the_rows_of_its_runs_alone(lanes_run):
    # Pushes of 0-400 N and chassis masses of 0.9-1.1: some runs fall (above about 109 N),
    # every run has its own model. The rows are run_chunk's, which runs each with
    # twr.simulate as `twr run` does (tests/test_sweep.py runs one through the CLI).
    base = _BASE.replace(pushes=({"force_n": 10.0, "start_s": 0.5, "duration_s": 0.1},))
    plan = _plan(base, 6, vary=("push.0.force_n=0:400", "mismatch.chassis_mass_scale=0.9:1.1"))
    batched = sweep_batch.run_chunk_batched(plan, 0, 6)
    alone = chunk.run_chunk(plan, 0, 6)
    assert _without_timing(batched) == _without_timing(alone)
    fell = [r["fell"] for r in batched]
    assert any(fell) and not all(fell)
    assert lanes_run == [6]  # all six as lanes of one batch


def test_runs_the_batch_cannot_take_run_alone_in_the_same_chunk(lanes_run):
    kalman = _BASE.replace(estimator=sc.EstimatorConfig(kind="kalman"))
    plan = _plan(kalman, 2)
    assert _without_timing(sweep_batch.run_chunk_batched(plan, 0, 2)) == _without_timing(
        chunk.run_chunk(plan, 0, 2)
    )
    assert lanes_run == []  # none on the batch
    bad = sc.to_dict(_BASE)
    bad["robot"]["model"] = "no/such/robot.xml"  # its plant does not build: the row says why
    plan = sweep_plan.Plan(bad, 1, 0, None, (), "mujoco", None)
    rows = sweep_batch.run_chunk_batched(plan, 0, 1)
    assert rows == chunk.run_chunk(plan, 0, 1) and rows[0]["error"] and not rows[0]["success"]


def test_a_run_mujoco_refuses_in_the_batch_runs_alone_and_the_others_go_on(monkeypatch):
    # The batch raises for lane 1 after stepping the others (as Batch.step does for a
    # simulation whose MuJoCo call fails): that run's row is made alone, the others are
    # the batch's, and all are the runs alone.
    real = lanes.PlantBatch.step
    calls = []

    def failing(self, count, n):
        calls.append(1)
        ids = self.ids[:count]
        if len(calls) == 50 and 1 in ids:
            real_ids = ids[ids != 1]
            self.batch.step(real_ids, nstep=n)
            raise lanes.SimulationError(np.array([1]), "simulated failure")
        real(self, count, n)

    monkeypatch.setattr(lanes.PlantBatch, "step", failing)
    refused = []
    real_run_row = chunk.run_row

    def run_row(doc, plant, index=0, drawn=None, timeout=None):
        refused.append(index)
        return real_run_row(doc, plant, index, drawn, timeout)

    monkeypatch.setattr(chunk, "run_row", run_row)
    plan = _plan(_BASE, 3)
    batched = sweep_batch.run_chunk_batched(plan, 0, 3)
    monkeypatch.setattr(lanes.PlantBatch, "step", real)
    assert refused == [1]
    assert _without_timing(batched) == _without_timing(chunk.run_chunk(plan, 0, 3))


def test_runs_of_one_template_share_one_plant_across_chunks(monkeypatch):
    plan = _plan(_BASE, 4)
    sweep_batch.run_chunk_batched(plan, 0, 2)
    built = []
    real = sweep_batch._Templates.get

    def get(self, doc, scenario):
        template = real(self, doc, scenario)
        built.append(template[2])  # the seconds spent building it
        return template

    monkeypatch.setattr(sweep_batch._Templates, "get", get)
    sweep_batch.run_chunk_batched(plan, 2, 4)
    assert built == [0.0, 0.0]  # lent from the idle plants: nothing built


_JIT_AND_PYTHON = """
import sys, warnings
import numpy as np
warnings.simplefilter("ignore")
import twr
from twr.core.jit import ENGINE
from twr.sim.balancing import BalancingPlant
from twr.sim.batch_runs import Job, run_batched
from twr.sim.run import scenario_law
base = twr.load_scenario("paper-1").replace(duration=0.6)
pushed = base.replace(pushes=({"force_n": 60.0, "start_s": 0.2, "duration_s": 0.1},))
jobs = []
for s in (base, pushed.with_controller(kind="preview")):
    plant = BalancingPlant(s)
    jobs.append(Job(s, plant, scenario_law(s, plant)))
out = [np.column_stack([r.log[c] for c in twr.LOG_COLUMNS]) for r in run_batched(jobs)]
np.save(sys.argv[1], np.stack(out))
print(ENGINE)
"""


def test_the_batch_compiled_and_uncompiled_agree(tmp_path):
    # The same source run by numba and by the interpreter (NUMBA_DISABLE_JIT=1): the same
    # libm and MuJoCo, so the logs agree to rounding; 1e-9 is far above it and far below
    # any physical difference.
    assert_engines_agree(tmp_path, _JIT_AND_PYTHON)

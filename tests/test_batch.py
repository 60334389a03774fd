"""twr.batch: N ideal scenarios in one compiled loop give simulate()'s metrics, bit for bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twr import scenario as sc
from twr.batch import batch_key, ideal_reason, run_batch, simulate_batch
from twr.sim import make_plant, simulate

# The batch runs the same physics, inner loop and tracking law (one C source, whose
# law tests/test_compiled.py checks against the Python loop's to the last bit); what
# is tested here is the rest: one plant design shared, each robot's reset, its tables,
# threads, and the last row of a fall. The metrics must be equal, not close: perturbing
# the torques by one ulp moves them by ~1e-11 m, so any difference shows.
_TIMING = ("wall_time_s", "realtime_factor")  # the batch reports its per-robot share
_DURATION = 8.0  # s: the paper's straight run, its 90 deg turn (5-7 s) and a second more


def _at(s: sc.Scenario, x: float, y: float, heading_deg: float) -> sc.Scenario:
    robot = dataclasses.replace(s.robot, start=(x, y, math.radians(heading_deg)))
    return dataclasses.replace(s, name=f"{s.name}@{x:g},{y:g},{heading_deg:g}", robot=robot)


def _assert_same(batch: dict, sequential: dict) -> None:
    assert batch.keys() == sequential.keys()
    for key, expected in sequential.items():
        if key not in _TIMING:
            assert batch[key] == expected, key


def test_batch_matches_simulate_per_scenario():
    # Every tracking law: the fixed-point, feedforward and scheduled linear laws and
    # Kanayama's; from the reference's start, a few metres off and askew, and behind it
    # facing away (the heading error near pi, where wrapping matters).
    paper = sc.resolve("paper-1").replace(duration=_DURATION)
    for kind in ("paper", "feedforward", "scheduled", "kanayama"):
        base = paper.with_controller(kind=kind)
        group = [base, _at(base, -2.0, 3.5, -60.0), _at(base, 3.0, -1.0, 150.0)]
        got = simulate_batch(group, nthread=2)
        assert len(got) == len(group)
        for scenario, metrics in zip(group, got, strict=True):
            _assert_same(metrics, simulate(scenario, plant="mujoco").metrics)


def test_fallen_robot_stops_at_its_fall_like_simulate():
    # A 3 deg pitch limit: the askew start leans beyond it, the identical one does not.
    base = sc.resolve("paper-1").replace(duration=3.0)
    base = base.replace(simulation=dataclasses.replace(base.simulation, pitch_limit_deg=3.0))
    group = [base, _at(base, -2.0, 3.5, -60.0)]
    runs = run_batch(group, nthread=2)
    assert [r.metrics["fell"] for r in runs] == [False, True]
    for scenario, run in zip(group, runs, strict=True):
        plant = make_plant("mujoco", scenario)
        _assert_same(run.metrics, simulate(scenario, plant=plant).metrics)
        assert run.fall_reason == plant.fall_reason


def test_non_ideal_or_mixed_scenarios_raise_value_error():
    base = sc.resolve("paper-1")
    pushed = base.replace(pushes=(sc.PushConfig(force_n=20.0, start_s=1.0),))
    heavier = base.replace(mismatch=sc.MismatchConfig(chassis_mass_scale=1.2))
    noisy = base.replace(sensors=sc.SensorsConfig(pose_noise_m=0.01))
    for scenario in (pushed, heavier, noisy):
        assert ideal_reason(scenario)
        with pytest.raises(ValueError, match="not an ideal scenario"):
            simulate_batch([base, scenario])
    other = base.with_controller(kind="kanayama")
    assert batch_key(other) != batch_key(base)
    assert batch_key(_at(base, 0.0, 0.0, 10.0)) == batch_key(base)
    with pytest.raises(ValueError, match="differs"):
        simulate_batch([base, other])
    with pytest.raises(ValueError):
        simulate_batch([])


def test_batch_skips_the_sensor_stage_and_restores_the_model():
    # The batch turns MuJoCo's sensor stage off while it runs (nothing reads a batch
    # robot's sensors) and must leave the model's flags as they were; the metrics
    # equal simulate()'s, which computes the sensors, in the tests above. Here: the
    # stage really was skipped (a stepped robot whose sensors ran has a nonzero
    # accelerometer, gravity alone reads 9.81 m/s^2) and the flags are back.
    import mujoco

    from twr.batch import _BatchLoop

    scenario = sc.resolve("paper-1").replace(duration=0.2)
    loop = _BatchLoop([scenario], nthread=1)
    model = loop.inner._model
    flags = model.opt.disableflags
    assert not flags & mujoco.mjtDisableBit.mjDSBL_SENSOR
    before = loop.datas[0].sensordata.copy()
    loop.run()
    assert model.opt.disableflags == flags
    assert loop.datas[0].time > 0.19  # it was stepped
    assert (loop.datas[0].sensordata == before).all()
    # The same data stepped once more with the stage on reads gravity.
    mujoco.mj_step(model, loop.datas[0])
    accel = loop.datas[0].sensor("imu_accel").data
    assert abs(float(np.linalg.norm(accel)) - 9.81) < 1.0


def test_a_kept_plant_gives_the_same_batch_again():
    # run_batch keeps its plant per batch_key for the next batch (twr.sweep runs many):
    # a batch whose robots drove, fell and stopped must leave nothing behind in it. The
    # batch after (a different group of the same key, which reuses the plant) must equal
    # simulate() exactly, and so must the first group run again.
    from twr import batch

    base = sc.resolve("paper-1").replace(duration=3.0)
    base = base.replace(simulation=dataclasses.replace(base.simulation, pitch_limit_deg=3.0))
    first = [base, _at(base, -2.0, 3.5, -60.0)]
    second = [_at(base, 1.0, -1.0, 30.0), _at(base, 0.5, 0.5, 170.0)]
    batch._PLANTS.clear()
    once = [r.metrics for r in run_batch(first, nthread=1)]
    kept = batch._PLANTS[batch_key(base)]
    got = [r.metrics for r in run_batch(second, nthread=1)]
    assert batch._PLANTS[batch_key(base)] is kept  # the second batch did reuse it
    for scenario, metrics in zip(second, got, strict=True):
        _assert_same(metrics, simulate(scenario, plant="mujoco").metrics)
    for again, before in zip(run_batch(first, nthread=1), once, strict=True):
        _assert_same(again.metrics, before)

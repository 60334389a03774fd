"""The arithmetic of the benchmarks, checked on cases whose answer is known. Nothing here
asserts a duration: what is checked is what a figure counts and how it is reduced."""

import math

import numpy as np
import pytest

import twr
from twr.bench import dask_sweep, env_steps, goals, perf, physics, process, push


def test_bisect_brackets_the_threshold_within_the_resolution():
    threshold = 123.456
    calls = []

    def falls(force):
        calls.append(force)
        return force >= threshold

    survived, fell = push.bisect(falls, 0.0, 400.0, 0.5)
    assert survived < threshold <= fell
    assert fell - survived <= 0.5
    # Halving 400 N down to 0.5 N or less takes ceil(log2(800)) = 10 steps, plus both ends.
    assert len(calls) == 2 + math.ceil(math.log2(400.0 / 0.5))


def test_bisect_refuses_an_interval_without_a_threshold():
    with pytest.raises(ValueError, match="no threshold"):
        push.bisect(lambda f: True, 0.0, 10.0, 0.5)
    with pytest.raises(ValueError, match="no threshold"):
        push.bisect(lambda f: False, 0.0, 10.0, 0.5)


def _log(t, e_x, e_y, e_psi):
    return {"t": np.asarray(t, float), "e_x": np.asarray(e_x, float),
            "e_y": np.asarray(e_y, float), "e_psi": np.asarray(e_psi, float)}  # fmt: skip


def test_heading_after_converging_starts_at_the_first_row_within_5_cm():
    # |e_xy| = 0.3, 0.05 (not below), 0.03 (below: from here), then 0.2 again.
    log = _log([0, 1, 2, 3], [0.3, 0.03, 0.03, 0.12], [0.0, 0.04, 0.0, 0.16],
               np.radians([170.0, 90.0, 10.0, -20.0]))  # fmt: skip
    assert goals.heading_after_converging(log) == pytest.approx(20.0)
    never = _log([0, 1], [1.0, 1.0], [0.0, 0.0], np.radians([5.0, 30.0]))
    assert goals.heading_after_converging(never) == pytest.approx(30.0)  # the whole run


def test_max_after_is_the_largest_position_error_from_that_time_on():
    log = _log([0, 4.99, 5.0, 6.0], [3.0, 3.0, 0.3, 0.0], [4.0, 4.0, 0.4, 0.1], [0, 0, 0, 0])
    assert goals.max_after(log, 5.0) == pytest.approx(0.5)


def test_rows_lost_and_duplicated_of_a_sweep():
    assert dask_sweep.lost_and_duplicated(5, [0, 1, 2, 3, 4]) == (0, 0)
    assert dask_sweep.lost_and_duplicated(5, [0, 1, 1, 3, 4, 4, 4]) == (1, 3)


def _short(seconds=0.5):
    return twr.load_scenario("paper-1").replace(duration=seconds)


def test_the_replay_records_every_physics_step_and_ends_where_the_run_did():
    # a' is only the same motion if the recording saw every step of the run: 500 steps of
    # 1 ms, each with both motors' controls; the replay raises unless MuJoCo, given those
    # controls open-loop from the same state, ends in the run's final state to 1e-9.
    scenario = _short()
    _, start, controls, end = physics.recorded_run(scenario)
    assert controls.shape == (500, 2)
    assert not np.array_equal(start, end)
    assert physics.replay_steps_per_second(scenario, repeats=1) > 0


def test_a_vector_step_after_an_episode_end_is_a_reset_without_physics():
    # Episodes of 0.05 s are 5 outer updates of 10 physics steps. Of 12 vector steps under
    # Gymnasium's next-step autoreset, steps 6 and 12 are resets: 10 updates per env.
    vector = env_steps.VectorRun(2, _short(0.05))
    try:
        vector.envs.reset(seed=0)
        assert vector.step(12) == 2 * 10 * 10
    finally:
        vector.close()


def test_the_stand_still_law_holds_the_robot_at_its_start():
    # The user law of row b2 must be a real law of the run: commanding zero from rest, the
    # balancing robot stays within 5 cm of where it started (it only balances).
    scenario = perf.stand_still_scenario().replace(duration=3.0)
    result = twr.simulate(scenario, controller=perf.StandStill())
    moved = np.hypot(
        result.log["x_a"] - result.log["x_a"][0], result.log["y_a"] - result.log["y_a"][0]
    )
    assert result.metrics["controller"] == "StandStill"
    assert np.max(moved) < 0.05
    assert not result.fell


def test_peak_memory_is_at_least_the_memory_now():
    assert process.own_peak_rss_mib() >= process.own_rss_mib() > 0


def test_a_child_process_hands_its_figures_back_as_json():
    code = "from twr.bench.process import print_child_json\nprint_child_json({'a': 1.5, 'n': 3})"
    assert process.child_json(code) == {"a": 1.5, "n": 3}

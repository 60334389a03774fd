"""The vector environment (twr.env.vector) against Gymnasium's own SyncVectorEnv of single
twr/Tracking-v0 environments: the real client of the vector API and its autoreset modes."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import twr
from twr import config as sc
from twr.core.errors import ConfigError
from twr.env.tracking import TrackingEnv
from twr.env.vector import TrackingVectorEnv

pytestmark = pytest.mark.filterwarnings("ignore::twr.TwrWarning")  # the scenarios' reach

_TIMING = ("wall_time_s", "realtime_factor")  # what differs between two runs of one episode
_BOX = (0.4, 0.4, 30.0)

# Episodes that end three ways: at their duration; by a fall (a 400 N push, far beyond the
# 109 N the robot survives, BENCHMARKS.md); by lost tracking (driving away from TWR-B at
# full speed, with pose noise on what the agent sees).
_TRUNCATED = sc.resolve("paper-2").replace(duration=0.6)
_FALLS = sc.resolve("paper-1").replace(
    duration=2.0, pushes=({"force_n": 400.0, "start_s": 0.3, "duration_s": 0.1},)
)
_LOST = sc.resolve("paper-1").replace(
    duration=6.0, sensors={"pose_noise_m": 0.003, "pose_noise_deg": 0.3}, seed=5
)


def _pair(scenario, n, mode):
    vec = gym.make_vec(
        twr.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", scenario=scenario,
        start_box=_BOX, autoreset_mode=mode,
    )  # fmt: skip
    sync = SyncVectorEnv([lambda: TrackingEnv(scenario, start_box=_BOX)] * n, autoreset_mode=mode)
    return vec, sync


def _same(a, b, where, mask=None):
    """Asserts that a vector info value equals SyncVectorEnv's, bit for bit, for the
    sub-environments of ``mask`` (None: all). Postures are (n, 3) arrays here, lists in
    SyncVectorEnv's object arrays."""
    if isinstance(b, dict):
        assert set(a) == set(b), where
        for key in b:
            if not key.startswith("_") and key not in _TIMING:
                np.testing.assert_array_equal(a[f"_{key}"], b[f"_{key}"], err_msg=where)
                inner = b[f"_{key}"] if mask is None else b[f"_{key}"] & mask
                _same(a[key], b[key], f"{where}.{key}", inner)
        return
    for i in range(len(b)) if mask is None else np.flatnonzero(mask):
        x, y = a[i], b[i]
        if isinstance(y, dict):
            _same(x, y, f"{where}[{i}]")
        elif y is None or isinstance(y, str):
            assert x == y, where
        else:
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=where)


def _step_both(vec, sync, actions, k):
    got, want = vec.step(actions), sync.step(actions)
    names = ("obs", "reward", "terminated", "truncated")
    for name, x, y in zip(names, got[:4], want[:4], strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f"step {k}: {name}")
    _same(got[4], want[4], f"step {k}: info")
    return got


@pytest.mark.parametrize(
    "scenario,drive,ends",
    [
        (_TRUNCATED, (0.3, 0.2), "truncated"),
        (_FALLS, (0.2, 0.0), "terminated"),
        (_LOST, (-1.0, 0.0), "terminated"),
    ],
)
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_sub_environments_are_single_environments_stepped_alone(scenario, drive, ends, mode):
    # N sub-environments stepped together against N TrackingEnvs stepped one by one by
    # Gymnasium's SyncVectorEnv, seeds s + i: the same observations, rewards, flags and
    # infos to the last bit (the same kernels on the same physics: MuJoCo's batch is
    # bit-identical to one MjData per simulation), through each autoreset mode.
    n = 3
    vec, sync = _pair(scenario, n, mode)
    assert vec.metadata["autoreset_mode"] == mode
    obs, info = vec.reset(seed=7)
    want = sync.reset(seed=7)
    np.testing.assert_array_equal(obs, want[0])
    _same(info, want[1], "reset info")
    rng = np.random.default_rng(1)
    per_episode = round(scenario.duration * scenario.controller.rate_hz)
    ended = 0
    for k in range(per_episode + 20):
        actions = np.clip(np.array(drive) + rng.normal(0.0, 0.2, (n, 2)), -1.0, 1.0)
        _, _, terminated, truncated, _ = _step_both(vec, sync, actions, k)
        done = terminated | truncated
        ended += int(done.sum())
        assert not (terminated & truncated).any()
        if ends == "truncated":
            assert not terminated.any()
        else:
            assert not truncated.any()
        if mode == AutoresetMode.DISABLED and done.any():
            _same(vec.reset(options={"reset_mask": done.copy()})[1],
                  sync.reset(options={"reset_mask": done.copy()})[1], "reset_mask")  # fmt: skip
    assert ended >= n  # every sub-environment ended an episode and went on


def test_a_non_finite_action_is_refused_before_anything_moves():
    vec, sync = _pair(_TRUNCATED, 2, AutoresetMode.NEXT_STEP)
    vec.reset(seed=0)
    sync.reset(seed=0)
    _step_both(vec, sync, np.full((2, 2), 0.1), 0)
    for bad in ([[0.1, 0.1], [math.nan, 0.0]], [[0.1, math.inf], [0.0, 0.0]], [0.1, 0.1]):
        with pytest.raises(ValueError, match="actions must be 2 pairs of finite numbers"):
            vec.step(np.array(bad))
    _step_both(vec, sync, np.full((2, 2), -0.2), 1)  # as if the bad calls never happened


def test_an_ended_episode_without_reset_is_refused_when_autoreset_is_disabled():
    vec, _ = _pair(_TRUNCATED, 2, AutoresetMode.DISABLED)
    with pytest.raises(RuntimeError, match="call reset"):
        vec.step(np.zeros((2, 2)))  # before the first reset
    vec.reset(seed=0)
    for _ in range(round(_TRUNCATED.duration * _TRUNCATED.controller.rate_hz)):
        _, _, _, truncated, _ = vec.step(np.zeros((2, 2)))
    assert truncated.all()
    with pytest.raises(RuntimeError, match="sub-environment 0's episode has ended"):
        vec.step(np.zeros((2, 2)))


def test_what_the_batch_cannot_take_is_refused_naming_the_field():
    kalman = _TRUNCATED.replace(estimator=sc.EstimatorConfig(kind="kalman"))
    with pytest.raises(ConfigError, match="estimator: .*vectorization_mode='sync'"):
        TrackingVectorEnv(2, kalman)
    for kwargs, field in (
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2, "num_threads": -1}, "num_threads"),
        ({"num_envs": 2, "autoreset_mode": "Sometimes"}, "autoreset_mode"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode"),
    ):
        with pytest.raises(ConfigError, match=field):
            TrackingVectorEnv(scenario=_TRUNCATED, **kwargs)


def test_make_vec_takes_the_vector_entry_point_by_default():
    env = gym.make_vec(twr.ENV_ID, num_envs=2, scenario=_TRUNCATED)
    assert isinstance(env.unwrapped, TrackingVectorEnv)
    assert env.observation_space.shape == (2, 9) and env.action_space.shape == (2, 2)
    assert env.single_observation_space == TrackingEnv(_TRUNCATED).observation_space
    env.close()

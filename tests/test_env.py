"""The Gymnasium environment twr/Tracking-v0 (twr.env.tracking)."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import twr
from twr import config as sc
from twr.control.observation import Observation
from twr.core.errors import ConfigError
from twr.core.kinematics import body_error
from twr.env.tracking import OBSERVATION, TrackingEnv
from twr.sim.run import scenario_law

_SHORT = sc.resolve("paper-2").replace(duration=3.0)


def test_import_twr_registers_the_environment():
    env = gym.make(twr.ENV_ID, scenario=_SHORT)
    assert isinstance(env.unwrapped, TrackingEnv)
    env.close()


def test_passes_gymnasiums_env_checker():
    # The real client: spaces, reset/step signatures, seeding determinism, render.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's advice on unbounded boxes
        check_env(TrackingEnv(_SHORT, start_box=(0.2, 0.2, 10.0)), skip_render_check=True)


def _drive_with_the_law(scenario):
    env = TrackingEnv(scenario)
    law = scenario_law(scenario, env.plant)
    obs, info = env.reset(seed=0)
    scale = np.array([env.plant.limits.v_max, env.plant.limits.w_max])
    while True:
        seen = Observation(
            info["t"], tuple(info["posture_a"]), tuple(info["posture_b"]), info["v_b"],
            info["w_b"], env.reference,
        )  # fmt: skip
        u = law.command(seen)[:2]  # the environment takes (v, w)
        obs, reward, terminated, truncated, info = env.step(np.asarray(u) / scale)
        if terminated or truncated:
            return info, terminated, truncated


@pytest.mark.parametrize("name", ["paper-1", "paper-2"])
def test_the_paper_law_through_the_environment_is_twr_simulate(name):
    # The same plant objects stepped on the same grid: the metrics agree to rounding.
    # 1e-9 leaves room for the action's scaling to [-1, 1] and back (one rounding per
    # step, a relative 1e-16, grown by the closed loop over 2000 steps) and no more.
    scenario = sc.resolve(name)
    expected = twr.simulate(scenario).metrics
    info, terminated, truncated = _drive_with_the_law(scenario)
    assert truncated and not terminated
    got = info["metrics"]
    for key, value in expected.items():
        if key in ("wall_time_s", "realtime_factor", "controller"):
            continue
        if isinstance(value, float):
            assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
        else:
            assert got[key] == value, key


def test_observation_is_the_body_frame_error_and_the_robots_state():
    env = TrackingEnv(_SHORT)
    obs, info = env.reset(seed=1)
    assert obs.shape == (len(OBSERVATION),)
    # The closed form of the body-frame error, eqs. (9)-(11), at the start posture.
    np.testing.assert_allclose(obs[:3], body_error(info["posture_a"], info["posture_b"]))
    assert (obs[3], obs[4]) == (info["v_b"], info["w_b"])
    assert obs[7] == pytest.approx(_SHORT.robot.speed, abs=1e-6)  # started at that speed
    assert abs(obs[5]) < 1e-6  # upright


def test_start_box_is_seeded_by_reset():
    env = TrackingEnv(_SHORT, start_box=(0.5, 0.5, 20.0))
    starts = [env.reset(seed=s)[1]["posture_a"] for s in (3, 3, 4)]
    assert starts[0] == starts[1] != starts[2]
    x0, y0, psi0 = _SHORT.robot.start
    for x, y, psi in starts:
        assert abs(x - x0) <= 0.5 and abs(y - y0) <= 0.5
        assert abs(math.degrees(psi - psi0)) <= 20.0 + 1e-6


def test_a_robot_that_is_not_driven_falls_or_loses_track_and_is_penalised():
    # Full reverse against a reference going forward: tracking is lost (metrics.lost_time),
    # and the reward's failure cost makes that worse than any tracking.
    scenario = sc.resolve("paper-1").replace(duration=10.0)
    env = TrackingEnv(scenario)
    env.reset(seed=0)
    total, terminated, truncated = 0.0, False, False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(np.array([-1.0, 0.0]))
        total += reward
    assert terminated and (info["metrics"]["tracking_lost"] or info["metrics"]["fell"])
    assert info["t"] < scenario.duration
    assert total < -100.0


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError, match="start_box"):
        TrackingEnv(_SHORT, start_box=(1.0, -1.0, 0.0))
    with pytest.raises(ConfigError, match="render_mode"):
        TrackingEnv(_SHORT, render_mode="human")


def test_rgb_array_frames_come_from_the_video_renderer():
    env = TrackingEnv(_SHORT, render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # no GL on this machine: fail, saying so
        pytest.fail(f"no off-screen rendering here: {exc}")
    env.step(np.zeros(2))
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # a scene, not a blank buffer
    env.close()


@pytest.mark.parametrize(
    "action", [[math.nan, 0.0], [0.0, math.inf], [0.5], [0.1, 0.2, 0.3], "go", None]
)
def test_an_action_that_is_not_two_finite_numbers_is_refused(action):
    # Never a NaN reward: the step is refused before anything moves, and the episode
    # goes on from where it was (the next valid step is the one a fresh episode makes).
    env = TrackingEnv(_SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be two finite numbers"):
        env.step(action)
    fresh = TrackingEnv(_SHORT)
    fresh.reset(seed=0)
    obs, reward, *_ = env.step(np.array([0.2, 0.0]))
    obs_fresh, reward_fresh, *_ = fresh.step(np.array([0.2, 0.0]))
    np.testing.assert_array_equal(obs, obs_fresh)
    assert reward == reward_fresh and math.isfinite(reward)


def test_an_action_beyond_the_box_is_the_clipped_action():
    # docs/env.md: a finite value outside [-1, 1] is clipped; the command, the next state
    # and the reward's effort are those of the clipped action, bit for bit.
    wide, clipped = TrackingEnv(_SHORT), TrackingEnv(_SHORT)
    wide.reset(seed=0)
    clipped.reset(seed=0)
    a = wide.step(np.array([7.0, -3.0]))
    b = clipped.step(np.array([1.0, -1.0]))
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]

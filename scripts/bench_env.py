"""Physics steps per second through twr/Tracking-v0 against twr.simulate (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_env.py   (best of 3 each, 20 s paper-1)
"""

import time

import gymnasium as gym
import numpy as np

import twr


def env_steps_per_second() -> float:
    env = gym.make("twr/Tracking-v0", scenario="paper-1").unwrapped
    env.reset(seed=0)
    action = np.array([0.5, 0.0])
    t, steps, done = time.perf_counter(), 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
        steps += 10  # physics steps per outer period of paper-1 (1 ms, 100 Hz)
    return steps / (time.perf_counter() - t)


def simulate_steps_per_second() -> float:
    scenario = twr.load_scenario("paper-1")
    t = time.perf_counter()
    twr.simulate(scenario)
    return 20000 / (time.perf_counter() - t)


if __name__ == "__main__":
    env = max(env_steps_per_second() for _ in range(3))
    sim = max(simulate_steps_per_second() for _ in range(3))
    print(f"env {env:,.0f} steps/s, simulate {sim:,.0f} steps/s, env / simulate {env / sim:.2f}")

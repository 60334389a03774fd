"""``twr bench env``: physics steps per second through the Gymnasium environment.

Three figures on paper-1, measured back to back in each repeat:

- ``twr.simulate`` of the whole run with the scenario's law, on a plant built beforehand
  (:func:`twr.bench.physics.closed_loop_steps_per_second`), as the environment is;
- one ``twr/Tracking-v0`` episode to its end under a constant action;
- ``gymnasium.make_vec("twr/Tracking-v0", num_envs=N)`` stepped :data:`VECTOR_STEPS`
  times under the same action (Gymnasium's own choice of vectorisation: the
  environment's vector entry point if it has one, else a ``SyncVectorEnv``), over bare
  ``mj_step`` (:func:`twr.bench.physics.bare_steps_per_second`).

Physics steps are counted, not assumed: an episode's from its last ``info["t"]``; a
vector step's as one outer period (:func:`twr.core.timing.rate_steps`) for each
environment that was not resetting (Gymnasium's next-step autoreset spends a step on
the reset).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from twr.bench import report
from twr.bench.physics import bare_steps_per_second, closed_loop_steps_per_second
from twr.bench.registry import Log

SCENARIO = "paper-1"
ACTION = (0.5, 0.0)
"""The agent's constant action: half the top speed, straight on (the policy costs nothing)."""

VECTOR_STEPS = 200
"""Steps of the vector environment per figure, each an outer period of every environment."""


def _scenario():
    import twr

    return twr.load_scenario(SCENARIO)


def _steps(seconds: float, scenario) -> int:
    from twr.core import timing

    return timing.nearest_steps(seconds, scenario.simulation.timestep)


def env_steps_per_second() -> float:
    """Returns physics steps/s of one ``twr/Tracking-v0`` episode (environment built before)."""
    import gymnasium

    import twr

    scenario = _scenario()
    env = gymnasium.make(twr.ENV_ID, scenario=scenario)
    env.reset(seed=0)
    action = np.array(ACTION)
    t0 = time.perf_counter()
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    wall = time.perf_counter() - t0
    env.close()
    return _steps(info["t"], scenario) / wall


class VectorRun:
    """``num_envs`` environments of ``twr/Tracking-v0`` made by ``gymnasium.make_vec``."""

    def __init__(self, num_envs: int, scenario=None):
        import gymnasium
        from gymnasium.vector import AutoresetMode

        import twr
        from twr.core import timing

        scenario = scenario if scenario is not None else _scenario()
        self.envs = gymnasium.make_vec(twr.ENV_ID, num_envs=num_envs, scenario=scenario)
        self.mode = type(self.envs).__name__
        self._next_step = self.envs.metadata.get("autoreset_mode") == AutoresetMode.NEXT_STEP
        self._per_update = timing.rate_steps(
            scenario.controller.rate_hz, scenario.simulation.timestep, "controller.rate_hz"
        )
        self._actions = np.tile(np.array(ACTION), (num_envs, 1))

    def step(self, steps: int) -> int:
        """Steps all the environments ``steps`` times; returns the physics steps they took."""
        resetting = np.zeros(len(self._actions), dtype=bool)
        physics = 0
        for _ in range(steps):
            _, _, terminated, truncated, _ = self.envs.step(self._actions)
            physics += self._per_update * int(np.count_nonzero(~resetting))
            if self._next_step:  # the step after an episode's end is its reset
                resetting = terminated | truncated
        return physics

    def steps_per_second(self, steps: int = VECTOR_STEPS) -> float:
        """Returns the physics steps/s of ``steps`` steps of all the environments from a reset."""
        self.envs.reset(seed=0)
        t0 = time.perf_counter()
        physics = self.step(steps)
        return physics / (time.perf_counter() - t0)

    def close(self) -> None:
        """Closes the environments."""
        self.envs.close()


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: the three figures, paired per repeat."""
    closed_loop_steps_per_second(_scenario())  # warm-up: imports, the kernels' cache
    vector = VectorRun(o.envs) if o.envs else None
    sims, envs, bares, vectors = [], [], [], []
    try:
        for i in range(o.repeats):
            sims.append(closed_loop_steps_per_second(_scenario()))
            envs.append(env_steps_per_second())
            if vector is not None:
                bares.append(bare_steps_per_second())
                vectors.append(vector.steps_per_second())
            log(
                f"repeat {i + 1}/{o.repeats}: simulate {sims[-1]:,.0f}, env {envs[-1]:,.0f}"
                + (f", vector {vectors[-1]:,.0f}, bare {bares[-1]:,.0f}" if vectors else "")
                + " steps/s"
            )
    finally:
        if vector is not None:
            vector.close()
    n = o.repeats
    rows = [
        (
            f"`twr.simulate`, 20 s {SCENARIO}, its law, plant built beforehand",
            f"{report.median(sims):,.0f}",
            "1",
        ),
        (
            f"one environment, action {ACTION}",
            f"{report.median(envs):,.0f}",
            f"{report.ratio_text(report.paired_ratios(envs, sims))} of `twr.simulate`",
        ),
    ]
    if vector is not None:
        rows.append(
            (
                f"{o.envs} environments, `gymnasium.make_vec` ({vector.mode}), "
                f"{VECTOR_STEPS} steps",
                f"{report.median(vectors):,.0f}",
                f"{report.ratio_text(report.paired_ratios(vectors, bares))} of bare `mj_step` "
                f"({report.median(bares):,.0f} steps/s)",
            )
        )
    return (
        f"Physics steps per second, median of {n}; each ratio is the median of the ratios "
        f"measured back to back.\n\n" + report.table(("figure", "physics steps/s", "ratio"), rows)
    )

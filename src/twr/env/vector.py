"""``twr/Tracking-v0`` vectorised: many sub-environments stepped together on MuJoCo's
batch engine.

``gymnasium.make_vec("twr/Tracking-v0", num_envs=N)`` (the registered
``vector_entry_point``, or ``vectorization_mode="vector_entry_point"``) makes a
:class:`TrackingVectorEnv`. Each sub-environment is a :class:`twr.env.tracking.
TrackingEnv` of the same scenario, as :class:`gymnasium.vector.SyncVectorEnv` of N of
them would step it, with the same seeds (``reset(seed=s)`` seeds sub-environment ``i``
with ``s + i``): the same observations, rewards, terminations, truncations and infos,
bit for bit. The sub-environments are the lanes of one :class:`twr.sim.batch.PlantBatch`
on one plant: a step takes every action, runs the held commands' outer period for all of
them together (:func:`twr.sim.batch.periods_due` between the batch's steps, on
``num_threads`` threads) and computes the observations and rewards in one compiled loop
(:mod:`twr.env.kernels`, the single environment's own kernels); a sub-environment whose
episode ends is put back into the plant for its last row and its metrics.

Action ``Box(-1, 1, (N, 2))``, observation ``Box(-inf, inf, (N, 9))``: the single
environment's, batched; an action that is not finite (any sub-environment's, or a wrong
shape) raises ``ValueError`` before anything moves. ``info`` holds, for every
sub-environment, ``t`` (N,), ``posture_a`` and ``posture_b`` (N, 3), ``v_b`` and ``w_b``
(N,), each with its ``_key`` mask, and at an episode's end its ``metrics``, ``log`` and
``fall_reason``, as Gymnasium's vector infos gather them. The autoreset mode is
Gymnasium's (``metadata["autoreset_mode"]``): next step by default, same step, or
disabled (``reset(options={"reset_mask": mask})``).

A scenario whose inner loop cannot step compiled (an ``[estimator]``, which runs in
Python) is refused: ``vectorization_mode="sync"`` steps such environments one by one.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from twr.config import Scenario
from twr.core import timing
from twr.core.errors import ConfigError
from twr.env.kernels import observe, reward
from twr.env.lanes import IDLE, RESET, STEPPED, act_lanes, observe_lanes
from twr.env.tracking import OBSERVATION, TrackingEnv, lost_by
from twr.sim import batch as lanes
from twr.sim import metrics as met
from twr.sim.batch import PlantBatch, periods_due
from twr.sim.compiled import moved_to, update_table
from twr.sim.runlog import LOG_COLUMNS

_lost_now = np.frompyfunc(met.lost_now, 3, 1)  # the quick test before lost_by, elementwise


class TrackingVectorEnv(VectorEnv):
    """``num_envs`` sub-environments of :class:`twr.env.tracking.TrackingEnv`, stepped
    together on MuJoCo's batch engine (module docstring).

    Parameters
    ----------
    num_envs : int
        Sub-environments, >= 1.
    scenario, start_box, effort_weight
        As :class:`~twr.env.tracking.TrackingEnv`'s, for every sub-environment.
    autoreset_mode : AutoresetMode or its value
        Gymnasium's autoreset mode; next step by default.
    num_threads : int
        Threads of the batch's physics (0: every CPU).
    render_mode : None
        The vector environment does not render; render a single ``twr/Tracking-v0``.
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "paper-1",
        *,
        start_box: tuple[float, float, float] | None = None,
        effort_weight: float = 0.01,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int = 0,
        render_mode: str | None = None,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError("num_envs", f"must be an integer >= 1, got {num_envs!r}")
        if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 0:
            raise ConfigError("num_threads", f"must be an integer >= 0, got {num_threads!r}")
        if render_mode is not None:
            raise ConfigError("render_mode", "the vector environment does not render")
        try:
            self.autoreset_mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = ", ".join(repr(m.value) for m in AutoresetMode)
            raise ConfigError("autoreset_mode", f"must be one of {modes}") from None
        self.env = env = TrackingEnv(scenario, start_box=start_box, effort_weight=effort_weight)
        plant = env.plant
        if not plant.steps_compiled:
            raise ConfigError(
                "estimator", "runs in Python at every inner update, not on the batch engine: "
                "use gymnasium.make_vec(..., vectorization_mode='sync')",
            )  # fmt: skip
        self.num_envs = num_envs
        self.single_action_space, self.single_observation_space = (
            env.action_space, env.observation_space,
        )  # fmt: skip
        self.action_space = batch_space(env.action_space, num_envs)
        self.observation_space = batch_space(env.observation_space, num_envs)
        self.metadata = {**env.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = None
        loop = env.outer_loop()
        self._per, self._total, dt = loop.steps_per_update, loop.total_steps, loop.dt
        self._updates = len(loop.rows) - 1
        times = [
            timing.grid_time(min(k * self._per, self._total), dt)
            for k in range(self._updates + 1)
        ]  # fmt: skip
        self._table = update_table(env.reference, times)
        self._lanes = PlantBatch([plant] * num_envs, num_threads)
        self._limits = np.array([plant.limits.v_max, plant.limits.w_max])
        n, rows = num_envs, len(loop.rows)
        self._rows = np.full((n, rows, len(LOG_COLUMNS)), np.nan)
        self._errors = np.full((n, rows, 3), np.nan)
        self._noise = np.zeros((n, rows, 3))
        self._obs = np.zeros((n, len(OBSERVATION)))
        self._seen = np.zeros((n, 3))
        self._info = np.zeros((n, 6))
        self._rewards = np.zeros(n)
        self._actions = np.zeros((n, 2))
        self._fell = np.zeros(n, np.bool_)
        self._did = np.zeros(n, np.int8)
        self._active = np.zeros(n, np.bool_)
        self._starts = np.zeros((n, 3))
        self._wall0 = np.zeros(n)
        self._ended = np.ones(n, np.bool_)  # until reset
        self._autoreset = np.zeros(n, np.bool_)
        self._rngs: list[np.random.Generator | None] = [None] * n

    # -- resetting ---------------------------------------------------------------------------

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets the sub-environments (those of ``options["reset_mask"]``, else all):
        sub-environment ``i`` with ``seed + i`` for an int ``seed``, or ``seed[i]``."""
        n = self.num_envs
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: a list of {n} seeds (num_envs), got {len(seeds)}")
        mask = np.ones(n, np.bool_)
        if options is not None and "reset_mask" in options:
            mask = options["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},)")
            if not mask.any():
                raise ValueError("options['reset_mask'] must reset at least one sub-environment")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(seeds[i])
        self._did[:] = IDLE
        self._reset_lanes(mask)
        self._autoreset[mask] = False
        infos: dict[str, Any] = {}
        self._add_step_infos(infos, mask)
        return self._obs.copy(), infos

    def _reset_lanes(self, mask: np.ndarray) -> None:
        """Starts new episodes in the lanes of ``mask`` and observes their first update."""
        env, plant = self.env, self.env.plant
        ids = np.flatnonzero(mask).astype(np.int32)
        for i in ids:
            self._starts[i] = start = env.draw_start(self._rngs[i])
            plant.reset(start, env.scenario.robot.speed)
            if plant.pose_noisy:
                self._noise[i, : self._updates] = plant.pose_noise_draws(self._updates)
            self._lanes.load(
                i, plant, until=plant.until_inner, event=plant.world.next_event,
                total=self._total, per_update=self._per,
            )  # fmt: skip
            self._rows[i] = np.nan
            self._errors[i] = np.nan
            self._wall0[i] = time.perf_counter()
        self._lanes.forward(None if len(ids) == self.num_envs else ids)
        self._ended[ids] = False
        self._did[ids] = RESET
        self._observe()

    # -- stepping ----------------------------------------------------------------------------

    def step(self, actions):
        """Steps every sub-environment with its action (module docstring)."""
        actions = _checked_actions(actions, self.num_envs)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset.copy()
        else:
            resetting = np.zeros(self.num_envs, np.bool_)
        stepping = ~resetting
        if (self._ended & stepping).any():
            i = int(np.flatnonzero(self._ended & stepping)[0])
            raise RuntimeError(f"sub-environment {i}'s episode has ended: call reset()")
        np.clip(actions, -1.0, 1.0, out=self._actions)
        lanes_ = self._lanes
        xmat, qvel, _, _, _, io = lanes_.views[:6]
        act_lanes(
            self._actions, self.env.scale, self._limits, self._table, self._rows, lanes_.qpos,
            xmat, qvel, io, lanes_.clock, lanes_.command, stepping,
        )  # fmt: skip
        self._active[:] = stepping
        stepped = 0
        while True:
            fewest, count = periods_due(
                *lanes_.views, lanes_.clock, lanes_.command, self._active, lanes_.ids, stepped
            )  # fmt: skip
            if count == 0:
                break
            lanes_.step(count, fewest)
            stepped = fewest
        self._did[:] = np.where(stepping, STEPPED, IDLE)
        self._observe()
        terminated, truncated, infos = self._outcomes(stepping)
        if resetting.any():
            self._did[:] = IDLE
            self._reset_lanes(resetting)
            self._rewards[resetting] = 0.0
        self._add_step_infos(infos, np.ones(self.num_envs, np.bool_))
        ended = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            self._same_step_reset(ended, infos)
        else:
            self._ended |= ended
        self._autoreset = ended
        return self._obs.copy(), self._rewards.copy(), terminated, truncated, infos

    def _observe(self) -> None:
        lanes_ = self._lanes
        xmat, qvel, warnings = lanes_.views[:3]
        observe_lanes(
            self._did, self._obs, self._seen, self._info, self._table, self._noise,
            self.env.plant.pose_noisy, lanes_.qpos, xmat, qvel, warnings, lanes_.clock,
            self._errors, self._rewards, self._actions, self.env.period,
            self.env.effort_weight, self._fell,
        )  # fmt: skip

    def _outcomes(self, stepping: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict]:
        """Returns (terminated, truncated, infos of the ended episodes) after a step."""
        clock = self._lanes.clock
        terminated = self._fell & stepping
        going = np.flatnonzero(stepping & ~self._fell)
        k = clock[going, lanes.K]
        now = self._errors[going, k]  # t s, |e_xy| m, e_psi deg
        beyond = _lost_now(now[:, 1], now[:, 2], self._errors[going, 0, 1]).astype(np.bool_)
        for i, ki in zip(going[beyond], k[beyond], strict=True):
            terminated[i] = lost_by(self._errors[i], int(ki))
        truncated = stepping & ~terminated & (clock[:, lanes.STEP] >= self._total)
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(terminated | truncated):
            self._add_info(infos, self._end(i, bool(terminated[i])), i)
        return terminated, truncated, infos

    def _end(self, i: int, terminated: bool) -> dict[str, Any]:
        """Puts lane ``i``, whose episode ended in this step, back into the plant; returns
        its ``info`` at the end (as :meth:`twr.env.tracking.TrackingEnv.step`'s), after
        its observation and reward at a fall, which is off the update grid."""
        env, plant = self.env, self.env.plant
        plant.reset(self._starts[i], env.scenario.robot.speed)  # the Python side's start
        self._lanes.store(i, plant)
        loop = env.outer_loop()
        loop.rows[:] = self._rows[i]
        c = self._lanes.clock[i]
        moved_to(
            loop, int(c[lanes.K]), int(c[lanes.STEP]), int(c[lanes.UNTIL]), int(c[lanes.EVENT]),
            int(c[lanes.STATUS]),
        )  # fmt: skip
        loop.observe()
        if self._fell[i]:
            xmat, qvel = plant.robot.state_views
            pos, e_psi, head = observe(
                self._obs[i], tuple(loop.pa), tuple(loop.seen), tuple(loop.pb), loop.vb,
                loop.wb, xmat, qvel,
            )  # fmt: skip
            self._errors[i, loop.k] = (loop.t, pos, head)
            a = self._actions[i]
            self._rewards[i] = reward(env.period, pos, e_psi, a[0], a[1], env.effort_weight)
            self._seen[i] = loop.seen
            self._info[i] = (loop.t, *loop.pb, loop.vb, loop.wb)
        if terminated:
            self._rewards[i] -= env.fail_cost(float(self._info[i, 0]))
        return env.finish(loop, time.perf_counter() - self._wall0[i])

    def _same_step_reset(self, ended: np.ndarray, infos: dict[str, Any]) -> None:
        """Moves the ended episodes' last observation and info to ``final_obs`` and
        ``final_info``, and starts their next episodes now."""
        for i in np.flatnonzero(ended):
            final = {key: _item(value, i) for key, value in infos.items() if _has(infos, key, i)}
            self._add_info(infos, {"final_obs": self._obs[i].copy(), "final_info": final}, i)
        for key in ("metrics", "log", "fall_reason"):
            infos.pop(key, None)
            infos.pop(f"_{key}", None)
        self._did[:] = IDLE
        self._reset_lanes(ended)
        self._add_step_infos(infos, np.ones(self.num_envs, np.bool_))

    def _add_step_infos(self, infos: dict[str, Any], mask: np.ndarray) -> None:
        """Adds every step's info of the sub-environments of ``mask``: t, the postures,
        TWR-B's velocities."""
        info = self._info
        for key, values in (
            ("t", info[:, 0]), ("posture_a", self._seen), ("posture_b", info[:, 1:4]),
            ("v_b", info[:, 4]), ("w_b", info[:, 5]),
        ):  # fmt: skip
            array = infos.get(key)
            if array is None:
                array = infos[key] = np.zeros_like(values)
                infos[f"_{key}"] = np.zeros(self.num_envs, np.bool_)
            array[mask] = values[mask]
            infos[f"_{key}"] |= mask

    def close_extras(self, **kwargs: Any) -> None:
        self.env.close()


def _has(infos: dict[str, Any], key: str, i: int) -> bool:
    return not key.startswith("_") and bool(infos.get(f"_{key}", np.zeros(i + 1))[i])


def _item(value: Any, i: int) -> Any:
    """Returns sub-environment ``i``'s entry of a vector info value."""
    if isinstance(value, dict):
        return {k: _item(v, i) for k, v in value.items() if not k.startswith("_")}
    return value[i]


def _checked_actions(actions: Any, n: int) -> np.ndarray:
    """Returns the actions as an (n, 2) float array; ValueError unless they are finite."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    need = f"actions must be {n} pairs of finite numbers (v, w) in [-1, 1]"
    if a.shape != (n, 2):
        raise ValueError(f"{need}, got shape {np.shape(a)}")
    bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
    if len(bad):
        raise ValueError(f"{need}; sub-environment {bad[0]}'s is {a[bad[0]].tolist()}")
    return a

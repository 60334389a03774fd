"""``twr/Tracking-v0``: the tracking task as a Gymnasium environment.

The agent is the outer (tracking) loop: at each outer update it commands the forward
speed and yaw rate of TWR-A, which the balancing plant (:class:`twr.sim.balancing.
BalancingPlant`: command shaping, inner LQI, MuJoCo physics) holds for one outer
period, exactly as :func:`twr.simulate` does with a tracking law: each step is one
update of the same :class:`twr.sim.outer.OuterLoop`, and the episode ends with the same
metrics (in ``info["metrics"]`` of the last step); ``tests/test_env.py`` drives it with
the paper's law and checks that the metrics equal ``twr.simulate``'s.

Action, ``Box(-1, 1, (2,))``: the command ``(v, w)`` over the robot's limits
(``plant.limits.v_max`` m/s, ``plant.limits.w_max`` rad/s, the scenario's
``controller.v_max`` and ``w_max``). A finite value outside [-1, 1] is clipped to it (the
command the robot gets, and the effort the reward charges, are those of the clipped
action); an action that is not two finite numbers (NaN, inf, a wrong shape) raises
``ValueError`` naming it, and the episode is left as it was.

Observation, ``Box(-inf, inf, (9,), float64)``:

=====  ===========  =====  ================================================================
index  name         unit   meaning
=====  ===========  =====  ================================================================
0      ``e_1``      m      posture error B - A along TWR-A's heading (body frame)
1      ``e_2``      m      posture error B - A to TWR-A's left (body frame)
2      ``e_3``      rad    heading error psi_B - psi_A, wrapped to (-pi, pi]
3      ``v_b``      m/s    reference forward speed
4      ``w_b``      rad/s  reference yaw rate
5      ``pitch``    rad    chassis pitch, positive leaning forward
6      ``pitch_rate`` rad/s  its rate
7      ``v_a``      m/s    TWR-A's forward velocity (axle midpoint, along its heading)
8      ``w_a``      rad/s  TWR-A's yaw rate
=====  ===========  =====  ================================================================

The posture errors use the posture the tracking law would see (with the scenario's
``[sensors]`` pose noise, if any); pitch and velocities are the true ones.

Reward, per outer period ``dt``: ``-dt (|e_xy|^2 / d^2 + e_3^2 / h^2 + effort_weight
|a|^2)`` with ``d`` = :data:`twr.sim.metrics.SETTLING_POSITION_M` and ``h`` =
:data:`twr.sim.metrics.SETTLING_HEADING_DEG` (in rad): one second at the settling bounds
costs 1 each. A fall or lost tracking also costs ``FAIL_COST`` per second left.

Termination: a fall (the plant's pitch limit, a non-finite state, a MuJoCo warning) or
tracking lost as :func:`twr.sim.metrics.lost_time` defines it (beyond its bounds for
:data:`twr.sim.metrics.LOST_MIN_S`). Truncation: the scenario's duration.

``info``: ``t`` (s), ``posture_a`` (as the law sees it), ``posture_b``, ``v_b``, ``w_b``
(what :meth:`twr.control.observation.Controller.command` takes), and at the end ``metrics``, ``log``
and ``fall_reason``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import gymnasium as gym
import numpy as np

from twr.config import Scenario, resolve
from twr.core import timing
from twr.core.errors import ConfigError
from twr.env.kernels import observe, reward
from twr.sim import metrics as met
from twr.sim.outer import OuterLoop
from twr.sim.run import warn_before_run
from twr.viz.settings import DEFAULT as VIDEO_DEFAULT

FAIL_COST = (1.0 / met.SETTLING_POSITION_M) ** 2 * 0.25
"""Cost per second left of a fall or lost tracking, 1/s: that of a 0.5 m error
((0.5 / d)^2 with d the settling radius, 100 for d = 5 cm)."""

OBSERVATION = ("e_1", "e_2", "e_3", "v_b", "w_b", "pitch", "pitch_rate", "v_a", "w_a")
"""Names of the observation's entries, in order (units in the module docstring)."""


class TrackingEnv(gym.Env):
    """TWR-A tracking TWR-B, the agent commanding (v, w) at the outer rate.

    See the module docstring for the action, observation (table with units), reward,
    termination and ``info``.

    Parameters
    ----------
    scenario : str or Scenario
        A built-in name, a TOML path or a :class:`~twr.config.Scenario`; its robot
        model, faults, rates and duration make the episode.
    start_box : (dx m, dy m, dpsi deg) or None
        Half-widths of a uniform box around the scenario's start posture of TWR-A,
        drawn at every :meth:`reset` from the generator seeded by ``reset(seed=)``;
        None starts at the scenario's posture.
    effort_weight : float
        Weight of ``|action|^2`` in the reward.
    render_mode : None or "rgb_array"
        ``"rgb_array"``: :meth:`render` returns the frame of
        :class:`twr.viz.frames.FrameRenderer`, as in the videos.
    render_size : (int, int)
        Frame (width, height), pixels; by default the videos' (:data:`twr.viz.settings.DEFAULT`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}
    """``render_fps`` is the instance's outer rate (one frame per step); 100 Hz by default."""

    def __init__(
        self,
        scenario: str | Scenario = "paper-1",
        *,
        start_box: tuple[float, float, float] | None = None,
        effort_weight: float = 0.01,
        render_mode: str | None = None,
        render_size: tuple[int, int] = VIDEO_DEFAULT.size,
    ):
        from twr.sim.balancing import BalancingPlant

        self.scenario = scenario if isinstance(scenario, Scenario) else resolve(str(scenario))
        if render_mode not in (None, "rgb_array"):
            raise ConfigError("render_mode", f"must be None or 'rgb_array', got {render_mode!r}")
        if start_box is not None:
            box = np.asarray(start_box, dtype=float)
            if box.shape != (3,) or not np.all(np.isfinite(box)) or np.any(box < 0):
                raise ConfigError("start_box", f"needs 3 finite numbers >= 0, got {start_box!r}")
            self._box = box * (1.0, 1.0, math.pi / 180.0)
        else:
            self._box = None
        if not (math.isfinite(effort_weight) and effort_weight >= 0):
            raise ConfigError("effort_weight", f"must be a finite number >= 0, got {effort_weight}")
        self.effort_weight = float(effort_weight)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.scenario.controller.rate_hz}
        self._render_size = render_size
        self._renderer = None
        self.plant = BalancingPlant(self.scenario)
        self.reference = self.scenario.reference.build()
        self._violations = warn_before_run(self.scenario, self.plant, self.reference)
        # (v_max m/s, w_max rad/s): the command of the action (1, 1)
        self.scale = np.array([self.plant.limits.v_max, self.plant.limits.w_max])
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(9,), dtype=np.float64)
        self._steps = timing.rate_steps(
            self.scenario.controller.rate_hz, self.plant.timestep, "controller.rate_hz"
        )
        self._loop = self.outer_loop()
        self._errors = np.full((len(self._loop.rows), 3), np.nan)  # t s, |e_xy| m, e_psi deg
        self._obs = np.zeros(len(OBSERVATION))
        self._heading_error = 0.0  # rad, of the current update
        self._period = self._loop.steps_per_update * self._loop.dt
        self._done = True

    # -- twr.sim.outer.OuterLoop, one outer update per step --------------------------------

    def outer_loop(self) -> OuterLoop:
        """Returns a new outer loop of an episode on this environment's plant, at update 0."""
        return OuterLoop(
            self.plant, self.reference, duration=self.scenario.duration,
            steps_per_update=self._steps,
        )  # fmt: skip

    @property
    def period(self) -> float:
        """Returns the outer period, s: the time of one step."""
        return self._period

    def draw_start(self, rng: np.random.Generator) -> np.ndarray:
        """Returns an episode's start posture of TWR-A: the scenario's, moved within
        ``start_box`` by a uniform draw from ``rng`` when there is a box."""
        start = np.asarray(self.scenario.robot.start, dtype=float)
        if self._box is not None:
            start = start + rng.uniform(-self._box, self._box)
        return start

    def _snapshot(self) -> None:
        """Reads the state at the current update: the observation and the errors."""
        loop = self._loop
        loop.observe()
        xmat, qvel = self.plant.robot.state_views
        pos, self._heading_error, head_deg = observe(
            self._obs, tuple(loop.pa), tuple(loop.seen), tuple(loop.pb), loop.vb, loop.wb,
            xmat, qvel,
        )  # fmt: skip
        self._errors[loop.k] = (loop.t, pos, head_deg)

    def _info(self) -> dict[str, Any]:
        loop = self._loop
        return {
            "t": loop.t,
            "posture_a": list(loop.seen),
            "posture_b": list(loop.pb),
            "v_b": loop.vb,
            "w_b": loop.wb,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.plant.reset(self.draw_start(self.np_random), self.scenario.robot.speed)
        self._loop = self.outer_loop()
        self._errors[:] = np.nan
        self._wall0 = time.perf_counter()
        self._snapshot()
        self._done = False
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        return self._obs.copy(), self._info()

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        a = checked_action(action)
        v, w = (a * self.scale).tolist()
        loop, plant = self._loop, self.plant
        loop.act((v, w))
        self._snapshot()
        r = reward(
            self._period, self._errors[loop.k, 1], self._heading_error, a[0], a[1],
            self.effort_weight,
        )  # fmt: skip
        terminated = bool(plant.fell or lost_by(self._errors, loop.k))
        truncated = not terminated and loop.step >= loop.total_steps
        if terminated:
            r -= self.fail_cost(loop.t)
        info = self._info()
        if terminated or truncated:
            self._done = True
            info.update(self.finish(loop, time.perf_counter() - self._wall0))
        return self._obs.copy(), float(r), terminated, truncated, info

    def fail_cost(self, t: float) -> float:
        """Returns what a fall or lost tracking at ``t`` s costs: :data:`FAIL_COST` per
        second of the episode left."""
        return FAIL_COST * max(0.0, self.scenario.duration - t)

    def finish(self, loop: OuterLoop, wall: float) -> dict[str, Any]:
        """Logs the last row of an ended episode's ``loop`` (on this environment's plant)
        and returns its ``info`` at the end: the metrics (``wall`` s its wall time), the
        log and the fall reason."""
        loop.done = True  # an ended episode (a lost one too) logs its last row, no command
        loop.act((math.nan, math.nan))
        log = loop.log()
        metrics = loop.metrics(
            log, scenario=self.scenario.name, controller="agent", wall=wall,
            feasible=not self._violations,
        )  # fmt: skip
        return {"metrics": metrics, "log": log, "fall_reason": loop.plant.fall_reason}

    # -- rendering --------------------------------------------------------------------------

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from twr.viz.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.plant.robot.model, self._render_size)
        loop = self._loop
        pa, pb = np.array(loop.pa), np.array(loop.pb)
        self._renderer.add_trace_points(pa, pb)
        return self._renderer.render(loop.t, self.plant.robot.data, pa, pb)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def lost_by(errors: np.ndarray, k: int) -> bool:
    """Returns True if tracking is lost at update ``k`` (:func:`twr.sim.metrics.lost_time`
    of the errors so far: rows of t s, |e_xy| m, e_psi deg)."""
    _, pos, head = errors[k]
    if not met.lost_now(pos, head, errors[0, 1]):
        return False
    t, pos, head = errors[: k + 1].T
    return met.lost_time(t, pos, head) is not None


def checked_action(action: Any) -> np.ndarray:
    """Returns the action as two floats clipped to [-1, 1]; ValueError if it is not two
    finite numbers."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        a = np.full(0, np.nan)
    if a.shape not in ((2,), (1, 2), (2, 1)) or not np.all(np.isfinite(a)):
        raise ValueError(f"action must be two finite numbers (v, w) in [-1, 1], got {action!r}")
    return np.clip(a.reshape(2), -1.0, 1.0)

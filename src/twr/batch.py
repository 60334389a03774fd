"""Many ideal scenarios at once: compiled inner loops on C threads, the outer law vectorized.

:func:`twr.sim.simulate` with :class:`~twr.balancing_plant.BalancingPlant` pays a
Python outer loop per robot and designs a plant per run. Here N robots share one
plant design and one loop: each robot has its own ``MjData``, the compiled inner
loop of :mod:`twr.compiled` (the same C code that single runs use) advances all of
them for one outer period per call, spread over POSIX threads, and the tracking
law runs once per outer update on arrays with a leading batch axis.

The semantics are those of ``simulate(scenario, plant="mujoco")``, update by
update: the same nominal robot, balance gain and command limits, the same reset
(a copy of the plant's data after its reset), outer (``controller.rate_hz``),
inner (``simulation.inner_rate_hz``) and physics timing, the same fall rules
(pitch beyond the limit or a non-finite state at an inner update, a MuJoCo
warning after a physics call) and the same log rows, of which only the columns
:func:`twr.metrics.compute` reads are kept. A fallen robot is frozen (no longer
stepped); its log ends at the fall, as in the sequential loop. Physics and inner
loop are bit-identical to the sequential run; the tracking law's array path
differs from its float path only in the last bits of numpy's vectorized
trigonometry (``tests/test_batch.py``).

Only *ideal* scenarios qualify (:func:`ideal_reason`, then the plant itself must
choose its plain inner loop): no pushes, the true state in the inner loop, no
pose noise, the nominal robot on flat ground, and a C compiler for the inner loop.
The scenarios of one batch must share everything but the names, robot start and
speed, reference and seed (:func:`batch_key`). Anything else raises
``ValueError``, so that the caller falls back to :func:`twr.sim.simulate`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from twr import compiled
from twr import metrics as met
from twr.balancing_plant import BalancingPlant
from twr.errors import ConfigError
from twr.kinematics import Array, posture_error, wrap_angle
from twr.robot import warning_counts
from twr.scenario import Scenario
from twr.sim import tracking_controller

# Log columns kept per robot and outer update: what twr.metrics.compute reads.
_E_X, _E_Y, _E_PSI, _PITCH, _TAU_L, _TAU_R, _V_CMD, _W_CMD = range(8)
_N_COLUMNS = 8


@dataclass
class BatchRun:
    """One robot of a batch: its metrics (None after a MuJoCo error) and why it stopped."""

    scenario: Scenario
    metrics: dict[str, Any] | None
    fall_reason: str = ""
    error: str = ""  # a MuJoCo error, as the sequential run would have raised


def ideal_reason(scenario: Scenario) -> str:
    """Returns why ``scenario`` cannot run in a batch, or ``""`` if it can."""
    s = scenario
    if s.pushes:
        return "pushes"
    if s.estimator.kind != "true":
        return f"estimator {s.estimator.kind!r}"
    if s.sensors.pose_noisy:
        return "pose noise"
    if not s.mismatch.nominal:
        return "model mismatch"
    if not s.ground.flat:
        return "ground not flat"
    return ""


def batch_key(scenario: Scenario) -> Scenario:
    """Returns what the scenarios of one batch must share, as a hashable scenario.

    Everything but the name, the seed (unused by an ideal run), the reference and
    TWR-A's start posture and speed.
    """
    robot = dataclasses.replace(scenario.robot, start=(0.0, 0.0, 0.0), speed=0.0)
    return dataclasses.replace(
        scenario, name="", seed=0, reference=type(scenario.reference)(), robot=robot
    )


def simulate_batch(scenarios: Sequence[Scenario], *, nthread: int | None = None) -> list[dict]:
    """Returns the metrics of each scenario, as :func:`twr.sim.simulate` on the mujoco plant.

    Parameters
    ----------
    scenarios
        Ideal scenarios with one :func:`batch_key`.
    nthread
        Threads of the compiled loops; default all cores (``twr sweep`` uses 1 per
        worker process: threads of one process scale poorly here, BENCHMARKS.md).

    Raises
    ------
    ValueError
        A scenario is not ideal, or the scenarios differ in more than their
        starts, speeds and references.
    RuntimeError
        MuJoCo raised an error in a simulation (``simulate`` would have raised).
    """
    runs = run_batch(scenarios, nthread=nthread)
    for run in runs:
        if run.error:
            raise RuntimeError(f"{run.scenario.name}: {run.error}")
    return [run.metrics for run in runs]


def run_batch(scenarios: Sequence[Scenario], *, nthread: int | None = None) -> list[BatchRun]:
    """Returns the :class:`BatchRun` of each scenario (see :func:`simulate_batch`).

    A MuJoCo error in one simulation is that run's ``error``, not an exception.
    """
    wall0 = time.perf_counter()
    scenarios = list(scenarios)
    _check(scenarios)
    loop = _BatchLoop(scenarios, nthread)
    loop.run()
    wall = time.perf_counter() - wall0
    return loop.results(wall)


def _check(scenarios: list[Scenario]) -> None:
    if not scenarios:
        raise ValueError("simulate_batch needs at least one scenario")
    key = batch_key(scenarios[0])
    for s in scenarios:
        reason = ideal_reason(s)
        if reason:
            raise ValueError(f"{s.name}: not an ideal scenario ({reason}); use twr.sim.simulate")
        if batch_key(s) != key:
            raise ValueError(
                f"{s.name}: differs from {scenarios[0].name} in more than the robot start, "
                "speed and reference; batch scenarios of one batch_key together"
            )
    c = scenarios[0].controller
    if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
        raise ConfigError(
            "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
            "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
        )


class _BatchLoop:
    """The loop of :func:`twr.sim.simulate` over N robots, their inner loops compiled."""

    def __init__(self, scenarios: list[Scenario], nthread: int | None):
        self.scenarios = scenarios
        first = scenarios[0]
        sim, c = first.simulation, first.controller
        n = self.n = len(scenarios)
        # The plant of the first scenario designs what every robot of the batch shares:
        # nominal robot, balance gain, command limits and shaper, exactly as simulate().
        plant = BalancingPlant(first)
        if plant.robust or plant.robot is not plant.nominal:
            raise ValueError(f"{first.name}: the plant runs its robust loop; use twr.sim.simulate")
        library = compiled.load()
        if library is None:
            raise ValueError(f"no compiled inner loop ({compiled.failure()}); use twr.sim.simulate")
        self.controller = tracking_controller(first, accel_max=plant.limits.braking_accel)
        self.dt = sim.timestep
        self.steps_per_update = round(1.0 / (c.rate_hz * sim.timestep))
        self.total_steps = max(1, round(first.duration / sim.timestep))
        self.n_updates = -(-self.total_steps // self.steps_per_update)  # integer ceiling

        # One MjData per robot, each reset exactly as BalancingPlant.reset resets its
        # robot (a copy of the plant's data after its reset), and its loop state likewise.
        robot = plant.robot
        datas = []
        for s in scenarios:
            plant.reset(np.asarray(s.robot.start, dtype=float), s.robot.speed)
            datas.append(copy.copy(robot.data))
        self.datas = datas
        threads = (os.cpu_count() or 1) if nthread is None else int(nthread)
        self.inner = compiled.BatchLoop(
            plant.inner_loop_params(), robot.model, datas, library, threads
        )
        for i, s in enumerate(scenarios):
            speed = float(s.robot.speed)
            self.inner.set_state(i, shaper_v=speed, lead_state=speed)
        self.inner.read()

        self.command = np.full((n, 2), np.nan)
        self.live = np.ones(n, dtype=bool)  # not fallen, not failed
        self.fall_time = np.full(n, np.nan)
        self.fall_reason = [""] * n
        self.error = [""] * n
        self.log = np.full((n, self.n_updates + 1, _N_COLUMNS), np.nan)
        self.end = np.full(n, -1)  # index of each robot's last log row
        self._reference_tables()

    def _reference_tables(self) -> None:
        """Tabulates TWR-B's posture and velocities at the outer updates, per distinct reference."""
        spu, total = self.steps_per_update, self.total_steps
        steps = [min(k * spu, total) for k in range(self.n_updates + 1)]
        # Snapped to the step grid exactly as simulate() does.
        self.t = np.array([round(step * self.dt, 9) for step in steps])
        tables: dict[Any, tuple[Array, Array]] = {}
        which = []
        for s in self.scenarios:
            if s.reference not in tables:
                ref = s.reference.build()
                tables[s.reference] = (
                    np.array([ref.posture(t) for t in self.t.tolist()]),
                    np.array([ref.velocity(t) for t in self.t.tolist()]),
                )
            which.append(s.reference)
        self.ref_posture = np.stack([tables[r][0] for r in which], axis=1)  # (k, n, 3)
        self.ref_velocity = np.stack([tables[r][1] for r in which], axis=1)  # (k, n, 2)

    def posture(self) -> Array:
        """Returns (n, 3) axle-midpoint postures, heading in (-pi, pi], as Robot.posture."""
        out = self.inner.out[:, :3].copy()
        out[:, 2] = wrap_angle(out[:, 2])  # atan2 gives [-pi, pi]; -pi becomes pi
        return out

    # -- the loop -----------------------------------------------------------------------------

    def run(self) -> None:
        spu, total = self.steps_per_update, self.total_steps
        for k in range(self.n_updates + 1):
            step = min(k * spu, total)
            done = step >= total
            open_rows = self.end < 0
            if not open_rows.any():
                break
            pa = self.posture()
            pb = self.ref_posture[k]
            self.command[:] = np.nan
            if not done and self.live.any():
                idx = slice(None) if self.live.all() else np.flatnonzero(self.live)
                vb, wb = self.ref_velocity[k, idx, 0], self.ref_velocity[k, idx, 1]
                self.command[idx] = self.controller.command(pa[idx], pb[idx], vb, wb)
            self._record(k, pa, pb, open_rows)
            closing = open_rows & (~self.live | done)
            self.end[closing] = k
            if done or not self.live.any():
                break
            self.inner.advance(self.command, min(spu, total - step))
            self._falls()

    def _record(self, k: int, pa: Array, pb: Array, rows: Array) -> None:
        inner = self.inner
        e_psi = wrap_angle(pb[:, 2] - pa[:, 2])  # B - A, eqs. (6)-(7)
        values = np.column_stack(
            [
                pb[:, 0] - pa[:, 0],
                pb[:, 1] - pa[:, 1],
                e_psi,
                inner.out[:, 3],
                inner.column("torque_left"),
                inner.column("torque_right"),
                self.command,
            ]
        )
        self.log[rows, k] = values[rows]

    def _falls(self) -> None:
        """Stops the robots whose inner loop reported a fall or a MuJoCo error."""
        status = self.inner.status
        new = self.live & (status != 0)
        if not new.any():
            return
        steps = self.inner.column("physics_steps")
        for i in np.flatnonzero(new).tolist():
            self.live[i] = False
            # The plant's clock, from its step count (MuJoCo may reset data.time).
            self.fall_time[i] = round(int(steps[i]) * self.dt, 9)
            code = int(status[i])
            if code == compiled.MUJOCO_ERROR:
                self.error[i] = f"MuJoCo error: {self.inner.message(i)}"
            else:
                pitch = float(self.inner.column("fall_pitch")[i])
                names = warning_counts(self.datas[i])
                self.fall_reason[i] = compiled.fall_reason(code, pitch, names)

    # -- results ------------------------------------------------------------------------------

    def _end_at_fall(self, i: int, t: Array, rows: Array) -> tuple[Array, Array]:
        """Returns the log of fallen robot ``i`` with its last row moved to the fall time,
        as twr.sim.simulate logs it (the robot is frozen from the fall on)."""
        k = self.end[i]
        fall = float(self.fall_time[i])
        pb_grid = self.ref_posture[k, i]
        last = rows[-1]
        pa = pb_grid - last[[_E_X, _E_Y, _E_PSI]]  # the error is B - A
        pb = self.scenarios[i].reference.build().posture(fall)
        t, rows = t.copy(), rows.copy()
        t[-1] = fall
        rows[-1, [_E_X, _E_Y, _E_PSI]] = posture_error(pa, pb)
        return t, rows

    def results(self, wall: float) -> list[BatchRun]:
        """Returns the runs; each robot's wall time is its share of the batch's."""
        share = wall / self.n
        out = []
        for i, s in enumerate(self.scenarios):
            if self.error[i]:
                out.append(BatchRun(s, None, error=self.error[i]))
                continue
            rows = self.log[i, : self.end[i] + 1]
            t = self.t[: self.end[i] + 1]
            if self.fall_reason[i]:
                t, rows = self._end_at_fall(i, t, rows)
            log = {
                "t": t,
                "e_x": rows[:, _E_X],
                "e_y": rows[:, _E_Y],
                "e_psi": rows[:, _E_PSI],
                "pitch": rows[:, _PITCH],
                "torque_left": rows[:, _TAU_L],
                "torque_right": rows[:, _TAU_R],
                "v_cmd": rows[:, _V_CMD],
                "w_cmd": rows[:, _W_CMD],
            }
            fell = bool(self.fall_reason[i])
            column = self.inner.column
            inner = int(column("inner_updates")[i])
            saturated = int(column("saturated_updates")[i])
            metrics = met.compute(
                log,
                scenario=s.name,
                plant="mujoco",
                controller=self.controller.kind,
                fell=fell,
                fall_time_s=float(self.fall_time[i]) if fell else None,
                saturation_fraction=saturated / inner if inner else 0.0,
                wall_time_s=share,
                peak_pitch_rad=float(column("peak_pitch")[i]),
                peak_torque_nm=float(column("peak_torque")[i]),
            )
            out.append(BatchRun(s, metrics, fall_reason=self.fall_reason[i]))
        return out

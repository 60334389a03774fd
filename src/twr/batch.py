"""Many ideal scenarios at once: whole closed loops in C, robots spread over threads.

:func:`twr.sim.simulate` with :class:`~twr.balancing_plant.BalancingPlant` pays a
Python outer loop per robot and designs a plant per run. Here N robots share one
plant design, and each runs its whole closed loop in one C call: its own
``MjData``, the compiled inner loop of :mod:`twr.compiled` (the same C code that
single runs use) and a C twin of the tracking law's float path
(``TrackingController._command_single``), fed with tables of TWR-B's posture and
velocities and the law's u_q and K at every outer update, tabulated here in Python
from the controller itself (:meth:`~twr.tracking.PaperController.linear_terms`).
Robots are spread over POSIX threads; ``twr sweep`` runs one thread per worker
process.

The semantics are those of ``simulate(scenario, plant="mujoco")``, update by
update: the same nominal robot, balance gain and command limits, the same reset
(a copy of the plant's data after its reset), outer (``controller.rate_hz``),
inner (``simulation.inner_rate_hz``) and physics timing, the same fall rules
(pitch beyond the limit or a non-finite state at an inner update, a MuJoCo
warning after a physics call) and the same log rows, of which only the columns
:func:`twr.metrics.compute` reads are kept. A fallen robot is frozen (no longer
stepped); its log ends at the fall, as in the sequential loop. The metrics equal
the sequential run's bit for bit (``tests/test_batch.py``).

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
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from twr import compiled
from twr import metrics as met
from twr.balancing_plant import BalancingPlant
from twr.errors import ConfigError
from twr.kinematics import Array
from twr.robot import warning_counts
from twr.scenario import Scenario
from twr.sim import (
    compiled_law,
    compiled_law_table,
    fall_grid_time,
    fall_row,
    grid_times,
    tracking_controller,
    update_grid,
)

# Log columns kept per robot and outer update: what twr.metrics.compute reads.
# (The posture of A is kept for the last row of a fall: see twr.sim.fall_row.)
_COLUMNS = ("e_x", "e_y", "e_psi", "pitch", "torque_left", "torque_right", "v_cmd", "w_cmd")
_COLUMNS += ("x_a", "y_a", "psi_a")
_E_X, _E_Y, _E_PSI, _PITCH, _TAU_L, _TAU_R, _V_CMD, _W_CMD = range(8)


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
    plant = _take_plant(scenarios[0])
    loop = _BatchLoop(scenarios, nthread, plant)
    loop.run()
    _put_plant(scenarios[0], plant)  # not after an exception: the next batch builds its own
    wall = time.perf_counter() - wall0
    return loop.results(wall)


# --- plant designs, kept per process ----------------------------------------------------------
# The batches of a sweep share a few batch_keys, and designing a plant (the model loaded,
# the LQR) took a fresh worker process 50-100 ms, 1-3 % of a 32-robot batch
# (BENCHMARKS.md). A batch only resets the plant and copies its data, never steps it,
# so one plant serves every batch of its key. It is taken out while a batch uses it
# (concurrent batches never share one) and put back after; the last _KEEP are kept.
_KEEP = 4
_PLANTS: OrderedDict[Scenario, BalancingPlant] = OrderedDict()
_PLANTS_LOCK = threading.Lock()


def _take_plant(scenario: Scenario) -> BalancingPlant:
    with _PLANTS_LOCK:
        plant = _PLANTS.pop(batch_key(scenario), None)
    return plant if plant is not None else BalancingPlant(scenario)


def _put_plant(scenario: Scenario, plant: BalancingPlant) -> None:
    key = batch_key(scenario)
    with _PLANTS_LOCK:
        _PLANTS[key] = plant
        _PLANTS.move_to_end(key)
        while len(_PLANTS) > _KEEP:
            _PLANTS.popitem(last=False)


def prepare(scenario: Scenario) -> None:
    """Designs the plant of ``scenario``'s batch_key now, for the batches that follow in
    this process and in processes forked from it (``twr sweep`` calls it before its
    workers start, so that they inherit the design instead of each making its own)."""
    _put_plant(scenario, _take_plant(scenario))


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

    def __init__(
        self, scenarios: list[Scenario], nthread: int | None, plant: BalancingPlant | None = None
    ):
        self.scenarios = scenarios
        first = scenarios[0]
        n = self.n = len(scenarios)
        # The plant of the first scenario (or of its batch_key, kept from an earlier
        # batch) designs what every robot of the batch shares: nominal robot, balance
        # gain, command limits and shaper, exactly as simulate().
        plant = plant if plant is not None else BalancingPlant(first)
        if plant.robust or plant.robot is not plant.nominal:
            raise ValueError(f"{first.name}: the plant runs its robust loop; use twr.sim.simulate")
        library = compiled.load()
        if library is None:
            raise ValueError(f"no compiled inner loop ({compiled.failure()}); use twr.sim.simulate")
        self.controller = tracking_controller(first, accel_max=plant.limits.braking_accel)
        self.dt = first.simulation.timestep
        self.steps_per_update, self.total_steps, self.n_updates = update_grid(first)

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

        self.fall_time = np.full(n, np.nan)
        self.fall_reason = [""] * n
        self.error = [""] * n
        self.log: Array | None = None  # (n, updates + 1, _COLUMNS) once run
        self.end: Array | None = None  # index of each robot's last log row
        updates = range(self.n_updates + 1)
        self.t = np.array(grid_times(updates, self.dt, self.steps_per_update, self.total_steps))

    def _law(self) -> tuple[dict[str, object], list[Array]]:
        """Returns the tracking law's constants and each robot's table for the C loop
        (one table per distinct reference)."""
        law = compiled_law(self.controller)
        if law is None:
            raise ValueError(f"no compiled law for {self.controller.kind!r}; use twr.sim.simulate")
        t = self.t.tolist()
        tables: dict[Any, Array] = {}
        for s in self.scenarios:
            if s.reference not in tables:
                tables[s.reference] = compiled_law_table(self.controller, s.reference.build(), t)
        return law, [tables[s.reference] for s in self.scenarios]

    # -- the loop -----------------------------------------------------------------------------

    def run(self) -> None:
        """Runs every robot to its end or fall, the whole closed loop in C."""
        law, tables = self._law()
        self.log, self.end = self.inner.run_closed(
            law, tables, self.n_updates, self.steps_per_update, self.total_steps, _COLUMNS
        )
        status = self.inner.status
        steps = self.inner.column("physics_steps")
        for i in np.flatnonzero(status != 0).tolist():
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
        t, rows = t.copy(), rows.copy()
        t[-1] = fall_grid_time(float(self.fall_time[i]), self.dt)
        fall_row(rows[-1], t[-1], self.scenarios[i].reference.build(), _COLUMNS)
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

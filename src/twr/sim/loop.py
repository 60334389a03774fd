"""The simulation loop: where the tracking controller, the reference and a plant meet.

The outer (tracking) loop runs at ``controller.rate_hz``. At each update it reads
TWR-A's posture from the plant and TWR-B's from the reference, computes the
command ``(v_a, w_a)`` and holds it while the plant advances one outer period.
What happens inside that period is the plant's business: the ideal unicycle
moves along the exact arc (:mod:`twr.sim.kinematic`); the balancing robot runs
its inner loop and physics at their own rates (:mod:`twr.sim.balancing`).

The log holds one row per outer update, plus the final state, with the columns of
:data:`twr.sim.runlog.LOG_COLUMNS`.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twr.config import PLANTS, Scenario, ignored_tables
from twr.control import shaping
from twr.control.laws import heading_gain_limit, make_controller
from twr.control.observation import Controller, Observation
from twr.core.errors import ConfigError, TwrWarning
from twr.core.kinematics import Array
from twr.sim import metrics as met
from twr.sim.kinematic import KinematicPlant
from twr.sim.plant import Plant
from twr.sim.runlog import LOG_COLUMNS, add_errors, record
from twr.sim.runlog import write_log_csv as _write_log

__all__ = ["LOG_COLUMNS", "Controller", "Plant", "RunResult", "simulate", "write_log_csv"]


@dataclass
class RunResult:
    """A finished run: its log (columns of :data:`LOG_COLUMNS`) and its metrics."""

    scenario: Scenario
    plant: str
    log: dict[str, Array]
    metrics: dict[str, Any]
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def fell(self) -> bool:
        """Returns whether the robot fell."""
        return bool(self.metrics["fell"])


def make_plant(name: str, scenario: Scenario) -> Plant:
    """Returns a fresh plant of that name for the scenario."""
    if name == "kinematic":
        ignored = ignored_tables(scenario)
        if ignored:
            warnings.warn(
                f"the kinematic plant ignores {', '.join(ignored)}: it executes commands exactly",
                TwrWarning,
                stacklevel=3,
            )
        c = scenario.controller
        return KinematicPlant(scenario.simulation.timestep, v_max=c.v_max, w_max=c.w_max)
    if name == "mujoco":
        from twr.sim.balancing import BalancingPlant  # imports MuJoCo only when used

        return BalancingPlant(scenario)
    raise ConfigError("plant", f"unknown {name!r}; allowed: {', '.join(PLANTS)}")


def tracking_controller(
    scenario: Scenario, plant: Plant | None = None, reference: Any = None
) -> Controller:
    """Returns the scenario's tracking controller for ``plant``.

    A plant that cannot accelerate at will (one with ``limits``) gives the braking
    bound; one with a yaw response of its own (``response_delays``) gives the heading
    gain's limit; ``preview`` also takes the plant's response delays and, there only,
    a window (``controller.preview_s``, or the time to reach ``v_max`` at the lean
    limit).
    """
    c = scenario.controller
    if plant is None:
        plant = make_plant("kinematic", scenario)
    limits = plant.limits
    accel = limits.braking_accel
    period = steps_per_update(scenario) * scenario.simulation.timestep
    delays = plant.response_delays()
    speed_delay, yaw_delay = delays if delays is not None else (0.0, 0.0)
    heading_gain = heading_gain_limit(period, yaw_delay) if delays is not None else math.inf
    preview = {}
    if c.kind == "preview":
        window = 0.0
        if math.isfinite(limits.accel_max):
            window = c.preview_s if c.preview_s is not None else c.v_max / limits.accel_max
        preview = {
            "window": window,
            "speed_delay": speed_delay,
            "yaw_delay": yaw_delay,
        }
    return make_controller(
        c.kind, Q=c.Q, R=c.R, gains=c.gains, v_max=c.v_max, w_max=c.w_max, accel_max=accel,
        heading_gain_max=heading_gain, **preview,
    )  # fmt: skip


def reference_violations(scenario: Scenario, plant: Plant, reference: Any) -> list[str]:
    """Returns what of the run's reference ``plant`` cannot follow (empty: feasible).

    A plant with ``limits`` (the balancing robot) is held to all of them; another to
    the scenario's ``v_max`` and ``w_max``.
    """
    return shaping.reference_violations(
        reference.segments, scenario.duration, plant.limits, periodic=reference.periodic
    )


def steps_per_update(scenario: Scenario) -> int:
    """Returns the physics steps per outer update."""
    return round(1.0 / (scenario.controller.rate_hz * scenario.simulation.timestep))


def update_grid(scenario: Scenario) -> tuple[int, int, int]:
    """Returns (physics steps per outer update, physics steps of the run, outer updates)."""
    dt = scenario.simulation.timestep
    per_update = steps_per_update(scenario)
    total_steps = max(1, round(scenario.duration / dt))
    return per_update, total_steps, -(-total_steps // per_update)  # ceiling


def simulate(
    scenario: Scenario,
    *,
    plant: str | Plant = "mujoco",
    controller: Controller | None = None,
    progress: Callable[[float], None] | None = None,
    on_update: Callable[[float, Plant, Array], None] | None = None,
) -> RunResult:
    """Runs the scenario to its end (or the robot's fall) and returns log and metrics.

    Parameters
    ----------
    plant
        ``"mujoco"``, ``"kinematic"`` or a plant object.
    controller
        The tracking law; None for the scenario's ``[controller]``. Any object with
        ``command(posture_a, posture_b, v_b, w_b) -> (v, w)`` (:class:`Controller`).
    progress
        Called with the fraction done, about 100 times per run.
    on_update
        Called at each outer update with (t, plant, posture of B); used to render.
    """
    wall0 = time.perf_counter()  # the run's cost includes designing the plant's inner loop
    plant_obj = make_plant(plant, scenario) if isinstance(plant, str) else plant
    reference = scenario.reference.build()
    violations = reference_violations(scenario, plant_obj, reference)
    for line in violations:
        warnings.warn(f"reference infeasible {line}", TwrWarning, stacklevel=2)
    if controller is None:
        controller = tracking_controller(scenario, plant_obj, reference)
    if not callable(getattr(controller, "command", None)):
        raise ConfigError("controller", "needs a method command(posture_a, posture_b, v_b, w_b)")
    plant_obj.reset(np.asarray(scenario.robot.start, dtype=float), scenario.robot.speed)
    reset = getattr(controller, "reset", None)
    if callable(reset):
        reset()
    loop = OuterLoop(scenario, plant_obj, reference)
    _run(loop, controller, progress, on_update)
    wall = time.perf_counter() - wall0
    log = loop.log()
    name = getattr(controller, "kind", "") or type(controller).__name__
    metrics = loop.metrics(log, scenario, name, wall, violations)
    extras = {"fall_reason": plant_obj.fall_reason, "infeasible": violations}
    return RunResult(
        scenario=scenario, plant=plant_obj.name, log=log, metrics=metrics, extras=extras
    )


class OuterLoop:
    """The outer loop of one run, one update at a time: what :func:`simulate` and the
    Gymnasium environment (:mod:`twr.env.tracking`) both step.

    Per update: :meth:`observe` reads TWR-A's posture from the plant and TWR-B's from
    the reference at the update's time, snapped to the physics step grid; :meth:`act`
    logs the row with the command and, unless the run has ended, holds the command
    while the plant advances one outer period. :attr:`done` is set at the end of the
    run or at the plant's fall, whose row is at the fall, not at the grid.
    """

    def __init__(self, scenario: Scenario, plant: Plant, reference: Any):
        self.plant, self.reference = plant, reference
        self.dt = scenario.simulation.timestep
        self.steps_per_update, self.total_steps, updates = update_grid(scenario)
        self.rows = np.full((updates + 1, len(LOG_COLUMNS)), np.nan)
        # What the tracking law sees of TWR-A: the true posture, or a plant's noisy
        # measurement. The log and the metrics always use the true one.
        self._measured = plant.measured_posture if plant.pose_noisy else None
        self.k = self.step = 0

    def observe(self) -> None:
        """Reads the state of the current update into ``t``, ``pa``, ``pb``, ``vb``,
        ``wb``, ``seen`` (what the law sees of A), ``readings`` and ``done``."""
        plant = self.plant
        self.t = t = round(self.step * self.dt, 9)  # segment ends land on the grid
        self.pa = plant.posture().tolist()
        xb, yb, psib, self.vb, self.wb = self.reference.state(t)
        self.pb = [xb, yb, psib]
        self.readings = plant.readings()
        self.done = self.step >= self.total_steps or plant.fell
        measured = self._measured
        self.seen = (
            self.pa if self.done or measured is None else measured(np.array(self.pa)).tolist()
        )

    def observation(self) -> Observation:
        """Returns what the tracking law sees at the current update."""
        return Observation(
            self.t, tuple(self.seen), tuple(self.pb), self.vb, self.wb, self.reference
        )

    def act(self, u: Sequence[float]) -> None:
        """Logs the current row with the command ``u``; unless done, advances the plant."""
        record(self.rows[self.k], self.t, self.pa, self.pb, self.vb, self.wb, u, self.readings)
        if self.done:
            return
        plant = self.plant
        n = min(self.steps_per_update, self.total_steps - self.step)
        plant.advance(*plant.limit_command(float(u[0]), float(u[1])), n)
        self.step += n
        if plant.fell and plant.fall_time is not None:
            # The physics stopped at the fall: the last row is there, not at the grid.
            self.step = round(plant.fall_time / self.dt)
        self.k += 1

    def log(self) -> dict[str, Array]:
        """Returns the log of the rows so far, posture errors filled in."""
        rows = self.rows[: self.k + 1].copy()
        add_errors(rows)
        return {name: rows[:, i] for i, name in enumerate(LOG_COLUMNS)}

    def metrics(
        self,
        log: dict[str, Array],
        scenario: Scenario,
        controller: str,
        wall: float,
        violations: list[str],
    ) -> dict[str, Any]:
        """Returns the run's metrics from its ``log``."""
        plant = self.plant
        return met.compute(
            log,
            scenario=scenario.name,
            plant=plant.name,
            controller=controller,
            engine=plant.engine,
            fell=plant.fell,
            fall_time_s=plant.fall_time,
            saturation_fraction=plant.saturation_fraction(),
            wall_time_s=wall,
            # Peaks seen between log rows by a plant with a faster inner loop.
            peak_pitch_rad=plant.peak_pitch,
            peak_torque_nm=plant.peak_torque,
            reference_feasible=not violations,
        )  # fmt: skip


def _run(
    loop: OuterLoop,
    controller: Controller,
    progress: Callable[[float], None] | None,
    on_update: Callable[[float, Plant, Array], None] | None,
) -> None:
    """Runs the outer loop to the end or the fall."""
    report_every = max(1, (len(loop.rows) - 1) // 100)
    while True:
        loop.observe()
        if loop.done:
            u = (math.nan, math.nan)
        else:
            u = controller.command(loop.observation())
        loop.act(u)
        if on_update is not None:
            on_update(loop.t, loop.plant, np.array(loop.pb))
        if loop.done:
            return
        if progress is not None and loop.k % report_every == 0:
            progress(loop.step / loop.total_steps)


def write_log_csv(result: RunResult, path: str) -> None:
    """Writes the run log as CSV with a header naming each column and its unit."""
    _write_log(result.log, path)

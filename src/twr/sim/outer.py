"""The outer loop of one run, one update at a time: what :func:`twr.sim.run.simulate` and
the Gymnasium environment (:mod:`twr.env.tracking`) both step.

At each update it reads TWR-A's posture from the plant and TWR-B's from the reference
at the update's time, on the physics step grid, logs a row, and holds the law's command
while the plant advances one outer period. What happens inside that period is the
plant's business: the ideal unicycle moves along the exact arc; the balancing robot runs
its inner loop and physics at their own rates.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from twr.control.observation import Observation, ReferenceView
from twr.core import timing
from twr.core.kinematics import Array
from twr.sim import metrics as met
from twr.sim.plant import Plant
from twr.sim.runlog import LOG_COLUMNS, add_errors, record


class OuterLoop:
    """The outer loop of one run.

    Per update: :meth:`observe` reads the state at the update's time into ``t``, ``pa``
    (TWR-A's true posture), ``pb``, ``vb``, ``wb``, ``seen`` (what the law sees of A),
    ``readings`` and ``done``; :meth:`act` logs the row with the command and, unless the
    run has ended, holds the command, limited by the plant, while the plant advances one
    outer period. :attr:`done` is set at the end of the run or at the plant's fall, whose
    row is at the fall, not on the grid.

    Parameters
    ----------
    plant
        The plant, already reset to the run's start.
    reference
        TWR-B's trajectory.
    duration
        Simulated time of the run, s.
    steps_per_update
        Physics steps per outer update (:func:`twr.core.timing.rate_steps` of the law's rate).
    """

    def __init__(
        self, plant: Plant, reference: ReferenceView, *, duration: float, steps_per_update: int
    ):
        self.plant, self.reference = plant, reference
        self.dt = plant.timestep
        self.steps_per_update = steps_per_update
        self.total_steps = timing.run_steps(duration, self.dt)
        updates = -(-self.total_steps // steps_per_update)  # ceiling
        self.rows = np.full((updates + 1, len(LOG_COLUMNS)), np.nan)
        # What the tracking law sees of TWR-A: the true posture, or a plant's noisy
        # measurement. The log and the metrics always use the true one.
        self._measured = plant.measured_posture if plant.pose_noisy else None
        self.k = self.step = 0

    @property
    def period(self) -> float:
        """Returns the outer period, s."""
        return self.steps_per_update * self.dt

    def observe(self) -> None:
        """Reads the state of the current update (see the class docstring)."""
        plant = self.plant
        self.t = t = timing.grid_time(self.step, self.dt)
        self.pa = plant.posture().tolist()
        xb, yb, psib, self.vb, self.wb = self.reference.state(t)
        self.ab = self.reference.acceleration(t)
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
            self.t, tuple(self.seen), tuple(self.pb), self.vb, self.wb, self.reference, self.ab
        )

    def act(self, u: Sequence[float], accel: float = 0.0) -> None:
        """Logs the current row with the command ``u`` as the plant limits it; unless the
        run is done, advances the plant one outer period with that command held and the
        acceleration ``accel`` (m/s^2) fed forward."""
        plant = self.plant
        if not self.done:
            u = plant.limit_command(float(u[0]), float(u[1]))
        record(self.rows[self.k], self.t, self.pa, self.pb, self.vb, self.wb, u, self.readings)
        if self.done:
            return
        n = min(self.steps_per_update, self.total_steps - self.step)
        plant.advance(u[0], u[1], n, accel)
        self.step += n
        if plant.fell and plant.fall_time is not None:
            # The physics stopped at the fall: the last row is there, not at the grid.
            self.step = timing.nearest_steps(plant.fall_time, self.dt)
        self.k += 1

    def log(self) -> dict[str, Array]:
        """Returns the log of the rows so far, posture errors filled in."""
        rows = self.rows[: self.k + 1].copy()
        add_errors(rows)
        return {name: rows[:, i] for i, name in enumerate(LOG_COLUMNS)}

    def metrics(
        self, log: dict[str, Array], *, scenario: str, controller: str, wall: float,
        feasible: bool,
    ) -> dict[str, Any]:  # fmt: skip
        """Returns the run's metrics from its ``log`` (:func:`twr.sim.metrics.compute`)."""
        plant = self.plant
        return met.compute(
            log,
            scenario=scenario,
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
            reference_feasible=feasible,
        )  # fmt: skip

"""The simulation loop: where the tracking controller, the reference and a plant meet.

The outer (tracking) loop runs at ``controller.rate_hz``. At each update it reads
TWR-A's posture from the plant and TWR-B's from the reference, computes the
command ``(v_a, w_a)`` and holds it while the plant advances one outer period.
What happens inside that period is the plant's business: the ideal unicycle
moves along the exact arc; the balancing robot runs its inner loop and physics
at their own rates.

On the balancing robot with its compiled inner loop, no pose noise, one of the four
laws of :mod:`twr.tracking` and no ``on_update`` callback, the whole loop runs in C
(:mod:`twr.compiled`): a twin of this loop and of the tracking law's float path, fed
with the reference and the law's terms tabulated here per update. The run is the
same to the last bit (``tests/test_compiled.py``); only the Python loop calls
``plant.advance``.

The log holds one row per outer update, plus the final state, with the columns of
:data:`LOG_COLUMNS`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from twr import metrics as met
from twr.errors import ConfigError
from twr.kinematics import Array, posture_error_floats, unicycle_advance, wrap_angle
from twr.scenario import PLANTS, Scenario
from twr.tracking import (
    FeedforwardController,
    KanayamaController,
    PaperController,
    ScheduledController,
    TrackingController,
    make_controller,
)

LOG_COLUMNS = (
    "t",  # s
    "x_a", "y_a", "psi_a",  # TWR-A posture: m, m, rad
    "x_b", "y_b", "psi_b",  # TWR-B posture: m, m, rad
    "v_b", "w_b",  # reference velocities: m/s, rad/s
    "v_cmd", "w_cmd",  # tracking command held over the next period: m/s, rad/s
    "v_a", "w_a",  # TWR-A's measured forward velocity and yaw rate: m/s, rad/s
    "e_x", "e_y", "e_psi",  # inertial posture error B - A, eqs. (6)-(7): m, m, rad
    "pitch",  # rad, positive leaning forward (0 on the kinematic plant)
    "torque_left", "torque_right",  # N m, last inner-loop torques
)  # fmt: skip
"""Columns of the run log, in order, with their units."""


class Plant(Protocol):
    """What the loop needs of a plant."""

    name: str
    fell: bool
    fall_time: float | None

    def reset(self, posture: Array, speed: float) -> None: ...
    def posture(self) -> Array: ...
    def advance(self, v: float, w: float, steps: int) -> None: ...
    def readings(self) -> tuple[float, float, float, float, float]:
        """Returns (v_a m/s, w_a rad/s, pitch rad, torque_left N m, torque_right N m)."""
        ...

    def saturation_fraction(self) -> float: ...


class KinematicPlant:
    """The ideal unicycle of eq. (2): executes (v_a, w_a) exactly, integrated in closed form."""

    name = "kinematic"

    def __init__(self, timestep: float):
        self.timestep = timestep
        self.fell = False
        self.fall_time = None
        self._posture = np.zeros(3)
        self._vw = (0.0, 0.0)

    def reset(self, posture: Array, speed: float) -> None:
        self._posture = np.array(posture, dtype=float)
        self._vw = (float(speed), 0.0)

    def posture(self) -> Array:
        p = self._posture.copy()
        p[2] = wrap_angle(p[2])
        return p

    def advance(self, v: float, w: float, steps: int) -> None:
        # One exact arc: the held command makes the substeps redundant.
        self._posture = unicycle_advance(self._posture, v, w, steps * self.timestep)
        self._vw = (v, w)

    def readings(self) -> tuple[float, float, float, float, float]:
        return self._vw[0], self._vw[1], 0.0, 0.0, 0.0

    def saturation_fraction(self) -> float:
        return 0.0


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
        return KinematicPlant(scenario.simulation.timestep)
    if name == "mujoco":
        from twr.balancing_plant import BalancingPlant  # imports MuJoCo only when used

        return BalancingPlant(scenario)
    raise ConfigError("plant", f"unknown {name!r}; allowed: {', '.join(PLANTS)}")


def tracking_controller(scenario: Scenario, *, accel_max: float = math.inf) -> TrackingController:
    """Returns the scenario's tracking controller, for a plant that brakes at ``accel_max``."""
    c = scenario.controller
    return make_controller(
        c.kind, Q=c.Q, R=c.R, gains=c.gains, v_max=c.v_max, w_max=c.w_max, accel_max=accel_max
    )


def update_grid(scenario: Scenario) -> tuple[int, int, int]:
    """Returns (physics steps per outer update, physics steps of the run, outer updates)."""
    dt = scenario.simulation.timestep
    steps_per_update = round(1.0 / (scenario.controller.rate_hz * dt))
    total_steps = max(1, round(scenario.duration / dt))
    return steps_per_update, total_steps, -(-total_steps // steps_per_update)  # ceiling


def simulate(
    scenario: Scenario,
    *,
    plant: str | Plant = "mujoco",
    progress: Callable[[float], None] | None = None,
    on_update: Callable[[float, Plant, Array], None] | None = None,
) -> RunResult:
    """Runs the scenario to its end (or the robot's fall) and returns log and metrics.

    Parameters
    ----------
    plant
        ``"mujoco"``, ``"kinematic"`` or a plant object.
    progress
        Called with the fraction done, about 100 times per run.
    on_update
        Called at each outer update with (t, plant, posture of B); used to render.
    """
    wall0 = time.perf_counter()  # the run's cost includes designing the plant's inner loop
    plant_obj = make_plant(plant, scenario) if isinstance(plant, str) else plant
    # What the tracking law sees of TWR-A: the true posture, or a plant's noisy measurement.
    # The log and the metrics always use the true one.
    measured_posture = getattr(plant_obj, "measured_posture", None)
    # A plant that cannot accelerate at will says how fast it can (BalancingPlant.limits).
    limits = getattr(plant_obj, "limits", None)
    controller = tracking_controller(
        scenario, accel_max=limits.braking_accel if limits is not None else math.inf
    )
    reference = scenario.reference.build()
    dt = scenario.simulation.timestep
    steps_per_update, total_steps, n_updates = update_grid(scenario)

    rows = np.full((n_updates + 1, len(LOG_COLUMNS)), np.nan)
    plant_obj.reset(np.asarray(scenario.robot.start, dtype=float), scenario.robot.speed)
    controller.reset()

    report_every = max(1, n_updates // 100)
    law = None
    if on_update is None and getattr(plant_obj, "closed_loop_ready", False):
        law = compiled_law(controller)
    grid = {"dt": dt, "steps_per_update": steps_per_update, "total_steps": total_steps}
    if law is not None:
        k = _run_compiled(
            plant_obj, controller, law, reference, rows, report_every, progress, **grid
        )
    else:
        k = _run_python(
            plant_obj, controller, reference, rows, report_every, progress, measured_posture,
            on_update, **grid,
        )  # fmt: skip
    wall = time.perf_counter() - wall0

    log = {name: rows[: k + 1, i] for i, name in enumerate(LOG_COLUMNS)}
    metrics = met.compute(
        log,
        scenario=scenario.name,
        plant=plant_obj.name,
        controller=controller.kind,
        fell=plant_obj.fell,
        fall_time_s=plant_obj.fall_time,
        saturation_fraction=plant_obj.saturation_fraction(),
        wall_time_s=wall,
        # Peaks seen between log rows by a plant with a faster inner loop.
        peak_pitch_rad=getattr(plant_obj, "peak_pitch", 0.0),
        peak_torque_nm=getattr(plant_obj, "peak_torque", 0.0),
    )
    extras = {"fall_reason": getattr(plant_obj, "fall_reason", "")}
    return RunResult(
        scenario=scenario, plant=plant_obj.name, log=log, metrics=metrics, extras=extras
    )


def _run_python(
    plant_obj: Plant,
    controller: TrackingController,
    reference: Any,
    rows: Array,
    report_every: int,
    progress: Callable[[float], None] | None,
    measured_posture: Callable[[Array], Array] | None,
    on_update: Callable[[float, Plant, Array], None] | None,
    *,
    dt: float,
    steps_per_update: int,
    total_steps: int,
) -> int:
    """Runs the loop in Python, filling ``rows``; returns the index of the last row."""
    step = 0
    k = 0
    while True:
        t = round(step * dt, 9)  # snap to the step grid so segment ends land exactly
        pa = plant_obj.posture()
        pb = reference.posture(t)
        vb, wb = reference.velocity(t)
        done = step >= total_steps or plant_obj.fell
        if done:
            u = (math.nan, math.nan)
        else:
            seen = pa if measured_posture is None else measured_posture(pa)
            u = controller.command(seen, pb, vb, wb)
        _record(rows[k], t, pa, pb, vb, wb, u, plant_obj.readings())
        if on_update is not None:
            on_update(t, plant_obj, pb)
        if done:
            break
        n = min(steps_per_update, total_steps - step)
        plant_obj.advance(float(u[0]), float(u[1]), n)
        step += n
        if plant_obj.fell and plant_obj.fall_time is not None:
            # The physics stopped at the fall: the last row is there, not at the grid.
            step = round(plant_obj.fall_time / dt)
        k += 1
        if progress is not None and k % report_every == 0:
            progress(step / total_steps)
    return k


def _run_compiled(
    plant: Any,
    controller: TrackingController,
    law: dict[str, object],
    reference: Any,
    rows: Array,
    report_every: int,
    progress: Callable[[float], None] | None,
    *,
    dt: float,
    steps_per_update: int,
    total_steps: int,
) -> int:
    """Runs the loop in C (``plant.run_closed``), filling ``rows``; returns the index of
    the last row. One call per ``report_every`` updates: each reports progress, Ctrl-C
    is seen between two, and the law's table is made for those updates only."""
    n_rows = len(rows)
    first = 0
    while True:
        last = min(first + report_every, n_rows)
        t = grid_times(range(first, last), dt, steps_per_update, total_steps)
        table = compiled_law_table(controller, reference, t)
        end = plant.run_closed(law, table, (first, last), steps_per_update, total_steps, rows)
        done = last if end < 0 else end + 1
        rows[first:done, 0] = t[: done - first]  # C leaves the time to this grid
        if end >= 0:
            break
        first = last
        if progress is not None:  # where the Python loop stands after update first - 1
            step = (
                round(plant.fall_time / dt)
                if plant.fell
                else min(first * steps_per_update, total_steps)
            )
            progress(step / total_steps)
    if plant.fell and plant.fall_time is not None:
        # The last row is at the fall, as the Python loop logs it, not at the grid.
        fall_row(rows[end], fall_grid_time(plant.fall_time, dt), reference)
    return end


def grid_times(updates: range, dt: float, steps_per_update: int, total_steps: int) -> list[float]:
    """Returns the times of these outer updates, s, snapped to the step grid as the
    Python loop snaps them (its ``t = round(step * dt, 9)``)."""
    return [round(min(k * steps_per_update, total_steps) * dt, 9) for k in updates]


def fall_grid_time(fall_time: float, dt: float) -> float:
    """Returns the time of a fallen run's last log row: the fall, on the step grid."""
    return round(round(fall_time / dt) * dt, 9)


def fall_row(row: Array, t: float, reference: Any, columns: tuple[str, ...] = LOG_COLUMNS) -> None:
    """Moves the last log row of a frozen, fallen robot to time ``t``, as the loop logs
    it: TWR-B's posture and velocities there, and the posture error to them. ``row``
    holds ``columns`` (of :data:`LOG_COLUMNS`; x_a, y_a and psi_a among them)."""
    i = {name: j for j, name in enumerate(columns)}
    a = (float(row[i["x_a"]]), float(row[i["y_a"]]), float(row[i["psi_a"]]))
    b = tuple(np.asarray(reference.posture(t), dtype=float).tolist())
    v_b, w_b = reference.velocity(t)
    e_x, e_y, e_psi = posture_error_floats(a, b)
    values = {"t": t, "x_b": b[0], "y_b": b[1], "psi_b": b[2], "v_b": v_b, "w_b": w_b}
    values.update(e_x=e_x, e_y=e_y, e_psi=e_psi)
    for name, value in values.items():
        if name in i:
            row[i[name]] = value


def compiled_law(controller: TrackingController) -> dict[str, object] | None:
    """Returns the constants of ``controller``'s law for the C loop, or None if it has none.

    Only the four laws of :mod:`twr.tracking` themselves have a C twin: a subclass may
    have changed the law, so it runs in the Python loop.
    """
    if type(controller) not in _COMPILED_LAWS:
        return None
    kanayama = isinstance(controller, KanayamaController)
    from twr import compiled

    return {
        "kind": compiled.LAW_KANAYAMA if kanayama else compiled.LAW_LINEAR,
        "v_max": controller.v_max,
        "w_max": controller.w_max,
        "accel_max": controller.accel_max,
        "gains": controller.gains if kanayama else (0.0, 0.0, 0.0),
    }


_COMPILED_LAWS = (PaperController, FeedforwardController, ScheduledController, KanayamaController)


def compiled_law_table(controller: TrackingController, reference: Any, t: list[float]) -> Array:
    """Returns the C loop's table for outer updates at times ``t``: TWR-B's posture and
    velocities there (``reference``, built), and for the linear laws their u_q and K."""
    from twr import compiled

    posture = np.array([reference.posture(x) for x in t])
    velocity = np.array([reference.velocity(x) for x in t])
    rows = len(t)
    u_q, k = np.zeros((rows, 2)), np.zeros((rows, 6))
    if isinstance(controller, PaperController):
        for j, (v_b, w_b) in enumerate(velocity.tolist()):
            (u_q[j, 0], u_q[j, 1]), gain = controller.linear_terms(v_b, w_b)
            k[j] = np.ravel(gain)
    columns = {"xb": posture[:, 0], "yb": posture[:, 1], "psib": posture[:, 2]}
    columns.update(vb=velocity[:, 0], wb=velocity[:, 1], vq=u_q[:, 0], wq=u_q[:, 1], k=k)
    return compiled.law_table(columns, rows)


def _record(
    row: Array,
    t: float,
    pa: Array,
    pb: Array,
    vb: float,
    wb: float,
    u: Array | tuple[float, float],
    readings: tuple[float, float, float, float, float],
) -> None:
    # Plain floats and one row assignment: this runs at every outer update.
    a = tuple(np.asarray(pa, dtype=float).tolist())
    b = tuple(np.asarray(pb, dtype=float).tolist())
    e_x, e_y, e_psi = posture_error_floats(a, b)  # B - A, eqs. (6)-(7)
    v_a, w_a, pitch, torque_left, torque_right = readings
    values = {
        "t": t,
        "x_a": a[0], "y_a": a[1], "psi_a": a[2],
        "x_b": b[0], "y_b": b[1], "psi_b": b[2],
        "v_b": vb, "w_b": wb,
        "v_cmd": u[0], "w_cmd": u[1],
        "v_a": v_a, "w_a": w_a,
        "e_x": e_x, "e_y": e_y, "e_psi": e_psi,
        "pitch": pitch,
        "torque_left": torque_left, "torque_right": torque_right,
    }  # fmt: skip
    row[:] = [values[name] for name in LOG_COLUMNS]


def write_log_csv(result: RunResult, path: str) -> None:
    """Writes the run log as CSV with a header naming each column and its unit."""
    from twr.io import atomic_write

    units = {"t": "s", "psi_a": "rad", "psi_b": "rad", "e_psi": "rad", "pitch": "rad",
             "v_b": "m/s", "v_cmd": "m/s", "v_a": "m/s", "w_b": "rad/s", "w_cmd": "rad/s",
             "w_a": "rad/s", "torque_left": "N m", "torque_right": "N m"}  # fmt: skip
    header = ",".join(f"{c} [{units.get(c, 'm')}]" for c in LOG_COLUMNS)
    data = np.column_stack([result.log[c] for c in LOG_COLUMNS])

    def write(f):
        np.savetxt(f, data, delimiter=",", header=header, comments="", fmt="%.9g")

    atomic_write(path, write, binary=False)

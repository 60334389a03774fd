"""The outer loop compiled: a built-in law on the balancing robot, updates without Python.

:func:`run_updates` is :class:`twr.sim.outer.OuterLoop`'s observe, law and act for a
range of outer updates in one compiled call: it reads TWR-A's posture from MuJoCo's
arrays, computes the built-in law's kernel (:func:`twr.control.laws.base.
bounded_command`) on the error and the law's plan, clips the command to the plant's
limits, logs the row, and advances the plant one outer period
(:func:`twr.sim.stepping.advance`, which steps MuJoCo itself). What the law reads of the
reference does not depend on the robot, so :class:`CompiledRun` takes it for every
update before the run (:meth:`twr.control.laws.base.TrackingController.plan`), with the
pose noise the plant would draw.

It is the same source as the Python loop, kernel for kernel: a run compiled and the
same run stepped from Python give the same log.
"""

from __future__ import annotations

import numpy as np

from twr.control.laws.base import TrackingController, bounded_command
from twr.core import timing
from twr.core.jit import njit
from twr.core.kinematics import body_error, wrap_angle
from twr.model.state import balance_state_of, chassis_euler
from twr.sim.inner import OK, TORQUE_LEFT, TORQUE_RIGHT
from twr.sim.outer import OuterLoop
from twr.sim.runlog import LOG_COLUMNS
from twr.sim.stepping import advance

TABLE_COLUMNS = (
    "t", "x_b", "y_b", "psi_b", "v_b", "w_b", "v_plan", "w_plan", "offset", "accel",
    "noise_x", "noise_y", "noise_psi",
)  # fmt: skip
"""Columns of the per-update table: the update's time (s), TWR-B's posture (m, m, rad) and
velocities (m/s, rad/s), the law's plan (m/s, rad/s, m), the acceleration fed forward
(m/s^2), and the pose noise added to what the law sees (m, m, rad)."""

_T, _XB, _YB, _PSIB, _VB, _WB, _VP, _WP, _OFFSET, _ACCEL, _NX, _NY, _NPSI = range(13)
_N_TABLE = len(TABLE_COLUMNS)
POSE_NOISE = slice(_NX, _N_TABLE)
"""The per-update table's pose-noise columns."""
_COLUMNS = len(LOG_COLUMNS)
_E_X = LOG_COLUMNS.index("e_x")


@njit
def law_command(row, qpos, xmat, law_code, law_gains, braking, heading_max, limits, noisy):
    """Returns the built-in law's command at one outer update, ``(v m/s, w rad/s, a
    m/s^2)``: its kernel (:func:`twr.control.laws.base.bounded_command`) on the body-frame
    error of TWR-A's posture (``qpos`` x, y and the chassis ``xmat``'s heading, plus the
    pose noise of ``row`` when ``noisy``) from TWR-B's and the law's plan, clipped to
    ``limits`` (v_max, w_max), and the acceleration it feeds forward; ``row`` is the
    update's row of the per-update table."""
    x, y = qpos[0], qpos[1]
    psi = wrap_angle(chassis_euler(xmat)[2])
    seen = (x, y, psi)
    if noisy:
        seen = (x + row[_NX], y + row[_NY], wrap_angle(psi + row[_NPSI]))
    z1, z2, z3 = body_error(seen, (row[_XB], row[_YB], row[_PSIB]))
    v, w = bounded_command(
        law_code, law_gains, braking, heading_max, z1 - row[_OFFSET], z2, z3, row[_VP], row[_WP],
    )  # fmt: skip
    v = min(max(v, -limits[0]), limits[0])
    return v, min(max(w, -limits[1]), limits[1]), row[_ACCEL]


@njit
def log_update(row, out, qpos, xmat, qvel, io, v, w) -> None:
    """Writes the log row ``out`` (:data:`twr.sim.runlog.LOG_COLUMNS` order, the errors
    left to the caller) of one outer update: its time and TWR-B's state from ``row`` (its
    row of the per-update table), TWR-A's true posture and readings, the command held."""
    psi = wrap_angle(chassis_euler(xmat)[2])
    pitch, _, speed, yaw_rate = balance_state_of(xmat, qvel)
    out[0], out[1], out[2], out[3] = row[_T], qpos[0], qpos[1], psi
    out[4], out[5], out[6], out[7], out[8] = row[_XB], row[_YB], row[_PSIB], row[_VB], row[_WB]
    out[9], out[10], out[11], out[12] = v, w, speed, yaw_rate
    out[_E_X + 3], out[_E_X + 4], out[_E_X + 5] = pitch, io[TORQUE_LEFT], io[TORQUE_RIGHT]


@njit
def run_updates(
    m, d, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params,
    state, pushes, vectors, fixed, qpos, law_code, law_gains, braking, heading_max, limits,
    table, noisy, rows, k, k_end, step, total, per_update, until, per_inner, event,
):  # fmt: skip
    """Runs outer updates ``k`` to ``k_end`` (exclusive), or to the end of the run or a
    fall; returns (k, step, until, event, status).

    ``qpos`` is the free joint's position (x, y first); ``limits`` the (v_max, w_max) the
    plant clips the command to; ``table`` the per-update values (module constants), whose
    pose noise is added when ``noisy``;
    ``rows`` the log, one row per update in :data:`twr.sim.runlog.LOG_COLUMNS` order
    (the errors are left to the caller). An update is :func:`law_command`,
    :func:`log_update`, then :func:`twr.sim.stepping.advance` for one outer period. The
    row of the last update (the run's end or a fall) is left to the caller, who reads the
    plant then.
    """
    status = OK
    while k < k_end and step < total:
        row = table[k]
        v, w, a = law_command(
            row, qpos, xmat, law_code, law_gains, braking, heading_max, limits, noisy
        )  # fmt: skip
        log_update(row, rows[k], qpos, xmat, qvel, io, v, w)
        n = min(per_update, total - step)
        status, until, step, event = advance(
            m, d, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model,
            params, state, pushes, vectors, fixed, v, w, a, n, until, per_inner,
            step, event,
        )  # fmt: skip
        k += 1
        if status != OK:
            break
    return k, step, until, event, status


def update_table(reference, times, plan=None) -> np.ndarray:
    """Returns the per-update table (:data:`TABLE_COLUMNS`) at ``times`` (s), no pose noise:
    TWR-B's state from ``reference`` and the law's ``plan(reference, t, v_b, w_b) -> (v, w,
    offset, acceleration)`` (None: TWR-B's velocities, no offset, no acceleration)."""
    rows = []
    for t in times:
        xb, yb, psib, vb, wb = reference.state(t)
        planned = (vb, wb, 0.0, 0.0) if plan is None else plan(reference, t, float(vb), float(wb))
        rows.append((t, xb, yb, psib, vb, wb, *planned))
    table = np.zeros((len(rows), _N_TABLE))
    if rows:
        table[:, :_NX] = rows
    return table


class CompiledRun:
    """:func:`run_updates` on an outer loop: a built-in law on a plant that steps compiled.

    Parameters
    ----------
    loop
        The run's outer loop, just made (at update 0), on a balancing plant whose inner
        loop steps compiled (:attr:`twr.sim.balancing.BalancingPlant.steps_compiled`).
    law
        A built-in law (:meth:`takes`).
    plan
        The per-update table without the pose noise (:meth:`plan_table` of the loop and
        the law), for runs that share it; None: made here.
    """

    def __init__(self, loop: OuterLoop, law: TrackingController, plan: np.ndarray | None = None):
        plant = loop.plant
        self.loop, self.law, self.plant = loop, law, plant
        table = self.plan_table(loop, law) if plan is None else plan
        if plant.pose_noisy:
            table = table.copy()
            table[:, POSE_NOISE] = plant.pose_noise_draws(len(table))
        self.table = table

    @staticmethod
    def plan_table(loop: OuterLoop, law: TrackingController) -> np.ndarray:
        """Returns the per-update table of ``loop``'s updates but the pose noise: the time,
        TWR-B's state and the law's plan (:meth:`twr.control.laws.base.TrackingController.
        plan`), which depend on neither the robot nor the run's seed."""
        per, dt = loop.steps_per_update, loop.dt
        times = [timing.grid_time(k * per, dt) for k in range(len(loop.rows) - 1)]
        return update_table(loop.reference, times, law.plan)

    @staticmethod
    def takes(law: object) -> bool:
        """Returns whether ``law`` can run compiled: a built-in law whose ``command`` is
        its kernel's (a subclass that overrides ``command`` runs in Python)."""
        built_in = isinstance(law, TrackingController)
        return built_in and type(law).command is TrackingController.command

    def run(self, k_end: int) -> None:
        """Runs the updates from the loop's current one to ``k_end`` (exclusive), or to the
        end of the run or a fall, and leaves the loop and the plant where they are then."""
        loop, plant, law = self.loop, self.plant, self.law
        k_end = min(k_end, len(self.table))
        if loop.k >= k_end or loop.step >= loop.total_steps or plant.fell:
            return
        world = plant.world
        limits = plant.limits
        k, step, until, event, status = run_updates(
            *plant.kernel_views(), plant.robot.root_qpos, *law.kernel_inputs,
            np.array([limits.v_max, limits.w_max]), self.table, plant.pose_noisy, loop.rows,
            loop.k, k_end,
            world.steps, loop.total_steps, loop.steps_per_update, plant.until_inner,
            plant.steps_per_inner, world.next_event,
        )  # fmt: skip
        self.moved_to(k, step, until, event, status)

    def moved_to(self, k: int, step: int, until: int, event: int, status: int) -> None:
        """Takes where a compiled caller of the kernels left the run into the loop and the
        plant (:func:`moved_to`)."""
        moved_to(self.loop, k, step, until, event, status)


def moved_to(loop: OuterLoop, k: int, step: int, until: int, event: int, status: int) -> None:
    """Takes where a compiled caller of the kernels left a run (the update ``k``, the
    physics step, the steps to the next inner update, the next push event, the status of
    :mod:`twr.sim.inner`) into its ``loop`` and the loop's plant, the plant's arrays and
    MuJoCo's data holding the state there; a MuJoCo warning since the last inner update
    is a fall."""
    plant = loop.plant
    plant.world.moved_to(step, event)
    plant.until_inner = until
    loop.k, loop.step = k, step
    if status != OK:
        plant.fall_at(status)
    elif plant.robot.has_warning():
        plant.fall_at(None)
    if plant.fell and plant.fall_time is not None:
        loop.step = timing.nearest_steps(plant.fall_time, loop.dt)

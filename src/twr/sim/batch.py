"""Balancing-plant simulations stepped together on MuJoCo's batch engine.

A :class:`PlantBatch` holds ``n`` simulations of balancing plants
(:class:`twr.sim.balancing.BalancingPlant`) as lanes of one :class:`mujoco.batch.Batch`.
Lane ``i`` is the batch's state row ``i`` (MuJoCo's physics: positions, velocities,
controls, the pushes' forces in ``xfrc_applied``) and row ``i`` of stacked copies of the
arrays a plant's compiled inner loop reads and writes (its
:meth:`~twr.sim.balancing.BalancingPlant.kernel_views`: the inner update's, the
shaper's, the LQI's, the pushes'). :meth:`PlantBatch.load` takes a plant just reset into
a lane; :meth:`PlantBatch.store` puts a lane back into a plant, which then reads as if it
had run alone.

The kernels here loop over the lanes and call one simulation's kernels on each
(:func:`twr.sim.stepping.at_step`, and for a built-in law :func:`twr.sim.compiled.
law_command` and :func:`~twr.sim.compiled.log_update`); the caller steps the batch
(``Batch.step``) by the fewest physics steps any lane may run before its next event.
MuJoCo's batch is bit-identical to a loop over one ``MjData`` per simulation, so a lane
follows the same trajectory as its run alone, bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from twr.core.jit import njit
from twr.sim.compiled import law_command, log_update
from twr.sim.inner import OK
from twr.sim.stepping import NO_EVENT, at_step

CLOCK = ("step", "event", "until", "left", "status", "k", "k_end", "total", "per_update",
         "per_inner")  # fmt: skip
"""Columns of a lane's clock (int64): its physics step, its next push event, the steps to
its next inner update and to the end of its outer period, its status
(:data:`twr.sim.inner.OK` or a fall's), its outer update, the updates of its run, the
physics steps of its run, per outer update and per inner update."""

STEP, EVENT, UNTIL, LEFT, STATUS, K, K_END, TOTAL, PER_UPDATE, PER_INNER = range(len(CLOCK))

_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION
_KERNEL_ARRAYS = slice(7, None)  # kernel_views() from the inner update's io to the pushes'


@njit(inline=True)
def lane_due(
    i, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params, state,
    pushes, vectors, fixed, clock, command,
):  # fmt: skip
    """Does what is due at lane ``i``'s step with its held ``command`` (v, w, a):
    :func:`twr.sim.stepping.at_step`. Returns the physics steps the lane may run before
    its next event, or 0 when it stopped there (a fall, its status in its clock)."""
    c = clock[i]
    status, until, event = at_step(
        xmat[i], qvel[i], warnings[i], ctrl[i], xfrc[i], io[i], shaper[i], shaper_state[i],
        gains[i], model[i], params[i], state[i], pushes[i], vectors[i], fixed[i],
        command[i, 0], command[i, 1], command[i, 2], c[UNTIL], c[PER_INNER], c[STEP], c[EVENT],
    )  # fmt: skip
    c[UNTIL], c[EVENT] = until, event
    if status != OK:
        c[STATUS] = status
        return 0
    return min(c[LEFT], until, event - c[STEP])


@njit(inline=True)
def _elapse(c, stepped) -> None:
    c[STEP] += stepped
    c[LEFT] -= stepped
    c[UNTIL] -= stepped


@njit(inline=True)
def _keep(i, n, active, ids, count, fewest):
    """Lists lane ``i`` to run ``n`` more physics steps, or stops it (``n`` 0); returns the
    lanes listed and the fewest steps among them."""
    if n == 0:
        active[i] = False
        return count, fewest
    ids[count] = i
    return count + 1, min(fewest, n)


@njit
def periods_due(
    xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params, state,
    pushes, vectors, fixed, clock, command, active, ids, stepped,
):  # fmt: skip
    """Runs the lanes' held commands: each ``active`` lane, having run ``stepped`` physics
    steps since the last call, does what is due (:func:`lane_due`), or stops at the end of
    its outer period or at a fall. Returns (the fewest steps an active lane may run, the
    number of active lanes, whose indices are then the first of ``ids``)."""
    fewest, count = NO_EVENT, 0
    for i in range(clock.shape[0]):
        if not active[i]:
            continue
        c = clock[i]
        _elapse(c, stepped)
        n = 0
        if c[LEFT] > 0:
            n = lane_due(
                i, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model,
                params, state, pushes, vectors, fixed, clock, command,
            )  # fmt: skip
        count, fewest = _keep(i, n, active, ids, count, fewest)
    return fewest, count


@njit
def updates_due(
    xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params, state,
    pushes, vectors, fixed, clock, command, active, ids, stepped, qpos, law_code, law_gains,
    braking, heading_max, limits, table, noisy, rows,
):  # fmt: skip
    """Runs the lanes' runs with built-in laws: as :func:`periods_due`, but a lane at the
    end of its outer period makes its next outer update (:func:`twr.sim.compiled.
    law_command` on its row of the per-update ``table``, logged by :func:`~twr.sim.
    compiled.log_update` into its ``rows``), as :func:`twr.sim.compiled.run_updates` does,
    and stops at the end of its run. The law's arrays are per lane, as the clock."""
    fewest, count = NO_EVENT, 0
    for i in range(clock.shape[0]):
        if not active[i]:
            continue
        c = clock[i]
        _elapse(c, stepped)
        n = 0
        if c[LEFT] == 0 and c[K] < c[K_END] and c[STEP] < c[TOTAL]:
            row = table[i, c[K]]
            v, w, a = law_command(
                row, qpos[i], xmat[i], law_code[i], law_gains[i], braking[i], heading_max[i],
                limits[i], noisy[i],
            )  # fmt: skip
            log_update(row, rows[i, c[K]], qpos[i], xmat[i], qvel[i], io[i], v, w)
            command[i, 0], command[i, 1], command[i, 2] = v, w, a
            c[LEFT] = min(c[PER_UPDATE], c[TOTAL] - c[STEP])
            c[K] += 1
        if c[LEFT] > 0:
            n = lane_due(
                i, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model,
                params, state, pushes, vectors, fixed, clock, command,
            )  # fmt: skip
        count, fewest = _keep(i, n, active, ids, count, fewest)
    return fewest, count


def stacked(arrays: Sequence[np.ndarray], dtype=np.float64) -> np.ndarray:
    """Returns the arrays as rows of one array, each zero-padded to the largest shape (a
    zero row of the push table or of a law's gains is inert)."""
    shape = tuple(max(sizes) for sizes in zip(*(a.shape for a in arrays), strict=True))
    out = np.zeros((len(arrays), *shape), dtype)
    for row, a in zip(out, arrays, strict=True):
        row[tuple(slice(0, n) for n in a.shape)] = a
    return out


def _block(row: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    return row[tuple(slice(0, n) for n in shape)]


class PlantBatch:
    """Balancing plants as the lanes of one :class:`mujoco.batch.Batch` (module docstring).

    Parameters
    ----------
    plants
        The plant of each lane (one plant may serve several lanes): its simulated model
        is the lane's, and its kernel arrays give the lanes' shapes. The models must have
        one layout, as the models one robot file compiles to with any ``[mismatch]``,
        ``[ground]`` and physics step.
    nthread
        The batch's threads (``Batch(nthread=)``; 0: every CPU).

    :attr:`views` is what :func:`periods_due` and :func:`updates_due` take of the lanes
    before the clock: MuJoCo's rows, then the stacked kernel arrays.
    """

    def __init__(self, plants: Sequence, nthread: int):
        robot = plants[0].robot
        n = len(plants)
        self.batch = batch = mjbatch.Batch(robot.model, n, nthread)
        models = [p.robot.model for p in plants]
        if any(m is not models[0] for m in models):
            batch.set_models(models)
        # Derived fields are bound before any call: a field bound later reads zero until
        # the next one.
        self._xmat = batch.bind("xmat")
        chassis, qadr, vadr = robot.chassis_body, robot.root_qposadr, robot.root_dofadr
        self.qpos = batch.bind("qpos")[:, qadr : qadr + 7]
        physics = (
            self._xmat[:, chassis], batch.bind("qvel")[:, vadr : vadr + 6],
            batch.warning[:, :, 1], batch.bind("ctrl"), batch.bind("xfrc_applied")[:, chassis],
        )  # fmt: skip
        lanes = [p.kernel_views()[_KERNEL_ARRAYS] for p in plants]
        self._lanes = tuple(stacked(arrays) for arrays in zip(*lanes, strict=True))
        self.views = (*physics, *self._lanes)
        self.clock = np.zeros((n, len(CLOCK)), np.int64)
        self.command = np.zeros((n, 3))
        self.ids = np.zeros(n, np.int32)

    @property
    def n(self) -> int:
        """Returns the number of lanes."""
        return self.batch.nsim

    def load(self, i: int, plant, **clock: int) -> None:
        """Takes ``plant`` as it is (just reset: the physics on no call yet) into lane
        ``i``: its MuJoCo state and warnings and its kernel arrays; its clock starts at
        step 0 with the values given by name (:data:`CLOCK`), ``per_inner`` the plant's.
        Call :meth:`forward` once the lanes are loaded."""
        robot = plant.robot
        mujoco.mj_getState(robot.model, robot.data, self.batch.state[i], _INTEGRATION)
        warning = self.batch.warning[i]
        warning[:, 0] = robot.data.warning.lastinfo
        warning[:, 1] = robot.data.warning.number
        for lane, a in zip(self._lanes, plant.kernel_views()[_KERNEL_ARRAYS], strict=True):
            lane[i] = 0.0
            _block(lane[i], a.shape)[...] = a
        c = self.clock[i]
        c[:] = 0
        c[PER_INNER] = plant.steps_per_inner
        for name, value in clock.items():
            c[CLOCK.index(name)] = value

    def forward(self, ids: np.ndarray | None = None) -> None:
        """Computes the derived fields of the lanes ``ids`` (None: all) from their state,
        as the plants' reset did (``mj_forward``)."""
        self.batch.forward(ids)

    def step(self, count: int, n: int) -> None:
        """Steps the first ``count`` lanes of :attr:`ids` ``n`` physics steps."""
        self.batch.step(None if count == self.n else self.ids[:count], nstep=n)

    def store(self, i: int, plant) -> None:
        """Puts lane ``i`` into ``plant`` (a plant of the lane's model): MuJoCo's state, the
        chassis rotation and the warning counters into its data, the kernel arrays into
        its own; the plant's Python side is its caller's (:meth:`twr.sim.compiled.
        CompiledRun.moved_to`)."""
        robot = plant.robot
        data = robot.data
        mujoco.mj_setState(robot.model, data, self.batch.state[i], _INTEGRATION)
        data.xmat[:] = self._xmat[i]
        data.warning.lastinfo[:] = self.batch.warning[i, :, 0]
        data.warning.number[:] = self.batch.warning[i, :, 1]
        for lane, a in zip(self._lanes, plant.kernel_views()[_KERNEL_ARRAYS], strict=True):
            a[...] = _block(lane[i], a.shape)

    def error(self, i: int) -> str:
        """Returns the message of the MuJoCo error lane ``i`` raised in the last call, or ''."""
        return self.batch.error(i)


SimulationError = mjbatch.SimulationError
"""What :meth:`PlantBatch.step` raises when MuJoCo raised in some lanes: its ``ids``; the
others ran to completion."""

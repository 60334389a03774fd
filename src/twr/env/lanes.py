"""The vector environment's compiled loops over its sub-environments: each the single
environment's update (:meth:`twr.sim.outer.OuterLoop.act`, then :meth:`twr.env.tracking.
TrackingEnv.step`'s observation and reward) in a lane of a :class:`twr.sim.batch.
PlantBatch`, on the same kernels (:func:`twr.sim.compiled.log_update`,
:func:`twr.env.kernels.observe`, :func:`twr.env.kernels.reward`)."""

from __future__ import annotations

from twr.core.jit import njit
from twr.core.kinematics import wrap_angle
from twr.env.kernels import observe, reward
from twr.model.state import chassis_euler
from twr.sim import batch as lanes
from twr.sim.compiled import TABLE_COLUMNS, log_update
from twr.sim.inner import OK

IDLE, RESET, STEPPED = 0, 1, 2
"""What a sub-environment did in a call: nothing, a reset, a step."""

_T, _XB, _YB, _PSIB, _VB, _WB = (TABLE_COLUMNS.index(c) for c in TABLE_COLUMNS[:6])


@njit
def act_lanes(actions, scale, limits, table, rows, qpos, xmat, qvel, io, clock, command, stepping):
    """Logs each stepping lane's update with the command of its action and holds it for
    one outer period, as :meth:`twr.sim.outer.OuterLoop.act` does."""
    for i in range(clock.shape[0]):
        if not stepping[i]:
            continue
        c = clock[i]
        v, w = actions[i, 0] * scale[0], actions[i, 1] * scale[1]
        v = min(max(v, -limits[0]), limits[0])
        w = min(max(w, -limits[1]), limits[1])
        log_update(table[c[lanes.K]], rows[i, c[lanes.K]], qpos[i], xmat[i], qvel[i], io[i], v, w)
        command[i, 0], command[i, 1], command[i, 2] = v, w, 0.0
        c[lanes.LEFT] = min(c[lanes.PER_UPDATE], c[lanes.TOTAL] - c[lanes.STEP])
        c[lanes.K] += 1


@njit
def observe_lanes(
    did, obs, seen, info, table, noise, noisy, qpos, xmat, qvel, warnings, clock, errors,
    rewards, actions, period, effort_weight, fell,
):  # fmt: skip
    """Each lane just reset or stepped observes its update on the grid, as
    :meth:`twr.env.tracking.TrackingEnv.step` does, and a stepped one gets its reward; a
    stepped lane that fell (its status, or a MuJoCo warning) is left to the caller, its
    update being at the fall. ``info`` rows: t, x_b, y_b, psi_b, v_b, w_b."""
    for i in range(clock.shape[0]):
        if did[i] == IDLE:
            continue
        c = clock[i]
        fell[i] = False
        if did[i] == STEPPED:
            for n in warnings[i]:
                if n > 0:
                    fell[i] = True
            if c[lanes.STATUS] != OK or fell[i]:
                fell[i] = True
                continue
        k = c[lanes.K]
        row = table[k]
        x, y = qpos[i, 0], qpos[i, 1]
        psi = wrap_angle(chassis_euler(xmat[i])[2])
        s = seen[i]
        if noisy and c[lanes.STEP] < c[lanes.TOTAL]:  # the end's posture is seen as it is
            s[0], s[1], s[2] = (
                x + noise[i, k, 0],
                y + noise[i, k, 1],
                wrap_angle(psi + noise[i, k, 2]),
            )
        else:
            s[0], s[1], s[2] = x, y, psi
        pb = (row[_XB], row[_YB], row[_PSIB])
        pos, e_psi, head = observe(obs[i], (x, y, psi), s, pb, row[_VB], row[_WB], xmat[i], qvel[i])
        errors[i, k, 0], errors[i, k, 1], errors[i, k, 2] = row[_T], pos, head
        for j in range(6):
            info[i, j] = row[j]
        if did[i] == STEPPED:
            rewards[i] = reward(period, pos, e_psi, actions[i, 0], actions[i, 1], effort_weight)

"""The physics and the inner loop between two outer updates, compiled: pushes, inner
updates and MuJoCo's steps, without a return to Python.

One simulation's work at a physics step is :func:`at_step`: the inner update
(:func:`twr.sim.inner.inner_update`) when one is due, then the pushes' switch
(:func:`push_due`) when the step is a push event; between two such steps the physics
runs with the controls and forces held. :func:`advance` runs one held outer command for
``n`` physics steps so, stepping MuJoCo itself through :func:`twr.model.native.step`;
a batch of simulations (:mod:`twr.sim.batch`) calls :func:`at_step` for each and steps
them together on MuJoCo's batch engine. :func:`world_step` advances the physics alone,
switching the pushes (:func:`switch_pushes`) at their exact steps. They read and write
MuJoCo's arrays in place, so :class:`twr.sim.world.World`, the balancing plant, the
compiled outer loop (:mod:`twr.sim.compiled`) and the batch all run this one source.

The push table (:func:`push_table`) holds one row per push: its start and end steps,
its force (N), its direction (rad) and whether that direction is relative to the
robot's heading at the push's start (then fixed there, in ``vectors``).
"""

from __future__ import annotations

import math

import numpy as np

from twr.core.jit import njit
from twr.core.kinematics import wrap_angle
from twr.core.timing import nearest_steps
from twr.model import native
from twr.model.state import chassis_euler
from twr.sim.inner import OK, inner_update

NO_EVENT = 2**62
"""The step of "no further push event"."""

_START, _END, _FORCE, _ANGLE, _ROBOT_FRAME = range(5)


def push_table(pushes, timestep: float) -> np.ndarray:
    """Returns the ``[[push]]`` list as the (n, 5) table the kernels read: a push starts at
    the step nearest to ``start_s`` and lasts the steps nearest to ``duration_s``, at
    least one."""
    table = np.zeros((len(pushes), 5))
    for i, p in enumerate(pushes):
        start = nearest_steps(p.start_s, timestep)
        end = start + max(1, nearest_steps(p.duration_s, timestep))
        robot = 1.0 if p.frame == "robot" else 0.0
        table[i] = (start, end, p.force_n, math.radians(p.direction_deg), robot)
    return table


@njit
def first_event(table: np.ndarray) -> int:
    """Returns the step of the first push event (start or end), or :data:`NO_EVENT`."""
    best = NO_EVENT
    for i in range(table.shape[0]):
        best = min(best, int(table[i, _START]), int(table[i, _END]))
    return best


@njit
def switch_pushes(step, heading, table, vectors, fixed, xfrc) -> int:
    """Sets the chassis force ``xfrc[:3]`` (N, world) of the pushes on from ``step``, fixing
    a robot-frame push's direction at its start from ``heading`` (rad); returns the
    next event's step after ``step``."""
    fx = fy = fz = 0.0
    nxt = NO_EVENT
    for i in range(table.shape[0]):
        start, end = int(table[i, _START]), int(table[i, _END])
        if start <= step < end:
            if fixed[i] == 0.0:
                angle = table[i, _ANGLE]
                if table[i, _ROBOT_FRAME] != 0.0:
                    angle += heading
                force = table[i, _FORCE]
                vectors[i, 0] = force * math.cos(angle)
                vectors[i, 1] = force * math.sin(angle)
                vectors[i, 2] = 0.0
                fixed[i] = 1.0
            fx += vectors[i, 0]
            fy += vectors[i, 1]
            fz += vectors[i, 2]
        if start > step:
            nxt = min(nxt, start)
        if end > step:
            nxt = min(nxt, end)
    xfrc[0], xfrc[1], xfrc[2] = fx, fy, fz
    return nxt


@njit(inline=True)
def push_due(step, event, xmat, table, vectors, fixed, xfrc) -> int:
    """Switches the pushes (:func:`switch_pushes`, the heading read from the chassis
    ``xmat``) if ``step`` is the next push event ``event``; returns the next event."""
    if step == event:
        heading = wrap_angle(chassis_euler(xmat)[2])
        event = switch_pushes(step, heading, table, vectors, fixed, xfrc)
    return event


@njit
def world_step(m, d, xmat, xfrc, table, vectors, fixed, step, n, event) -> tuple[int, int]:
    """Advances the physics ``n`` steps from ``step``, switching the pushes at their event
    steps (``event`` the next one); returns the new (step, next event)."""
    end = step + n
    while step < end:
        event = push_due(step, event, xmat, table, vectors, fixed, xfrc)
        k = min(end, event) - step
        native.step(m, d, k)
        step += k
    return step, push_due(step, event, xmat, table, vectors, fixed, xfrc)


@njit(inline=True)
def at_step(
    xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params, state,
    table, vectors, fixed, v, w, a, until, per_inner, step, event,
):  # fmt: skip
    """Does what is due at physics step ``step`` with the command ``(v, w)`` held and ``a``
    fed forward: the inner update when ``until`` (the steps to it) is 0, then the pushes'
    switch when ``step`` is the push event ``event``.

    Returns (status, until, event): :data:`twr.sim.inner.OK` or the fall's status, at
    which the simulation stops; the steps to the next inner update; the next push event.
    The physics may then run ``min(until, event - step)`` steps before anything is due.
    """
    if until == 0:
        status = inner_update(
            xmat, qvel, warnings, ctrl, io, shaper, shaper_state, gains, model, params, state,
            v, w, a,
        )  # fmt: skip
        if status != OK:
            return status, 0, event
        until = per_inner
    return OK, until, push_due(step, event, xmat, table, vectors, fixed, xfrc)


@njit
def advance(
    m, d, xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params,
    state, table, vectors, fixed, v, w, a, n, until, per_inner, step, event,
):  # fmt: skip
    """Runs ``n`` physics steps with the command ``(v, w)`` held and ``a`` fed forward, an
    inner update (the stock shaper's, in the kernel) at every ``per_inner`` steps
    (:func:`at_step` at each step something is due, MuJoCo's steps between).

    ``until`` is the number of physics steps to the next inner update. Returns (status,
    until, step, event): :data:`twr.sim.inner.OK` or the fall's status, at which the
    physics stopped.
    """
    while n > 0:
        status, until, event = at_step(
            xmat, qvel, warnings, ctrl, xfrc, io, shaper, shaper_state, gains, model, params,
            state, table, vectors, fixed, v, w, a, until, per_inner, step, event,
        )  # fmt: skip
        if status != OK:
            return status, 0, step, event
        k = min(n, until, event - step)
        native.step(m, d, k)
        step += k
        n -= k
        until -= k
    return OK, until, step, push_due(step, event, xmat, table, vectors, fixed, xfrc)
